"""The law kernels against independent NumPy statements of the laws, over random
sequences of states: PID with its anti-windup, the anti-swing PID (4.9), the LQR
with integral action, PD + FCMAC with configured inputs against the networks evaluated
one by one, and the actuation stage (feed-forward, rate and force limits)."""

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


def test_configured_inputs_reach_the_networks_the_kernel_evaluates():
    """PD + FCMAC whose networks see chosen inputs (3, 7 and 2 of [x, e]): each sample's
    compensator force and learning step equal those of the FCMAC objects fed the inputs
    gathered by NumPy indexing, learning from their own axis's filtered error."""
    from cranectl.control.pd_fcmac import PDFCMAC
    from cranectl.fcmac import FCMAC, FCMACConfig

    sel = ((0, 5, 10), (1, 3, 6, 8, 11, 4, 2), (9, 12))
    lo = [(-1.0,) * len(t) for t in sel]
    hi = [(1.0,) * len(t) for t in sel]

    def nets():
        return [FCMAC(FCMACConfig(n_inputs=len(t), n_rules=6, lo=a, hi=b, law=law, k_w=40.0,
                                  k_c=1.0, k_b=1.0), seed=k)
                for k, (t, a, b, law) in enumerate(zip(sel, lo, hi, ("full", "weights", "full")))]

    c = PDFCMAC(kp=(400, 300, 200), kd=(80, 60, 40), ts=0.01, networks=nets(), inputs=sel)
    assert c.fused
    ref_nets = nets()
    xs, refs = _sequence(5, n=60)
    for x, r in zip(xs, refs):
        u = c(0.0, x, r)
        e = x[ACT] - r.q[ACT]
        rr = (x[5:][ACT] - r.qd[ACT]) + c.Lam * e
        z = np.concatenate((x, e))
        f = np.array([net(z[list(t)])[0] for net, t in zip(ref_nets, sel)])
        for p, (net, t) in enumerate(zip(ref_nets, sel)):
            net.learn(z[list(t)], rr[p:p + 1], 0.01)
        np.testing.assert_allclose([c.log[f"f_hat_{a}"] for a in "xyR"], f, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u, -c.K * rr - f, rtol=1e-12, atol=1e-9)
    for net, ref in zip(c.nets, ref_nets):
        np.testing.assert_allclose(net.params.W, ref.params.W, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(net.params.c, ref.params.c, rtol=1e-12, atol=1e-12)
    assert np.abs(c.nets[0].params.W).max() > 1e-3  # it learned: the comparison has content


def test_actuation_feedforward_then_rate_then_force_limits():
    """Against a NumPy statement: ``u = clip(clip(u_in + ff, u_prev -/+ rate), u_min,
    u_max)`` with no rate limit on the first sample, and each limit logged where it acted."""
    from cranectl.control import _kernels as K

    rng = np.random.default_rng(2)
    u_min, u_max = np.array([-5.0, -40.0, -3.0]), np.array([4.0, 30.0, 50.0])
    rate, ff = np.array([2.0, np.inf, 0.5]), np.array([0.3, -1.0, 2.0])
    p = np.concatenate([u_min, u_max, rate, ff, [1.0]])
    s = np.zeros(4)
    prev = None
    hits = np.zeros(6)
    for _ in range(300):
        u_in = rng.normal(0.0, 25.0, 3)
        u, lg = u_in.copy(), np.empty(6)
        K.actuation_law(p, s, u, lg)
        v = u_in + ff
        r = v if prev is None else np.clip(v, prev - rate, prev + rate)
        c = np.clip(r, u_min, u_max)
        np.testing.assert_array_equal(u, c)
        np.testing.assert_array_equal(lg, np.concatenate([(r != v), (c != r)]).astype(float))
        np.testing.assert_array_equal(s, np.concatenate([c, [1.0]]))
        prev = c
        hits += lg
    assert hits[[0, 2, 3, 4, 5]].min() > 0 and hits[1] == 0  # every limit acted, but y's rate


def test_smc_kernel_against_a_numpy_statement_of_the_law():
    """Hierarchical SMC (Wang et al. 2004, as in control/smc.py) written with NumPy
    arrays, against the kernel the controller runs, over random states."""
    import math

    from cranectl.control.smc import HierarchicalSMC

    c = HierarchicalSMC(2.0, 1.2, 0.65, fv=(20.0, 15.0, 30.0), fc=(5.0, 3.0, 4.0))
    G, m, M_c, fv, fc, g = c.gains, c.m, c.M_c, c.fv, c.fc, c.g
    xs, refs = _sequence(11)
    for x, ref in zip(xs, refs):
        ref = RefSample(ref.q, ref.qd, np.random.default_rng(int(1e6 * x[0]) % 1000).normal(
            0, 0.3, 5))
        R = max(x[4], 0.05)
        e1, e2 = x[[0, 1]] - ref.q[[0, 1]], x[[5, 6]] - ref.qd[[0, 1]]
        th, thd = x[[2, 3]], x[[7, 8]]
        s1, s2 = G["c1"] * e1 + e2, G["c2"] * th + thd
        S = G["a"] * s1 + s2
        drift = (-fv[:2] * x[[5, 6]] + M_c * g * th) / m
        b1, b2 = 1.0 / m, -1.0 / (m * R)
        u_eq1 = -(G["c1"] * e2 + drift - ref.qdd[[0, 1]]) / b1
        u_eq2 = -(G["c2"] * thd - (drift + g * th) / R) / b2
        den = G["a"] * b1 + b2
        reach = G["kappa"] * S + (G["eta"] + 1.5 * np.abs(den) * fc[:2]) * np.tanh(S / G["phi"])
        u_xy = (G["a"] * b1 * u_eq1 + b2 * u_eq2 - reach) / den
        sR = G["c_R"] * (x[4] - ref.q[4]) + (x[9] - ref.qd[4])
        etaR = G["eta_R"] + 1.5 * fc[2] / M_c
        u_R = (M_c * (ref.qdd[4] - G["c_R"] * (x[9] - ref.qd[4]) - G["kappa_R"] * sR
                      - etaR * math.tanh(sR / G["phi_R"])) - M_c * g + fv[2] * x[9])
        u = c(0.0, x, ref)
        np.testing.assert_allclose(u, [u_xy[0], u_xy[1], u_R], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose([c.log[k] for k in ("S_x", "S_y", "s_R")], [*S, sR],
                                   rtol=1e-12, atol=1e-15)


def test_shaper_kernel_against_interpolated_impulse_sums():
    """The shaped horizontal reference equals sum_i A_i q(t - t_i), q interpolated
    linearly in the whole reference history (numpy.interp; before the start: the first
    sample), with t_i from sqrt(g / R) at the line length given, R varying each sample;
    the feedforward added by DriveFeedforward is m a + f_v v + f_c tanh(v / v_eps)."""
    from cranectl.control.pid import PD
    from cranectl.control.shaping import DriveFeedforward, InputShaper, shaper_impulses

    rng = np.random.default_rng(3)
    n, ts = 900, 0.01
    T = np.arange(n) * ts
    Q = np.cumsum(rng.normal(0, 0.01, (n, 5)), axis=0)
    QD, QDD = rng.normal(0, 0.2, (n, 5)), rng.normal(0, 0.5, (n, 5))
    Rs = 0.6 + 0.5 * np.sin(T / 3.0)
    for kind in ("zv", "zvd", "ei"):
        ff = DriveFeedforward(PD(kp=0.0, kd=0.0, ts=ts), mass=(2.0, 1.5, 1.0), fv=(3.0, 2.0, 1.0),
                              fc=(1.0, 0.5, 0.2), v_eps=0.05, weight=6.0, ts=ts)
        sh = InputShaper(ff, kind, ts=ts)
        x = np.zeros(10)
        for k in range(n):
            x[4] = Rs[k]
            x[9] = 0.0
            u = sh(T[k], x, RefSample(Q[k], QD[k], QDD[k]))
            A, tau = shaper_impulses(kind, np.sqrt(9.81 / Rs[k]), 0.05)
            want = [sum(a * np.interp(T[k] - d, T[:k + 1], H[:k + 1, j]) for a, d in zip(A, tau))
                    if k >= 1 else H[0, j] for H in (Q, QD) for j in (0, 1)]
            got = [sh.log["x_shaped"], sh.log["y_shaped"]]
            np.testing.assert_allclose(got, want[:2], rtol=1e-10, atol=1e-13)
            v = np.array([want[2], want[3], QD[k, 4]])
            np.testing.assert_allclose(u[:2], (np.array([2.0, 1.5]) * np.array(
                [sum(a * np.interp(T[k] - d, T[:k + 1], QDD[:k + 1, j]) for a, d in zip(A, tau))
                 if k >= 1 else QDD[0, j] for j in (0, 1)]) + np.array([3.0, 2.0]) * v[:2]
                + np.array([1.0, 0.5]) * np.tanh(v[:2] / 0.05)), rtol=1e-9, atol=1e-10)
        assert len(sh.state_dict()["shaper.t"]) < n  # what no delay reaches was forgotten
