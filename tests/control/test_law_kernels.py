"""The law kernels against independent NumPy statements of the laws, over random
sequences of states: PID with its anti-windup, the anti-swing PID (4.9) and the LQR
with integral action."""

from __future__ import annotations

import numpy as np

from cranectl.control import PID, AntiSwingPID
from cranectl.control.lqr import LQI
from cranectl.reference import RefSample

ACT = [0, 1, 4]


def _sequence(seed, n=200, scale=1.0):
    rng = np.random.default_rng(seed)
    xs = np.zeros((n, 10))
    xs[:, :2] = rng.uniform(-0.5, 0.5, (n, 2)) * scale
    xs[:, 2:4] = rng.uniform(-0.1, 0.1, (n, 2))
    xs[:, 4] = rng.uniform(0.4, 0.9, n)
    xs[:, 5:] = rng.normal(0.0, 0.2, (n, 5))
    refs = []
    for _ in range(n):
        q, qd = np.zeros(5), np.zeros(5)
        q[ACT] = rng.uniform(-0.3, 0.3, 3) + [0, 0, 0.6]
        qd[ACT] = rng.normal(0, 0.1, 3)
        refs.append(RefSample(q, qd, np.zeros(5)))
    return xs, refs


def test_pid_with_clamping_anti_windup():
    kp, kd, ki = np.array([50.0, 40.0, 30.0]), np.array([20.0, 15.0, 10.0]), np.array([8.0, 6.0, 4.0])
    u_max = np.array([5.0, 5.0, 5.0])
    c = PID(kp, kd, ki, ts=0.01, u_max=u_max)
    xs, refs = _sequence(1, scale=2.0)
    I = np.zeros(3)
    blocked = 0
    for x, r in zip(xs, refs):
        e, ed = x[ACT] - r.q[ACT], x[5:][ACT] - r.qd[ACT]
        want = -kp * e - kd * ed - ki * I
        got = c(0.0, x, r)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)
        # the integral is not advanced where |u| is beyond the limit and the step would
        # push u further out (-ki e has the sign of u)
        block = (np.abs(want) > u_max) & (np.sign(-ki * e) == np.sign(want))
        blocked += block.sum()
        I = I + np.where(block, 0.0, e * 0.01)
        np.testing.assert_allclose(c.integral, I, rtol=1e-13, atol=1e-15)
    assert 0 < blocked < 3 * len(xs)  # both branches taken


def test_antiswing_pid_is_eq_4_9():
    kp, kd, ki = (2.5, 15.0), (18.0, 10.0), (0.4, 0.6)
    c = AntiSwingPID(kp, kd, ki, ts=0.01, scale=1.5)
    xs, refs = _sequence(2)
    I = np.zeros(2)
    for x, r in zip(xs, refs):
        ang, rate = x[[2, 3]], x[[7, 8]]
        want = 1.5 * (np.array(kp) * ang + np.array(kd) * rate + np.array(ki) * I)
        got = c(0.0, x, r)
        np.testing.assert_allclose(got[:2], want, rtol=1e-13, atol=1e-13)
        assert got[2] == 0.0
        I = I + ang * 0.01
    np.testing.assert_allclose(c.integral, I, rtol=1e-13)


def test_lqi_state_feedback_with_integral():
    rng = np.random.default_rng(3)
    K = rng.normal(0.0, 20.0, (3, 13))
    u0 = np.array([0.0, 0.0, -12.0])
    u_max = np.array([30.0, 30.0, 30.0])
    c = LQI(K, u0, ts=0.01, u_max=u_max)
    xs, refs = _sequence(4)
    I = np.zeros(3)
    blocked = 0
    for x, r in zip(xs, refs):
        e = x - np.concatenate([r.q, r.qd])
        want = u0 - K[:, :10] @ e - K[:, 10:] @ I
        got = c(0.0, x, r)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-10)
        ea = e[ACT]
        block = (np.abs(want) > u_max) & (np.sign(-K[:, 10:] @ ea) == np.sign(want))
        blocked += block.sum()
        I = I + np.where(block, 0.0, ea * 0.01)
        np.testing.assert_allclose(c.integral, I, rtol=1e-12, atol=1e-15)
    assert 0 < blocked < 3 * len(xs)
