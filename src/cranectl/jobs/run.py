"""One real-time run of a controller against a rig, under the safety supervisor
(``cranectl run``): the simulated crane in this process (``rig="sim"``) or a rig server
(``tcp://HOST:PORT``), written to a folder with its timing and faults."""

from __future__ import annotations

import json
from pathlib import Path

from . import JobError

RUN_FILES = ("run.npz", "run.csv", "run.json", "timing.json", "faults.log", "summary.json",
             "run.png")


def check_state_path(path, option: str = "--save-state") -> None:
    """Refuse, before the run, a state file that could not be written after it."""
    from .._io import OutputError, _writable_dir

    p = Path(path)
    if p.is_dir():
        raise JobError(f"{option} {str(p)!r} is a folder; name a .npz file")
    if p.suffix.lower() != ".npz":
        raise JobError(f"{option}: controller state is saved as .npz, got {str(p)!r}")
    if not p.absolute().parent.is_dir():
        raise JobError(f"{option} {str(p)!r}: folder {str(p.absolute().parent)!r} "
                       f"does not exist")
    try:
        _writable_dir(p.absolute().parent, f"{option} {str(p)!r}")
    except OutputError as e:
        raise JobError(str(e)) from None


def run_job(params, ctrl, ref, out, *, rig: str, ts: float, duration: float,
            overwrite: bool = False, load_state=None, save_state=None, fifo: bool = False,
            cpu=None, quiet: bool = False, plot: bool = True, meta=None, say=print) -> int:
    """Run ``ctrl`` at the sample time ``ts`` for ``duration`` s along ``ref`` against
    ``rig`` (``"sim"``: crane ``params`` simulated here; ``tcp://HOST:PORT``: a rig
    server, checked to be that crane at that sample time), and write the run into the
    folder ``out``. Every output is checked before the rig is reached. ``load_state``
    starts the controller from a saved state, ``save_state`` saves it at the end.
    Returns the exit status: 0 for a run that ended well, 1 otherwise."""
    from .._io import OutputError, atomic_write, claim_output_dir
    from ..metrics import summary
    from ..realtime import Quantise, RealTimeLoop, RigError, RigMismatch, SimRig
    from ..realtime.state import load_controller_state, save_controller_state
    from ..sim import hanging_state

    if load_state:
        load_controller_state(ctrl, load_state)
    if rig != "sim" and not rig.startswith(("tcp://", "modbus://")):
        raise JobError(f"--rig must be sim or tcp://HOST:PORT, got {rig!r}")

    def claim(create):
        try:
            return claim_output_dir(out, "run", RUN_FILES, overwrite=overwrite, create=create)
        except OutputError as e:
            raise JobError(str(e)) from None

    claim(False)  # every output checked before the rig is reached and the run starts
    if save_state:
        check_state_path(save_state)
    if rig == "sim":
        the_rig = Quantise(SimRig(params, ts=ts, x0=hanging_state(ref(0.0).q)))
    else:
        from ..realtime.client import connect

        try:
            the_rig = connect(rig, preset=params.name, ts=ts)
        except RigMismatch as e:
            raise JobError(f"refusing the rig: {e}") from None
        except RigError as e:
            raise JobError(str(e)) from None
        except RuntimeError as e:  # pymodbus missing
            raise JobError(str(e)) from None
    try:
        folder = claim(True)
    except JobError:
        the_rig.close()
        raise
    try:
        loop = RealTimeLoop(the_rig, ctrl, ref, ts, duration, params=params, out=folder,
                            fifo=fifo, cpu=cpu, status=None if quiet else True, meta=meta)
        r = loop.run()
    except RigMismatch as e:
        raise JobError(f"refusing the rig: {e}") from None
    finally:
        the_rig.close()
    res = r.result
    say(f"{res.meta['controller']} on {res.meta['rig']} ({params.name}), {res.time[-1]:.2f} s "
        f"in real time at {1 / ts:.0f} Hz ({r.scheduling}): {res.status}")
    say(r.timing.table())
    for e in r.events:
        say(f"  {e}")
    s = summary(res)
    say("RMS tracking error [mm]: " + ", ".join(
        f"{ax} {1e3 * s[f'rms_e_{ax}']:.2f}" for ax in ("x_w", "y_w", "R")))
    atomic_write(folder / "summary.json", lambda fh: json.dump(
        {"status": res.status, **s, "timing": r.timing.as_dict(),
         "events": [str(e) for e in r.events]}, fh, indent=2))
    if save_state:
        save_controller_state(ctrl, save_state)
        say(f"saved the controller's state to {save_state}")
    if plot:
        res.plot(folder / "run.png")
    say(f"wrote {folder}/run.npz, run.csv, run.json, timing.json, faults.log, summary.json")
    return 0 if res.ok else 1


__all__ = ["RUN_FILES", "check_state_path", "run_job"]
