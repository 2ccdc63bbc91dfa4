"""The safety supervisor, sample by sample: plausibility, limits, the safe state."""

import math

import numpy as np
import pytest

from cranectl.realtime import SafetyLimits, Supervisor

TS = 0.01


class Learner:
    """Stands in for a controller: only its ``learning`` switch matters here."""

    learning = True


def _sup(**changes):
    lim = SafetyLimits(**changes)
    log = []
    ctrl = Learner()
    return Supervisor(lim, TS, controller=ctrl, log=log.append), log, ctrl


def _feed(sup, n, q0=(0.0, 0.0, 0.0, 0.0, 0.6), dq=(0.0,) * 5, t0=0.0):
    q = np.array(q0, float)
    ok = True
    for k in range(n):
        t = t0 + k * TS
        ok = sup.check(t, t, q + k * np.array(dq), True)
    return ok


def test_plausible_samples_pass_and_the_controller_runs():
    sup, log, ctrl = _sup()
    assert _feed(sup, 20, dq=(1e-3, -1e-3, 1e-3, 0.0, 0.0))
    assert not sup.faulted and log == [] and ctrl.learning


@pytest.mark.parametrize("bad, cause", [
    ((float("nan"), 0, 0, 0, 0.6), "non-finite measurement of x_w"),
    ((0, 0, 0, float("inf"), 0.6), "non-finite measurement of beta"),
    ((0.05, 0, 0, 0, 0.6), "implausible jump of x_w"),
    ((0, 0, 0.2, 0, 0.6), "implausible jump of alpha"),
])
def test_implausible_measurement_is_a_fault_at_once_and_freezes_the_controller(bad, cause):
    sup, log, ctrl = _sup()
    _feed(sup, 5)
    usable = sup.check(5 * TS, 5 * TS, np.array(bad, float), True)
    assert not usable and sup.faulted
    assert cause in log[-1].cause and log[-1].t == pytest.approx(5 * TS)
    assert ctrl.learning is False
    # the safe command is what this very period writes
    u = sup.command(5 * TS, np.array([30.0, 30.0, -12.0]), np.array([0, 0, 0, 0, 0.6]),
                    np.array([0.1, -0.1, 0, 0, 0.0]))
    assert u[0] < 0 < u[1]  # braking against the motion, not the controller's push


def test_stale_samples_are_tolerated_then_a_fault():
    sup, log, _ = _sup(max_stale=3)
    _feed(sup, 5)
    q = np.array([0, 0, 0, 0, 0.6])
    for i in range(3):
        assert not sup.check((5 + i) * TS, 4 * TS, q, True)  # same time stamp: stale
    assert not sup.faulted
    assert not sup.check(8 * TS, 4 * TS, q, True)
    assert sup.faulted and "4 samples in a row stale" in log[-1].cause
    sup2, log2, _ = _sup(max_stale=0)
    _feed(sup2, 3)
    sup2.check(3 * TS, 3 * TS, q, False)
    assert sup2.faulted and "missing" in log2[-1].cause


def test_travel_end_brakes_before_the_end_not_at_it():
    sup, log, _ = _sup(travel_x=(-0.75, 0.75), brake_decel=1.0, brake_margin=0.02, k_brake=150.0)
    _feed(sup, 2)
    v = np.array([0.3, 0, 0, 0, 0])
    # braking distance at 0.3 m/s: 0.045 m + 0.02 m margin -> brake from x = 0.685 m
    far = sup.command(0.1, np.array([20.0, 0, 0]), np.array([0.6, 0, 0, 0, 0.6]), v)
    assert far[0] > 0 and not sup.intervened[0]
    near = sup.command(0.11, np.array([20.0, 0, 0]), np.array([0.69, 0, 0, 0, 0.6]), v)
    assert near[0] < 0 and sup.intervened[0] and not sup.faulted
    # moving away from the end is left alone
    away = sup.command(0.12, np.array([-5.0, 0, 0]), np.array([0.69, 0, 0, 0, 0.6]), -v)
    assert not sup.intervened[0] and away[0] == pytest.approx(-5.0)


def test_range_faults():
    for q, cause in (((0.8, 0, 0, 0, 0.6), "x_w=0.8000 m beyond travel"),
                     ((0, -0.8, 0, 0, 0.6), "y_w=-0.8000 m beyond travel"),
                     ((0, 0, 0, 0, 1.6), "line length R=1.6000 m outside"),
                     ((0, 0, 0.4, 0, 0.6), "swing alpha=22.9 deg beyond 20.1 deg")):
        sup, log, _ = _sup(v_max=(100.0,) * 5)
        _feed(sup, 2)
        sup.check(0.02, 0.02, np.array(q, float), True)
        assert sup.faulted and cause in log[-1].cause, log


def test_force_and_rate_limits():
    sup, _, _ = _sup(force_max=(40.0, 40.0, 40.0), force_rate=(1000.0, 1000.0, 1000.0))
    _feed(sup, 2)
    q, v = np.array([0, 0, 0, 0, 0.6]), np.zeros(5)
    u = sup.command(0.0, np.array([100.0, -5.0, 0.0]), q, v)
    np.testing.assert_allclose(u, [10.0, -5.0, 0.0])  # 1000 N/s * 10 ms per period
    assert sup.sat.tolist() == [1.0, 0.0, 0.0]
    for k in range(6):
        u = sup.command(0.01 * (k + 1), np.array([100.0, -5.0, 0.0]), q, v)
    assert u[0] == pytest.approx(40.0)


def test_saturation_held_is_an_overload_fault():
    sup, log, _ = _sup(saturation_time=0.5, stuck_time=10.0)
    q = np.array([0, 0, 0, 0, 0.6])
    for k in range(60):
        t = k * TS
        qk = q + np.array([1e-3 * k, 0, 0, 0, 0])  # moving: not stuck, only saturated
        sup.check(t, t, qk, True)
        if sup.faulted:
            break
        sup.command(t, np.array([90.0, 0.0, 0.0]), qk, np.array([0.1, 0, 0, 0, 0]))
    assert sup.faulted and "F_x saturated at 40 N" in log[-1].cause
    assert 0.5 <= log[-1].t <= 0.55


def test_stuck_encoder_under_full_force_is_a_fault():
    sup, log, _ = _sup(stuck_time=0.3)
    q = np.array([0.1, 0, 0, 0, 0.6])
    for k in range(50):
        t = k * TS
        sup.check(t, t, q, True)  # the encoder never changes
        if sup.faulted:
            break
        sup.command(t, np.array([35.0, 0.0, 0.0]), q, np.zeros(5))
    assert sup.faulted and "x_w encoder stuck or axis jammed" in log[-1].cause
    # a hoist holding a heavy load at rest is not "stuck"
    sup2, _, _ = _sup(stuck_time=0.3)
    for k in range(50):
        sup2.check(k * TS, k * TS, q, True)
        sup2.command(k * TS, np.array([0.0, 0.0, -35.0]), q, np.zeros(5))
    assert not sup2.faulted


def _accelerate(sup, accel, angle, n=400, v0=0.0, axis=0):
    """The trolley (axis 0: x_w, 1: y_w) at constant acceleration from v0 while the
    swing encoder of that axis reads ``angle`` throughout."""
    for k in range(n):
        t = k * TS
        q = np.array([0.0, 0.0, 0.0, 0.0, 0.6])
        q[axis] = v0 * t + 0.5 * accel * t * t
        q[2 + axis] = angle
        sup.check(t, t, q, True)
        if sup.faulted:
            return t
    return None


def test_stuck_swing_encoder_while_the_axis_changes_speed():
    # speeding up at 0.2 m/s^2 needs the payload to lag by about 1.2 deg: a frozen 0.57 deg
    # (the wrong sign, too) cannot be right; caught once the window (2 s) has passed
    sup, log, _ = _sup(stuck_window=2.0, stuck_dv=0.1)
    t = _accelerate(sup, 0.2, 0.01)
    assert t is not None and 2.0 <= t <= 2.1
    assert "alpha encoder stuck" in log[-1].cause
    sup, log, _ = _sup()
    assert _accelerate(sup, -0.2, 0.0, axis=1) is not None
    assert "beta encoder stuck" in log[-1].cause


def test_a_still_swing_encoder_is_no_fault_where_physics_allows_it():
    # constant speed over any distance: the payload hangs still
    sup, _, _ = _sup()
    assert _accelerate(sup, 0.0, 0.0, v0=0.25, n=280) is None  # 0.7 m in 2.8 s
    # constant acceleration with the angle that produces it, -g tan(a0) = accel
    a0 = 0.01
    sup, _, _ = _sup()
    assert _accelerate(sup, -9.81 * math.tan(a0), a0, n=300) is None  # 0.44 m in 3 s
    # the slow sweep of a circle at 0.2 rad/s: the swing stays within one encoder step
    sup, _, _ = _sup()
    for k in range(1500):
        t = k * TS
        q = np.array([0.5 * math.sin(0.2 * t), 0.5 * math.cos(0.2 * t), 0.0, 0.0, 0.6])
        sup.check(t, t, q, True)
    assert not sup.faulted


def test_safe_state_holds_the_load_and_brakes_then_reset():
    sup, log, ctrl = _sup(k_brake=100.0, kp_hold=300.0, kd_hold=60.0)
    q = np.array([0.1, 0.2, 0, 0, 0.6])
    for k in range(100):  # the hoist has been holding with -12.75 N
        sup.check(k * TS, k * TS, q, True)
        sup.command(k * TS, np.array([0.0, 0.0, -12.75]), q, np.zeros(5))
    sup.estop("API")
    sup.check(1.0, 1.0, q, True)
    assert sup.faulted and log[-1].kind == "estop" and "emergency stop: API" in log[-1].cause
    v = np.array([0.2, -0.1, 0, 0, 0.0])
    u = sup.command(1.0, np.array([40.0, 40.0, 40.0]), q, v)
    assert u[0] == pytest.approx(-20.0) and u[1] == pytest.approx(10.0)
    assert u[2] == pytest.approx(-12.75, abs=1e-6)  # the load is held, not dropped
    qd = q + np.array([0, 0, 0, 0, 0.01])  # the line pays out 1 cm: the hold pulls back
    u = sup.command(1.01, None, qd, np.zeros(5))
    assert u[2] == pytest.approx(-12.75 - 3.0, abs=1e-6)
    assert ctrl.learning is False
    # reset is explicit, and refused without a plausible measurement
    sup._q_last[:] = np.nan
    assert not sup.reset(1.1) and sup.faulted
    sup._q_last[:] = q
    assert sup.reset(1.1) and not sup.faulted and ctrl.learning is True
    kinds = [e.kind for e in log]
    assert kinds == ["estop", "reset", "reset"] and "refused" in log[1].cause


def test_non_finite_controller_output_is_a_fault():
    sup, log, _ = _sup()
    _feed(sup, 2)
    u = sup.command(0.02, np.array([np.nan, 0, 0]), np.array([0, 0, 0, 0, 0.6]), np.zeros(5))
    assert sup.faulted and "non-finite" in log[-1].cause and np.all(np.isfinite(u))


@pytest.mark.parametrize("bad, word", [(np.zeros((3, 1)), "shape (3, 1)"),
                                       (np.zeros(4), "array([0., 0., 0., 0.])")])
def test_ill_shaped_controller_output_is_a_fault_named_in_one_line(bad, word):
    sup, log, _ = _sup()
    _feed(sup, 2)
    u = sup.command(0.02, bad, np.array([0, 0, 0, 0, 0.6]), np.zeros(5))
    assert sup.faulted and np.all(np.isfinite(u))
    cause = log[-1].cause
    assert "\n" not in cause and word in cause, cause


def test_limits_validate():
    with pytest.raises(ValueError, match="swing_max"):
        SafetyLimits(swing_max=-1.0)
    with pytest.raises(ValueError, match="travel_x"):
        SafetyLimits(travel_x=(1.0, -1.0))
    with pytest.raises(ValueError, match="force_max"):
        SafetyLimits(force_max=(1.0, math.nan, 1.0))
