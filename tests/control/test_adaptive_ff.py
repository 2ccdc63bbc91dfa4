"""The adaptive feed-forward on the reference: its contract, its update law on a plant
whose parameters are known (they converge to them and the error falls), the projection
box, and its place in a config."""

import math
from dataclasses import replace

import numpy as np
import pytest

from cranectl.control._base import check_controller
from cranectl.control.adaptive_ff import AdaptiveFeedforward, adaptation_gains
from cranectl.control.config import (AdaptiveFFConfig, ConfigError, ControllerConfig,
                                     PositionConfig, build_controller, dumps, loads)
from cranectl.control.pid import PD
from cranectl.reference import RefSample

KP, KD, TS = 400.0, 200.0, 0.01


def _aff(tau=0.5, box=1e6, v_eps=0.05):
    gamma, s = adaptation_gains((KD,) * 3, (tau,) * 3, (0.5,) * 3, t_acc=1.0)
    return AdaptiveFeedforward(PD((KP,) * 3, (KD,) * 3, ts=TS), (KP,) * 3, (KD,) * 3, gamma,
                               np.full((3, 4), box), v_eps=v_eps, ts=TS)


def _ref(t, w=1.0, A=0.3):
    q, qd, qdd = np.zeros(5), np.zeros(5), np.zeros(5)
    q[0], qd[0], qdd[0] = A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)
    return RefSample(q, qd, qdd)


def _run(ctrl, T, M=2.0, fv=3.0, fc=4.0, b=1.5, v_eps=0.05, sub=10):
    """One axis (x_w): M x_dd = u - fv v - fc tanh(v / v_eps) - b, the controller at TS,
    the plant by semi-implicit Euler at TS / sub. Returns the errors per sample."""
    x = np.zeros(10)
    errs = []
    for k in range(int(round(T / TS))):
        t = k * TS
        ref = _ref(t)
        u = ctrl(t, x.copy(), ref)[0]
        errs.append(x[0] - ref.q[0])
        h = TS / sub
        for _ in range(sub):
            v = x[5]
            x[5] += h * (u - fv * v - fc * math.tanh(v / v_eps) - b) / M
            x[0] += h * x[5]
    return np.array(errs)


def test_contract():
    check_controller(_aff())


def test_estimates_converge_to_the_plant_and_the_error_falls():
    M, fv, fc, b = 2.0, 3.0, 4.0, 1.5
    T, n_last = 60.0, int(2 * math.pi / TS)  # the last period of the sinusoid
    ctrl = _aff()
    e_aff = _run(ctrl, T, M, fv, fc, b)
    e_pd = _run(PD((KP,) * 3, (KD,) * 3, ts=TS), T, M, fv, fc, b)
    rms = lambda e: float(np.sqrt(np.mean(e[-n_last:] ** 2)))  # noqa: E731
    assert rms(e_aff) < 0.05 * rms(e_pd)
    np.testing.assert_allclose(ctrl.theta[0], [M, fv, fc, b], rtol=0.15)
    # no regressor moves on y and R but the constant, and nothing acts there: they stay 0
    np.testing.assert_array_equal(ctrl.theta[1:], 0.0)


def test_the_sign_of_the_update_matters():
    """The same law with the opposite update sign does worse than PD: the test can tell
    a learning feed-forward from one that only adds force."""
    ctrl = _aff()
    ctrl.gamma = -ctrl.gamma
    ctrl.theta_max = np.full((3, 4), 50.0)
    e_bad = _run(ctrl, 20.0)
    e_pd = _run(PD((KP,) * 3, (KD,) * 3, ts=TS), 20.0)
    assert np.sqrt(np.mean(e_bad ** 2)) > 2 * np.sqrt(np.mean(e_pd ** 2))


def test_the_box_bounds_every_estimate():
    ctrl = _aff(tau=0.05, box=0.5)
    _run(ctrl, 10.0, M=20.0, fv=30.0, fc=40.0, b=15.0)
    assert np.all(np.abs(ctrl.theta) <= 0.5)
    assert np.any(np.abs(ctrl.theta[0]) == 0.5)  # the estimates would leave it: it acts


def test_gain_rule():
    g, s = adaptation_gains((100.0, 100.0, 100.0), (2.0, math.inf, 4.0), (0.5, 0.5, 1.0), 5.0)
    np.testing.assert_allclose(s[2], [0.2, 1.0, 1.0, 1.0])
    np.testing.assert_allclose(g[0], 50.0 / np.array([0.1, 0.5, 1.0, 1.0]) ** 2)
    np.testing.assert_array_equal(g[1], 0.0)  # tau = inf: that axis has no term
    np.testing.assert_allclose(g[2], 25.0 / s[2] ** 2)


def test_config_section_round_trip_and_errors():
    plain = ControllerConfig(position=PositionConfig(kind="pd"))
    assert "[adaptive_ff]" not in dumps(plain)  # off: configs read and write as before
    cfg = plain.replace(adaptive_ff=AdaptiveFFConfig(tau=(2.0, 3.0, math.inf), t_acc=4.0))
    text = dumps(cfg)
    assert "[adaptive_ff]" in text
    assert loads(text) == cfg
    ctrl = build_controller(cfg, ts=TS, warn=False)
    # the feed-forward sits on the position law, under the damper's reference shift
    assert isinstance(ctrl.inner.position, AdaptiveFeedforward)
    ctrl(0.0, np.zeros(10), _ref(0.0))
    assert "aff_m_x" in ctrl.log
    with pytest.raises(ConfigError, match="tau"):
        AdaptiveFFConfig(tau=(2.0, -1.0, 1.0))
    with pytest.raises(ConfigError, match="unknown key"):
        loads(text.replace("t_acc", "t_accel"))


def test_the_tuner_tunes_the_adaptation_times_only_where_the_base_has_them():
    from cranectl.control.config import packaged_config
    from cranectl.tune import default_space

    plain = default_space(packaged_config("industrial-base"))
    assert not any(n.startswith("adaptive_ff") for n in plain.names)
    base = packaged_config("industrial-base-aff")
    half_on = base.replace(adaptive_ff=AdaptiveFFConfig(tau=(2.0, math.inf, 2.0)))
    sp = default_space(half_on)
    taus = [n for n in sp.names if n.startswith("adaptive_ff")]
    assert taus == ["adaptive_ff.tau.0", "adaptive_ff.tau.2"]
    u = [0.5] * len(sp)
    u[sp.names.index("adaptive_ff.tau.2")] = 1.0
    cfg = sp.apply(half_on, u)
    assert cfg.adaptive_ff.tau[1] == math.inf and cfg.adaptive_ff.tau[2] == pytest.approx(30.0)


def test_a_prior_starts_the_estimates_and_the_learning_corrects_it():
    """theta0 is where the estimates start (and restart on reset); with it at the plant's
    truth the start has no transient to learn; a wrong prior is learned away."""
    M, fv, fc, b = 2.0, 3.0, 4.0, 1.5
    true = np.zeros((3, 4))
    true[0] = [M, fv, fc, b]
    gamma, _ = adaptation_gains((KD,) * 3, (0.5,) * 3, (0.5,) * 3, t_acc=1.0)
    make = lambda th: AdaptiveFeedforward(PD((KP,) * 3, (KD,) * 3, ts=TS), (KP,) * 3,  # noqa: E731
                                          (KD,) * 3, gamma, np.full((3, 4), 1e6),
                                          v_eps=0.05, ts=TS, theta0=th)
    c = make(true)
    np.testing.assert_array_equal(c.theta, true)
    first = lambda e: float(np.sqrt(np.mean(e[:200] ** 2)))  # noqa: E731  the first 2 s
    e_prior = _run(c, 10.0, M, fv, fc, b)
    e_none = _run(_aff(), 10.0, M, fv, fc, b)
    assert first(e_prior) < 0.5 * first(e_none)  # (the reference starts at 0.3 m/s: a step)
    c.reset()
    np.testing.assert_array_equal(c.theta, true)  # reset returns to the prior
    wrong = true.copy()
    wrong[0] *= 0.5
    w = make(wrong)
    _run(w, 60.0, M, fv, fc, b)
    np.testing.assert_allclose(w.theta[0], true[0], rtol=0.15)  # learned away
    with pytest.raises(ValueError, match="theta0"):
        make(np.zeros((3, 3)))


def test_the_prior_in_a_config_round_trips_and_one_beyond_the_drive_is_named():
    cfg = ControllerConfig(position=PositionConfig(kind="pd")).replace(
        adaptive_ff=AdaptiveFFConfig(tau=(2.0, 2.0, 2.0), m0=(8.6, 2.1, 1.3),
                                     fv0=(100.0, 82.0, 75.0), fc0=(5.0, 7.5, 10.0)))
    assert loads(dumps(cfg)) == cfg
    ctrl = build_controller(cfg, ts=TS, warn=False)
    aff = ctrl.inner.position
    np.testing.assert_array_equal(aff.theta[:, 0], [8.6, 2.1, 1.3])
    np.testing.assert_array_equal(aff.theta[:, 2], [5.0, 7.5, 10.0])
    np.testing.assert_array_equal(aff.theta[:, 3], 0.0)
    with pytest.raises(ConfigError, match=r"adaptive_ff\.m0\[1\] = 1e\+06"):
        build_controller(cfg.replace(adaptive_ff=replace(cfg.adaptive_ff,
                                                         m0=(8.6, 1e6, 1.3))), ts=TS)
    with pytest.raises(ConfigError, match="fc0"):
        AdaptiveFFConfig(fc0=(1.0, float("nan"), 0.0))


def test_a_prior_outside_the_box_is_refused_naming_the_term_and_axis():
    gamma, _ = adaptation_gains((KD,) * 3, (0.5,) * 3, (0.5,) * 3, t_acc=1.0)
    th = np.zeros((3, 4))
    th[1, 2] = 3.0  # the Coulomb term on y, beyond a box of 2
    with pytest.raises(ValueError, match="fc on y, 3, is outside the box"):
        AdaptiveFeedforward(PD((KP,) * 3, (KD,) * 3, ts=TS), (KP,) * 3, (KD,) * 3, gamma,
                            np.full((3, 4), 2.0), ts=TS, theta0=th)
    th[1, 2] = 2.0  # on the box's edge: inside
    AdaptiveFeedforward(PD((KP,) * 3, (KD,) * 3, ts=TS), (KP,) * 3, (KD,) * 3, gamma,
                        np.full((3, 4), 2.0), ts=TS, theta0=th)
