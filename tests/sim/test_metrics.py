"""The metrics on constructed runs whose values are known in closed form."""

import math

import numpy as np
import pytest

from cranectl.metrics import residual_swing, summary, tracking_error
from cranectl.sim import SimResult


def _run(n=1000, dt=0.01):
    t = np.arange(n) * dt
    ch = {name: np.zeros(n) for name in ("x_w", "y_w", "R", "alpha", "beta", "F_x", "F_y",
                                          "F_R", "sat_x", "sat_y", "sat_R")}
    for a in ("x_w", "y_w", "R"):
        ch[a + "_ref"] = np.zeros(n)
    # x_w lags its reference by a sine of amplitude 2 mm: RMS 2/sqrt(2) mm, max 2 mm
    w = 2 * math.pi / (n * dt)  # a whole number of periods over the run
    ch["x_w_ref"] = 0.3 + 0.0 * t
    ch["x_w"] = 0.3 + 0.002 * np.sin(w * t)
    ch["y_w"] = np.full(n, -0.01)  # a constant 1 cm error, negative
    ch["alpha"] = 0.05 * np.sin(3 * w * t)  # rad
    ch["beta"] = np.where(t < 5.0, 0.02, 0.001)
    ch["F_x"] = np.full(n, 3.0)
    ch["F_y"] = np.where(np.arange(n) % 2 == 0, 4.0, -4.0)
    ch["sat_x"][: n // 4] = 1.0  # a quarter of the run at the limit
    return SimResult(t, ch, {}, {}, "ok")


def test_summary_values_in_closed_form():
    s = summary(_run())
    assert s["rms_e_x_w"] == pytest.approx(0.002 / math.sqrt(2), rel=1e-9)
    assert s["max_e_x_w"] == pytest.approx(0.002, rel=1e-3)
    assert s["rms_e_y_w"] == pytest.approx(0.01) and s["max_e_y_w"] == pytest.approx(0.01)
    assert s["rms_e_R"] == 0.0 and s["max_e_R"] == 0.0
    assert s["peak_alpha_deg"] == pytest.approx(math.degrees(0.05), rel=1e-3)
    assert s["rms_alpha_deg"] == pytest.approx(math.degrees(0.05 / math.sqrt(2)), rel=1e-9)
    assert s["peak_beta_deg"] == pytest.approx(math.degrees(0.02))
    assert s["rms_F_x"] == pytest.approx(3.0) and s["rms_F_y"] == pytest.approx(4.0)
    assert s["rms_F_R"] == 0.0
    assert s["sat_x"] == pytest.approx(0.25) and s["sat_y"] == 0.0


def test_summary_window_is_half_open_and_error_sign_is_actual_minus_reference():
    r = _run()
    s = summary(r, 5.0)  # beta is 0.001 rad from t = 5 s on
    assert s["peak_beta_deg"] == pytest.approx(math.degrees(0.001))
    s = summary(r, 0.0, 2.5)  # the first quarter: saturated throughout
    assert s["sat_x"] == 1.0
    assert np.all(tracking_error(r, "y_w") == -0.01)
    empty = summary(r, 100.0)
    assert math.isnan(empty["rms_e_x_w"]) and math.isnan(empty["sat_x"])


def test_residual_swing_is_the_largest_angle_after_a_time():
    r = _run()
    assert residual_swing(r, 5.0) == pytest.approx(math.degrees(0.05), rel=1e-3)  # alpha
    r.channels["alpha"][:] = 0.0
    assert residual_swing(r, 5.0) == pytest.approx(math.degrees(0.001))
    assert residual_swing(r, 0.0) == pytest.approx(math.degrees(0.02))
    assert math.isnan(residual_swing(r, 1e3))


def test_residual_swing_of_a_window_of_one_sample_is_that_sample():
    r = _run()
    r.channels["alpha"][-1] = -0.03  # the last sample only
    last = float(r.time[-1])
    assert residual_swing(r, last) == pytest.approx(math.degrees(0.03))
    assert residual_swing(r, last - 0.005) == pytest.approx(math.degrees(0.03))  # still one
    assert math.isnan(residual_swing(r, last + 0.005))  # none
