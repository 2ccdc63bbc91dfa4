"""The campaign's run metrics on runs whose values are known by construction."""

import math

import numpy as np
import pytest

from cranectl.metrics import RUN_METRICS, run_metrics
from cranectl.sim import SimResult


def _result(n=1001, dt=0.01, status="ok"):
    t = np.arange(n) * dt
    ch = {}
    for a in ("x_w", "y_w", "R"):
        ch[a] = np.zeros(n)
        ch[a + "_ref"] = np.zeros(n)
    ch["alpha"] = np.zeros(n)
    ch["beta"] = np.zeros(n)
    for f in ("F_x", "F_y", "F_R"):
        ch[f] = np.zeros(n)
        ch[f + "_cmd"] = np.zeros(n)
    for a in ("x", "y", "R"):
        ch["sat_" + a] = np.zeros(n)
    return SimResult(t, ch, status=status)


def test_known_values():
    r = _result()
    t = r.time
    r.channels["x_w"][:] = np.where(t < 6.0, 0.1, 0.01)  # 10 cm until 6 s, then 1 cm
    r.channels["alpha"][:] = np.radians(2.0) * np.sin(2 * np.pi * t)
    r.channels["beta"][t >= 5.0] = np.radians(0.5)
    r.channels["F_x"][:] = 3.0
    r.channels["F_x_cmd"][:] = np.where(t < 2.0, 3.0, 50.0)
    r.channels["sat_x"][t >= 2.0] = 1.0
    m = run_metrics(r, t_stop=5.0)
    assert set(m) == set(RUN_METRICS)
    assert m["ise"] == pytest.approx(0.01 * 6.0 + 1e-4 * 4.0, rel=1e-3)
    assert m["final_error"] == pytest.approx(0.01)
    assert m["settling_time"] == pytest.approx(1.0)  # inside 2 cm from t = 6 s
    assert m["peak_swing"] == pytest.approx(2.0, rel=1e-3)
    assert m["residual_swing"] == pytest.approx(2.0, rel=1e-3)
    assert m["effort"] == pytest.approx(9.0 * 10.0, rel=1e-3)
    assert m["peak_force"] == 3.0
    assert m["command_tv"] == pytest.approx(47.0)
    assert m["time_saturated"] == pytest.approx(8.0, abs=0.011)
    assert m["diverged"] == 0.0


def test_never_settled_and_diverged():
    r = _result()
    r.channels["y_w"][:] = 0.05
    m = run_metrics(r, t_stop=5.0)
    assert m["settling_time"] == math.inf and m["final_error"] == pytest.approx(0.05)
    d = run_metrics(_result(status="diverged: R=2 outside [0, 1.6] at t=3 s"), t_stop=5.0)
    assert d["diverged"] == 1.0 and d["final_error"] == math.inf
    assert d["settling_time"] == math.inf
