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


def _campaign_run(n, dt=0.02, status="ok"):
    t = np.arange(n) * dt
    ch = {k: np.zeros(n) for k in ("x_w", "y_w", "R", "x_w_ref", "y_w_ref", "R_ref", "alpha",
                                   "beta", "F_x", "F_y", "F_R", "F_x_cmd", "F_y_cmd", "F_R_cmd",
                                   "sat_x", "sat_y", "sat_R")}
    return SimResult(t, ch, {}, {}, status)


def test_run_metrics_on_a_run_built_sample_by_sample():
    """Each entry of the campaign's run metrics on a small run whose value is known: the
    integrals are left Riemann sums over the samples (the last sample holds no interval)."""
    from cranectl.metrics import run_metrics

    r = _campaign_run(6, dt=0.02)
    c = r.channels
    c["x_w"][:] = [0.0, 0.03, 0.0, 0.0, 0.01, 0.004]
    c["y_w"][:] = [0.0, 0.04, 0.0, 0.0, 0.0, 0.003]  # |e| = 0, 0.05, 0, 0, 0.01, 0.005
    c["alpha"][:] = 0.03
    c["beta"][:] = [0.04, -0.04, 0.04, -0.04, 0.04, 0.04]  # sqrt(a^2 + b^2) = 0.05 rad
    c["F_x"][:] = [1.0, 2.0, 0.0, 0.0, 0.0, 9.0]
    c["F_R"][:] = [0.0, 0.0, -3.0, 0.0, 0.0, 0.0]
    c["F_y_cmd"][:] = [0.0, 1.0, 0.0, 2.0, 2.0, 50.0]  # TV up to the last held sample: 1+1+2
    c["sat_y"][:] = [0, 1, 1, 0, 0, 1]
    m = run_metrics(r, t_stop=0.04)  # at rest from the third sample
    assert m["ise"] == pytest.approx((0.05 ** 2 + 0.01 ** 2) * 0.02)
    assert m["final_error"] == pytest.approx(0.005)
    # outside the 2 cm band after t_stop: none (0.01 and 0.005 m are inside)
    assert m["settling_time"] == 0.0
    assert m["settling_time"] == run_metrics(r, t_stop=0.04, band=0.02)["settling_time"]
    # a 5 mm band: outside at t = 0.08 s (0.01 m); inside from the next sample, 0.10 s
    assert run_metrics(r, t_stop=0.04, band=0.006)["settling_time"] == pytest.approx(0.06)
    assert m["rms_swing"] == pytest.approx(math.degrees(0.05))
    assert m["peak_swing"] == pytest.approx(math.degrees(0.04))
    assert m["residual_swing"] == pytest.approx(math.degrees(0.04))
    assert m["effort"] == pytest.approx((1.0 + 4.0 + 9.0) * 0.02)  # the last 9 N holds no time
    assert m["peak_force"] == 9.0
    assert m["command_tv"] == pytest.approx(4.0)
    assert m["time_saturated"] == pytest.approx(2 * 0.02)
    assert m["diverged"] == 0.0
    d = run_metrics(_campaign_run(6, status="diverged: R=2 outside [0, 1.6] at t=0.1 s"), 0.04)
    assert d["diverged"] == 1.0 and d["final_error"] == math.inf


def test_run_metrics_of_runs_of_one_and_two_samples():
    from cranectl.metrics import run_metrics

    one = run_metrics(_campaign_run(1), t_stop=0.0)
    assert one["ise"] == 0.0 and one["effort"] == 0.0 and one["command_tv"] == 0.0
    two = _campaign_run(2)
    two.channels["F_x_cmd"][:] = [3.0, -1.0]
    two.channels["x_w"][:] = [0.1, 0.0]
    m = run_metrics(two, t_stop=1.0)  # the reference never stops within the run
    assert m["command_tv"] == 0.0  # one held sample: no change of command
    assert m["ise"] == pytest.approx(0.01 * 0.02)
    assert math.isnan(m["residual_swing"]) and m["settling_time"] == math.inf
