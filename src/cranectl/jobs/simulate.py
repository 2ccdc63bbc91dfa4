"""One closed-loop simulation, written to a folder: ``run.npz``, ``run.csv``,
``run.png`` and ``summary.json`` (``cranectl simulate``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from . import JobError

#: RK4 steps above which ``simulate`` says how long the run is before it starts.
LONG_RUN_STEPS = 20_000_000
SIMULATE_FILES = ("run.npz", "run.csv", "run.json", "run.png", "summary.json")


def simulate_job(params, ctrl, ref, out, *, duration: float, ts: float, h: float, plan,
                 conditions=None, seed: int = 0, meta=None, trajectory: str = "",
                 progress=None, interrupted=None, quiet: bool = False, say=print) -> int:
    """Run ``ctrl`` on the crane ``params`` along ``ref`` for ``duration`` s (``plan``:
    the run's :func:`~cranectl.sim.checks.plan_run`, which the run takes: planned once),
    write the run into the folder ``out`` (checked by the caller) and say what it gave.
    ``interrupted()`` is called before anything is written (it raises to stop the job).
    Returns the exit status: 0 for a run that ended well, 1 otherwise."""
    from .._io import atomic_write, read_manifest, write_manifest
    from ..metrics import summary
    from ..plant import CraneModel
    from ..sim import simulate

    out = Path(out)
    if plan.steps > LONG_RUN_STEPS and not quiet:
        print(f"cranectl: a long run: {plan.n_samples} samples, {plan.steps:.3g} RK4 steps, "
              f"about {plan.bytes_needed / 1e6:.0f} MB; the bar shows the time left",
              file=sys.stderr)
    res = simulate(CraneModel(params), ctrl, ref, duration, ts=ts, h=h, progress=progress,
                   meta=meta, conditions=conditions, seed=seed, plan=plan)
    if interrupted is not None:
        interrupted()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise JobError(f"output folder {str(out)!r} cannot be created: {e.strerror or e}") \
            from None
    res.save(out / "run.npz")
    res.save(out / "run.csv")
    res.plot(out / "run.png")
    s = summary(res)
    atomic_write(out / "summary.json", lambda fh: json.dump(
        {"status": res.status, **s, "wall_time_s": res.meta["wall_time_s"]}, fh, indent=2))
    prev = read_manifest(out)
    write_manifest(out, "simulate", list(SIMULATE_FILES) + (prev["files"] if prev else []))
    cond_name = getattr(conditions, "name", None) or "ideal"
    say(f"{res.meta['controller']} on {params.name}, {trajectory}, {cond_name} conditions, "
        f"{res.time[-1]:.2f} s simulated in {res.meta['wall_time_s']:.2f} s: {res.status}")
    say("RMS tracking error [mm]: " + ", ".join(
        f"{ax} {1e3 * s[f'rms_e_{ax}']:.2f}" for ax in ("x_w", "y_w", "R")))
    say(f"peak swing [deg]: alpha {s['peak_alpha_deg']:.3f}, beta {s['peak_beta_deg']:.3f}")
    say(f"wrote {out}/run.npz, run.csv, run.png, summary.json")
    return 0 if res.ok else 1


__all__ = ["LONG_RUN_STEPS", "SIMULATE_FILES", "simulate_job"]
