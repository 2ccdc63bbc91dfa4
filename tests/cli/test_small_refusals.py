"""The smaller refusals: each bad input in one line naming it, no traceback."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cranectl.cli import _install_hint
from tests.in_process import cli

import cranectl

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])
ENV = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}


def _cli(*args, code=None, timeout=120):
    cmd = [sys.executable, "-m", "cranectl", *args] if code is None else \
        [sys.executable, "-c", code, *args]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{args} was accepted: it ran") from None
    return p.returncode, p.stderr


def _one_line(err, *needles):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]


def test_rig_serve_names_a_host_it_cannot_bind():
    code, err = _cli("rig", "serve", "--host", "999.1.1.1", "--allow", "any", "--port", "0")
    assert code == 2
    _one_line(err, "999.1.1.1")


@pytest.mark.parametrize("ts", ["1e+39", "11.0", "nan"])
def test_rig_serve_refuses_a_sample_time_the_wire_cannot_carry(ts):
    code, err = _cli("rig", "serve", "--port", "0", "--ts", ts, timeout=60)
    assert code == 2
    _one_line(err, "--ts", ts)


@pytest.mark.parametrize("meta", ['"a string"', "[1, 2]", '{"name": 3}',
                                  '{"name": "pid+antiswing", "ts": "x"}'])
def test_run_refuses_a_crafted_state_file_naming_it(tmp_path, meta):
    f = tmp_path / "state.npz"
    np.savez(f, __cranectl_state__=np.array(meta))
    code, _, err = cli("run", "--rig", "sim", "--duration", "0.2", "--quiet", "--no-plot",
                       "--out", str(tmp_path / "o"), "--load-state", str(f))
    assert code == 2
    _one_line(err, str(f))


def test_a_state_that_does_not_fit_the_controller_names_the_file(tmp_path):
    from cranectl.control import registry
    from cranectl.realtime.state import load_controller_state

    ctrl = registry.build("pd+fcmac", ts=0.01)
    f = tmp_path / "state.npz"
    meta = json.dumps({"name": ctrl.name, "ts": 0.01, "keys": ["bogus"]})
    np.savez(f, __cranectl_state__=np.array(meta), bogus=np.zeros(3))
    with pytest.raises(ValueError) as e:
        load_controller_state(ctrl, f)
    assert str(f) in str(e.value) and "\n" not in str(e.value)


def test_save_into_a_missing_folder_names_the_file(tmp_path):
    from cranectl.sim import SimResult

    r = SimResult(np.arange(3.0), {"x_w": np.zeros(3)}, {}, {}, "ok")
    target = tmp_path / "missing" / "run.npz"
    with pytest.raises(FileNotFoundError) as e:
        r.save(target)
    assert str(target) in str(e.value) and ".run.npz." not in str(e.value)


def test_a_missing_optional_dependency_is_one_line_with_a_working_hint(tmp_path):
    code = ("import sys; sys.modules['casadi'] = None\n"  # as if casadi were not installed
            "from cranectl.cli import main; sys.exit(main(sys.argv[1:]))")
    rc, err = _cli("simulate", "--controller", "mpc", "--duration", "0.5", "--quiet", "--out",
                   str(tmp_path / "o"), code=code)
    assert rc == 2
    _one_line(err, "casadi", '".[mpc]"')


def test_install_hints_name_a_checkout_install():
    for q in ("'", '"', ""):
        h = _install_hint(f"needs cma: pip install {q}cranectl[tune]{q}")
        assert 'pip install ".[tune]"' in h and "cranectl[tune]" in h


def test_the_loop_runs_a_controller_without_a_log_or_with_text_in_it():
    from cranectl.control import PD
    from cranectl.plant import preset
    from cranectl.realtime import RealTimeLoop, SimRig
    from cranectl.reference import Circle
    from cranectl.sim import hanging_state

    P = preset("chapter")
    ref = Circle(0.6)

    class NoLog:
        name = "nolog"
        ts = 0.01

        def __init__(self):
            self.pd = PD(ts=0.01)

        def __call__(self, t, x, r):
            return self.pd(t, x, r)

    class TextLog(NoLog):
        @property
        def log(self):
            return {"mode": "tracking", "gain": 1.0}

    for ctrl in (NoLog(), TextLog()):
        rig = SimRig(P, ts=0.01, x0=hanging_state(ref(0.0).q))
        r = RealTimeLoop(rig, ctrl, ref, 0.01, 0.3, params=P, handle_signals=False).run()
        assert r.status == "ok", r.status
    assert np.all(np.isnan(r.result["ctrl.mode"])) and np.all(r.result["ctrl.gain"] == 1.0)
