"""The real-time loop against the in-process simulated crane: results, files, the
sample-time contract, emergency stops (API, SIGTERM) and a crash mid-run."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cranectl.control import PD, PID, AntiSwingPID, Composite
from cranectl.plant import preset
from cranectl.realtime import Quantise, RealTimeLoop, RigMismatch, SimRig
from cranectl.reference import Circle
from cranectl.sim import SimResult, hanging_state

import cranectl

STRONG = dict(kp=(200.0, 200.0, 300.0), kd=(120.0, 60.0, 60.0), ki=(20.0, 20.0, 40.0))

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])
P = preset("chapter")


def _ctrl(ts=0.01):
    return Composite(PID(ts=ts, u_max=P.limits.u_max, **STRONG), AntiSwingPID(ts=ts))


def _rig(ref, ts=0.01):
    return Quantise(SimRig(P, ts=ts, x0=hanging_state(ref(0.0).q)))


def test_loop_runs_in_real_time_and_writes_the_simulators_files(tmp_path):
    ref = Circle(R_d=0.6, ramp_in=1.0)
    t0 = time.perf_counter()
    r = RealTimeLoop(_rig(ref), _ctrl(), ref, 0.01, 1.5, params=P, out=tmp_path).run()
    wall = time.perf_counter() - t0
    assert r.status == "ok" and r.events == []
    res = r.result
    n = len(res)
    assert n + r.timing.skipped == 151  # every period ran or was counted as skipped
    assert wall >= 1.5  # it ran in real time, not faster
    # the channels of the simulator plus the timing ones, time on the sample grid
    for ch in ("x_w", "alpha_dot", "x_w_ref", "F_x", "F_x_cmd", "sat_x", "lateness", "compute",
               "io", "miss", "safe", "fresh", "t_meas"):
        assert ch in res
    assert np.all(np.isclose(np.diff(res.time) / 0.01, np.round(np.diff(res.time) / 0.01)))
    # the rig's time stamps advance with the wall clock, one period apart on average
    assert np.median(np.diff(res["t_meas"])) == pytest.approx(0.01, rel=0.3)
    st = r.timing.stats
    assert 0 <= st["lateness"]["p50"] <= st["lateness"]["p99"] <= st["lateness"]["max"]
    assert st["compute"]["p50"] > 0 and st["io"]["p50"] > 0
    # the files: npz and csv agree, json has the status and the timing
    a, b = SimResult.load(tmp_path / "run.npz"), SimResult.load(tmp_path / "run.csv")
    assert len(a) == len(b) == n
    np.testing.assert_allclose(a["x_w"], b["x_w"], rtol=0, atol=0)
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "ok" and info["meta"]["timing"]["cycles"] == n
    assert json.loads((tmp_path / "timing.json").read_text())["misses"] == r.timing.misses
    # it tracks: the payload follows the circle within a few centimetres
    assert np.max(np.abs(res["x_w"] - res["x_w_ref"])) < 0.05


def test_loop_refuses_a_controller_built_for_another_sample_time():
    ref = Circle(R_d=0.6)
    with pytest.raises(ValueError, match="ts=0.02"):
        RealTimeLoop(_rig(ref), PID(ts=0.02), ref, 0.01, 1.0, params=P)


def test_loop_refuses_a_rig_configured_otherwise():
    ref = Circle(R_d=0.6)
    with pytest.raises(RigMismatch, match="sample time 0.001 s, the loop runs at 0.01"):
        RealTimeLoop(_rig(ref, ts=0.001), _ctrl(), ref, 0.01, 1.0, params=P)
    with pytest.raises(RigMismatch, match="preset 'chapter', the loop for 'inteco'"):
        RealTimeLoop(_rig(ref), _ctrl(), ref, 0.01, 1.0, params=preset("inteco"))


def test_api_emergency_stop_brings_drives_to_rest_and_holds_the_load(tmp_path):
    ref = Circle(R_d=0.6, ramp_in=0.5)

    asked = []

    def hook(loop, k, t):  # at period 80, or the first one run after it
        if k >= 80 and not asked:
            asked.append(t)
            loop.supervisor.estop("test")

    r = RealTimeLoop(_rig(ref), _ctrl(), ref, 0.01, 6.0, params=P, out=tmp_path, hook=hook).run()
    res = r.result
    assert r.status.startswith("fault: emergency stop: test")
    k = int(np.argmax(res["safe"] > 0))
    assert res.time[k - 1] == pytest.approx(asked[0])  # the next cycle after the request
    assert np.all(res["safe"][k:] == 1)
    # at rest at the end (the loop stops once the drives rest), the load held within 2 cm
    assert abs(res["x_w_dot"][-1]) < 2e-3 and abs(res["y_w_dot"][-1]) < 2e-3
    assert np.max(np.abs(res["R"][k:] - res["R"][k])) < 0.02
    assert res.time[-1] < 6.0
    # the controller was frozen: its commanded force no longer changes
    assert np.ptp(res["F_x_cmd"][k + 1:]) == 0
    log = (tmp_path / "faults.log").read_text()
    assert "estop: emergency stop: test" in log and f"t={res.time[k]:.3f} s estop" in log


def _child(tmp_path, duration, extra=""):
    code = f"""
import sys
sys.path.insert(0, {SRC!r})
from cranectl.control import PID, AntiSwingPID, Composite
from cranectl.plant import preset
from cranectl.realtime import Quantise, RealTimeLoop, SimRig
from cranectl.reference import Circle
from cranectl.sim import hanging_state
P = preset("chapter")
ref = Circle(R_d=0.6, ramp_in=1.0)
ctrl = Composite(PID(ts=0.01, u_max=P.limits.u_max, kp=(200, 200, 300), kd=(120, 60, 60),
                     ki=(20, 20, 40)), AntiSwingPID())
rig = Quantise(SimRig(P, ts=0.01, x0=hanging_state(ref(0.0).q), h=2.5e-3))
print("start", flush=True)
r = RealTimeLoop(rig, ctrl, ref, 0.01, {duration}, params=P, out={str(tmp_path)!r}).run()
print("status", r.status, flush=True)
"""
    # plain-Python plant (no compile time in the child) at a coarser, still stable step
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg", "CRANECTL_NO_NUMBA": "1"})


def _wait_for_rows(path, rows, timeout=60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists() and path.read_text().count("\n") > rows:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path} did not reach {rows} rows")


def test_a_crash_mid_run_loses_at_most_the_last_second(tmp_path):
    p = _child(tmp_path, 30.0)
    assert p.stdout.readline().strip() == "start"
    _wait_for_rows(tmp_path / "run.csv", 250)  # the loop is past t = 2.49 s
    time.sleep(1.5)
    p.kill()  # SIGKILL: no handler, no cleanup
    p.wait(10)
    rows = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1, ndmin=2)
    t = rows[:, 0]
    # killed at loop time >= 3.99 s: what is on disk reaches within a second of it
    assert t[-1] >= 2.49 + 1.5 - 1.0 - 0.05, t[-1]
    assert np.all(np.diff(t) > 0)
    assert np.all(np.isfinite(rows[:, 1:11]))  # whole rows: no half-written line
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "running"  # it says it did not finish


def test_sigterm_is_an_emergency_stop_with_intact_files(tmp_path):
    p = _child(tmp_path, 30.0)
    assert p.stdout.readline().strip() == "start"
    _wait_for_rows(tmp_path / "run.csv", 150)
    p.send_signal(signal.SIGTERM)
    out = p.communicate(timeout=30)[0]
    assert "status fault: emergency stop: SIGTERM" in out
    res = SimResult.load(tmp_path / "run.npz")
    assert res.status.startswith("fault: emergency stop: SIGTERM")
    assert len(SimResult.load(tmp_path / "run.csv")) == len(res)
    assert res["safe"][-1] == 1 and res.time[-1] < 30
    assert "SIGTERM" in (tmp_path / "faults.log").read_text()


def test_status_line_reports_time_lateness_misses_swing_and_error():
    ref = Circle(R_d=0.6, ramp_in=0.5)
    lines = []
    RealTimeLoop(_rig(ref), PD(kp=(200, 200, 300), kd=(120, 60, 60)), ref, 0.01, 1.2, params=P,
                 status=lines.append).run()
    assert len(lines) == 2
    for part in ("t ", "lateness p99", "misses", "swing", "error", "run"):
        assert part in lines[-1]


def test_pinning_is_reported_and_undone_when_the_run_ends():
    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("no CPU affinity on this OS")
    before = os.sched_getaffinity(0)
    cpu = min(before)
    ref = Circle(R_d=0.6, ramp_in=0.5)
    r = RealTimeLoop(_rig(ref), _ctrl(), ref, 0.01, 0.2, params=P, cpu=cpu).run()
    assert r.scheduling in (f"pinned to CPU {cpu}",) or "not permitted" in r.scheduling
    assert os.sched_getaffinity(0) == before
