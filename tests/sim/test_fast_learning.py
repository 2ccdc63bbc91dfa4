"""The compiled loop against the per-sample loop for the compensators of
:mod:`cranectl.control._learning_kernels` (the tiled fuzzy CMAC), bit for bit: every
state, force and logged channel, the learned parameters written back, the last firing;
through the campaigns' noisy sensor, with learning off, with a hashed table, and in a
run that diverges. And the law's kernel against the generic PD + FCMAC path (the
networks' own calls, the PD arithmetic in NumPy), an independent composition."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cranectl.control import registry
from cranectl.plant import CraneModel, _kernels
from cranectl.reference import Circle, PointToPoint
from cranectl.sim import simulate
from cranectl.sim.loop import compiled_engine_for

pytestmark = pytest.mark.skipif(not _kernels.COMPILED, reason="Numba not active")

MODEL = CraneModel("chapter")
REF = Circle(R_d=0.6)


def _build(name, **kw):
    return registry.build(name, ts=0.01, u_max=MODEL.params.limits.u_max, model=MODEL, R_d=0.6,
                          **kw)


def _bitwise(a, b):
    assert a.status == b.status
    assert list(a.channels) == list(b.channels)
    for k in a.channels:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _states_equal(c1, c2):
    s1, s2 = c1.state_dict(), c2.state_dict()
    assert list(s1) == list(s2)
    for k in s1:
        np.testing.assert_array_equal(s2[k], s1[k], err_msg=k)
    assert list(c1.log) == list(c2.log)
    np.testing.assert_array_equal(list(c2.log.values()), list(c1.log.values()))


def _pair(make, duration, ref=REF, sensor=None, **kw):
    c1, c2 = make(), make()
    s1, s2 = (None, None) if sensor is None else (sensor(), sensor())
    assert compiled_engine_for(MODEL, c2, s2) is not None
    a = simulate(MODEL, c1, ref, duration, engine="python", sensor=s1, **kw)
    b = simulate(MODEL, c2, ref, duration, engine="compiled", sensor=s2, **kw)
    assert b.meta["engine"] == "compiled"
    return a, b, c1, c2


def _noise(n, seed=5):
    rng = np.random.default_rng(seed)
    out = rng.normal(0.0, 1.0, (n, 5))
    out[:, [0, 1, 4]] *= 3e-4
    out[:, [2, 3]] *= 1.5e-3
    return out


def _tiled_nets(ctrl):
    pos = getattr(ctrl, "position", ctrl)
    return pos.nets


# ---------------------------------------------------------------- PD + tiled FCMAC


@pytest.mark.parametrize("name", ["pd+tiled", "pd+tiled+antiswing", "pd+tiled+damper"])
def test_tiled_compensators_compiled_equal_the_per_sample_loop_bit_for_bit(name):
    """20 s of the circle: every channel, the learned tables and the networks' last
    firing (written back from the compiled loop) are the same bits."""
    a, b, c1, c2 = _pair(lambda: _build(name), 20.0)
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)
    for n1, n2 in zip(_tiled_nets(c1), _tiled_nets(c2)):
        np.testing.assert_array_equal(n1.last_phi, n2.last_phi)
        assert n1.last_phi.sum() == pytest.approx(1.0)
    assert np.ptp(a["ctrl.norm_W_x"]) > 0 and np.ptp(a["ctrl.norm_sigma_y"]) > 0  # it learned


def test_tiled_through_the_campaign_sensor_with_a_payload_force():
    from cranectl.campaigns.design import manoeuvre
    from cranectl.sim.sensors import NoisySensor

    ref, _, dur = manoeuvre("p2p-stop", 0.7, 0.5)
    noise = _noise(int(dur / 0.01) + 1)
    fp = np.random.default_rng(2).normal(0.0, 1.0, (int(round(dur / 0.01)), 3))
    a, b, c1, c2 = _pair(lambda: _build("pd+tiled+damper"), dur, ref=ref,
                         sensor=lambda: NoisySensor(noise), payload_force=fp)
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)


def test_tiled_learning_off_hashed_tables_and_the_weights_law():
    """A hashed weight table (collisions), Theorem 4.1 on one axis, and learning off."""
    from cranectl.control import Composite, AntiSwingPID
    from cranectl.control.pd_fcmac import PDFCMAC, make_networks

    def make(learn=True):
        nets = make_networks(kind="tiled", memory_size=97, resolution=32)
        nets[1] = make_networks(kind="tiled", law="weights")[1]
        return Composite(PDFCMAC(ts=0.01, networks=nets, learn=learn), AntiSwingPID(ts=0.01))

    a, b, c1, c2 = _pair(make, 10.0)
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)
    a, b, c1, c2 = _pair(lambda: make(False), 3.0)
    _bitwise(a, b)
    assert np.ptp(a["ctrl.norm_W_x"]) == 0  # nothing learned


def test_tiled_configured_inputs_run_compiled():
    """A built config whose networks are tiled (inputs of its own choice)."""
    import warnings

    from cranectl.control.config import build_controller, load_config, packaged_config_path

    cfg = load_config(packaged_config_path("chapter-base"))  # rates among the inputs
    comp = cfg.compensator
    cfg = cfg.replace(compensator=replace(
        comp, x=replace(comp.x, network="tiled", resolution=16, block=4, n_layers=3,
                        robust="none"),
        y=replace(comp.y, network="tiled", robust="none"),
        R=replace(comp.R, network="tiled", robust="none", inputs=("R", "e_R"),
                  lo=comp.R.lo[:1] + comp.R.lo[2:], hi=comp.R.hi[:1] + comp.R.hi[2:])))

    def make():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return build_controller(cfg, ts=0.01)

    a, b, c1, c2 = _pair(make, 6.0)
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)


def test_a_diverging_tiled_run_stops_alike():
    """Rate gains far too high for the sample time, unsaturated: both loops stop at the
    same sample with the same status, and the tables after the stop agree."""
    from cranectl.control.pd_fcmac import PDFCMAC, make_networks

    def make():
        return PDFCMAC(kp=(10.0, 10.0, 10.0), kd=(2000.0, 2000.0, 10.0), ts=0.01,
                       networks=make_networks(kind="tiled"))

    a, b, c1, c2 = _pair(make, 20.0, saturate=False, x0=[0.0, 0.5, 0.05, 0, 0.6, 0, 0, 0, 0, 0])
    assert a.status.startswith("diverged"), a.status
    assert len(a) < 2000
    _bitwise(a, b)
    _states_equal(c1, c2)


def test_the_tiled_law_kernel_is_the_networks_own_steps():
    """The compiled law (one call per sample) against the generic PD + FCMAC path, where
    each network is called and taught by its own methods and the PD arithmetic is
    NumPy's: the same forces, parameters and log, bit for bit, over random states."""
    from cranectl.control.pd_fcmac import PDFCMAC, make_networks
    from cranectl.reference import RefSample

    def make():
        return PDFCMAC(ts=0.01, networks=make_networks(kind="tiled", memory_size=501))

    fused, generic = make(), make()
    assert fused._tiled is not None
    generic._tiled = None  # the generic path: net(s), net.learn(s, r, dt)
    rng = np.random.default_rng(7)
    for _ in range(300):
        x = rng.normal(0.0, 1.0, 10) * [0.4, 0.4, 0.03, 0.03, 0.3, 0.2, 0.2, 0.1, 0.1, 0.1]
        x[4] += 0.7
        ref = RefSample(rng.normal(0.0, 0.3, 5), rng.normal(0.0, 0.2, 5), np.zeros(5))
        np.testing.assert_array_equal(fused(0.0, x, ref), generic(0.0, x, ref))
        assert fused.log == generic.log
    _states_equal(fused, generic)
    x[0] = np.nan
    with pytest.raises(ValueError, match="needs a finite state"):
        fused(0.0, x, ref)
    _states_equal(fused, generic)  # a refused sample changes nothing


def test_the_norms_are_a_fixed_order_sum_of_squares():
    from cranectl.fcmac._tiled import _sumsq, sumsq

    rng = np.random.default_rng(1)
    for n in (0, 1, 3, 4, 5, 17, 1944):
        a = rng.normal(0.0, 1.0, n)
        assert sumsq(a) == _sumsq(a)  # compiled and plain Python: the same order
        assert sumsq(a) == pytest.approx(float(a @ a), rel=1e-13, abs=0)


def test_a_recording_tiled_controller_keeps_the_per_sample_loop():
    c = _build("pd+tiled", record=True)
    assert compiled_engine_for(MODEL, c) is None
    res = simulate(MODEL, c, PointToPoint(), 0.05)
    assert res.meta["engine"] == "python" and "ctrl.phi_x_0" in res.channels


# ---------------------------------------------------------------- switching ensemble


def _ensemble(ctrl):
    ctrl = getattr(ctrl, "inner", ctrl)  # a built config's actuation stage
    return getattr(ctrl, "position", ctrl).ensemble


def _same_switching(c1, c2):
    e1, e2 = _ensemble(c1), _ensemble(c2)
    assert e1.switches == e2.switches
    assert (e1.driver, e1.since, e1.n_switches) == (e2.driver, e2.since, e2.n_switches)
    assert (e1.last_driver, e1.last_switched) == (e2.last_driver, e2.last_switched)


@pytest.mark.parametrize("name", ["pd+switching", "pd+switching+antiswing"])
def test_the_switching_ensemble_compiled_equals_the_per_sample_loop_bit_for_bit(name):
    """Six candidates (dense 10/20/50, tiled m = 16/32, Albus) learning side by side: every
    channel, every candidate's parameters, the index, the switches (at least one)."""
    a, b, c1, c2 = _pair(lambda: _build(name), 12.0)
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)
    _same_switching(c1, c2)
    assert _ensemble(c1).switches  # the rule did act


def _switching_config(dwell=0.3):
    """A built config: candidates of all three kinds on the compensator's own inputs,
    dense ones with robust modes (dead zone, projection, sigma-modification), a short
    dwell time so that the driver changes often."""
    from cranectl.control.config import load_config, packaged_config_path

    cfg = load_config(packaged_config_path("chapter-base"))  # rates among the inputs
    comp = cfg.compensator
    comp = replace(comp, x=replace(comp.x, robust="deadzone"),
                   y=replace(comp.y, robust="projection"),
                   R=replace(comp.R, robust="sigma", law="weights", w_init=0.0))
    return cfg.replace(position=replace(cfg.position, kind="pd+switching"), compensator=comp,
                       switching=replace(cfg.switching,
                                         candidates=("dense10", "tiled16", "albus", "dense20"),
                                         dwell=dwell, hysteresis=0.0, alpha=1.0, lam=2.0))


def test_a_configured_ensemble_with_robust_modes_through_the_sensor_is_the_same():
    import warnings

    from cranectl.campaigns.design import manoeuvre
    from cranectl.control.config import build_controller
    from cranectl.sim.sensors import NoisySensor

    cfg = _switching_config()

    def make():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return build_controller(cfg, ts=0.01)

    ref, _, dur = manoeuvre("circle", 0.7, 0.25)
    noise = _noise(int(dur / 0.01) + 1, seed=8)
    fp = np.random.default_rng(3).normal(0.0, 1.0, (int(round(dur / 0.01)), 3))
    a, b, c1, c2 = _pair(make, dur, ref=ref, sensor=lambda: NoisySensor(noise),
                         payload_force=fp)
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)
    _same_switching(c1, c2)
    assert len(_ensemble(c1).switches) >= 2
    c2.learning = False  # and a run that learns nothing, from where this one ended
    c1.learning = False
    c1.reset(), c2.reset()
    a = simulate(MODEL, c1, ref, 3.0, engine="python")
    b = simulate(MODEL, c2, ref, 3.0, engine="compiled")
    _bitwise(a, b)
    _states_equal(c1, c2)


def test_a_diverging_ensemble_run_stops_alike():
    from cranectl.control.ensemble import PDSwitching

    def make():
        return PDSwitching(kp=(10.0, 10.0, 10.0), kd=(2000.0, 2000.0, 10.0), ts=0.01, dwell=0.1)

    a, b, c1, c2 = _pair(make, 20.0, saturate=False, x0=[0.0, 0.5, 0.05, 0, 0.6, 0, 0, 0, 0, 0])
    assert a.status.startswith("diverged"), a.status
    _bitwise(a, b)
    _states_equal(c1, c2)
    _same_switching(c1, c2)


def test_the_switching_kernel_is_the_ensembles_own_step():
    """The compiled law against the generic path (SwitchingEnsemble.step calling each
    network's own methods, NumPy for the index and the PD law): the same forces, log,
    parameters, index and switches over random states, with switches happening."""
    from cranectl.control.config import build_controller
    from cranectl.reference import RefSample

    cfg = _switching_config(dwell=0.02)
    cfg = cfg.replace(switching=replace(cfg.switching, hysteresis=0.05))
    fused = build_controller(cfg, ts=0.01, warn=False).inner.position
    generic = build_controller(cfg, ts=0.01, warn=False).inner.position
    assert fused._law is not None
    generic._law = None
    rng = np.random.default_rng(11)
    for k in range(250):
        x = rng.normal(0.0, 1.0, 10) * [0.4, 0.4, 0.03, 0.03, 0.3, 0.2, 0.2, 0.1, 0.1, 0.1]
        x[4] += 0.7
        ref = RefSample(rng.normal(0.0, 0.3, 5), rng.normal(0.0, 0.2, 5), np.zeros(5))
        np.testing.assert_array_equal(fused(k * 0.01, x, ref), generic(k * 0.01, x, ref))
        assert fused.log == generic.log
    _states_equal(fused, generic)
    _same_switching(fused, generic)
    assert fused.ensemble.n_switches >= 2
    x[0] = np.inf
    with pytest.raises(ValueError, match="needs a finite state"):
        fused(0.0, x, ref)
    _states_equal(fused, generic)  # a refused sample changes nothing


def test_an_ensemble_of_other_networks_keeps_the_per_sample_loop():
    from cranectl.control.ensemble import PDSwitching

    def inputs(x, e):
        from cranectl.control.pd_fcmac import subsystem_inputs

        return subsystem_inputs(x, e)

    c = PDSwitching(ts=0.01, inputs=inputs)  # a callable: its inputs are its own
    assert c._law is None and compiled_engine_for(MODEL, c) is None
    res = simulate(MODEL, c, PointToPoint(), 0.05)
    assert res.ok and res.meta["engine"] == "python"


# ---------------------------------------------------------------- adaptive feed-forward


@pytest.mark.parametrize("name", ["industrial-base-aff", "industrial-tuned-aff"])
def test_built_configs_with_the_adaptive_feedforward_run_compiled_bit_for_bit(name):
    """The packaged configs with ``[adaptive_ff]`` (PD + FCMAC, the swing damper shifting
    the reference the feed-forward sees) on their crane: a transfer, compiled and
    per-sample, every channel, the estimates and every learned parameter."""
    import warnings

    from cranectl.control.config import build_controller, load_config, packaged_config_path

    cfg = load_config(packaged_config_path(name))
    m = CraneModel("industrial")

    def make():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return build_controller(cfg, ts=0.01)

    ref = PointToPoint(start=(-5.0, -3.0, 8.0), goal=(5.0, 3.0, 5.0), duration=12.0, t0=1.0)
    c1, c2 = make(), make()
    assert compiled_engine_for(m, c2) is not None
    a = simulate(m, c1, ref, 15.0, h=0.002, engine="python")
    b = simulate(m, c2, ref, 15.0, h=0.002, engine="compiled")
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)
    assert np.abs(c1.state_dict()["position.aff.theta"]).max() > 0  # it adapted
    assert c1.inner.position.log == c2.inner.position.log  # the feed-forward's own log


def _aff_around(inner, tau=1.0):
    from cranectl.control.adaptive_ff import AdaptiveFeedforward, adaptation_gains

    gamma, s = adaptation_gains((80.0,) * 3, (tau,) * 3, (0.3,) * 3, t_acc=1.0)
    return AdaptiveFeedforward(inner, (200.0,) * 3, (80.0,) * 3, gamma, 30.0 / s, v_eps=0.02,
                               ts=0.01)


@pytest.mark.parametrize("outer", ["antiswing", "force damper", "none"])
def test_the_adaptive_feedforward_around_registry_laws_through_the_sensor(outer):
    from cranectl.control import AntiSwingPID, Composite, DampedComposite, SwingDamper
    from cranectl.control.pd_fcmac import PDFCMAC
    from cranectl.sim.sensors import NoisySensor

    def make():
        pos = _aff_around(PDFCMAC(kp=(200.0,) * 3, kd=(80.0,) * 3, ts=0.01))
        if outer == "antiswing":
            return Composite(pos, AntiSwingPID(ts=0.01))
        if outer == "force damper":
            return DampedComposite(pos, SwingDamper(composition="force", ts=0.01))
        return pos

    ref = PointToPoint(start=(0.0, 0.0, 0.6), goal=(0.4, 0.3, 0.5), duration=3.0, t0=0.5)
    noise = _noise(700, seed=12)
    a, b, c1, c2 = _pair(make, 6.0, ref=ref, sensor=lambda: NoisySensor(noise))
    assert a.ok, a.status
    _bitwise(a, b)
    _states_equal(c1, c2)


def test_the_adaptive_feedforward_frozen_while_the_inner_law_learns():
    from cranectl.control.pid import PD
    from cranectl.control.pd_fcmac import PDFCMAC

    def make():
        c = _aff_around(PDFCMAC(ts=0.01))
        c._learning = False  # the estimates only; the compensator still learns
        return c

    ref = PointToPoint(start=(0.0, 0.0, 0.6), goal=(0.4, 0.3, 0.5), duration=3.0, t0=0.5)
    a, b, c1, c2 = _pair(make, 4.0, ref=ref)
    _bitwise(a, b)
    _states_equal(c1, c2)
    assert np.all(c1.theta == 0) and np.ptp(a["ctrl.norm_W_x"]) > 0
    # a diverging run (rate gains far too high, unsaturated) stops alike
    a, b, c1, c2 = _pair(lambda: _aff_around(PD(kp=(10.0,) * 3, kd=(2000.0, 2000.0, 10.0),
                                                    ts=0.01), tau=0.2), 20.0, ref=ref,
                         saturate=False, x0=[0.0, 0.5, 0.05, 0, 0.6, 0, 0, 0, 0, 0])
    assert a.status.startswith("diverged"), a.status
    _bitwise(a, b)
    _states_equal(c1, c2)


def test_the_adaptive_feedforward_kernel_is_its_derived_law():
    """The kernel against the law of the module docstring in NumPy (force ``theta . Y_d``,
    then ``theta <- clip(theta - ts Gamma Y_d r, -theta_max, theta_max)``), over random
    samples, with the box acting."""
    from cranectl.control.pid import PD
    from cranectl.reference import RefSample

    c = _aff_around(PD(kp=(200.0,) * 3, kd=(80.0,) * 3, ts=0.01), tau=0.05)
    rng = np.random.default_rng(4)
    theta = np.zeros((3, 4))
    hit = 0
    for _ in range(400):
        x = rng.normal(0.0, 0.3, 10)
        ref = RefSample(rng.normal(0.0, 0.3, 5), rng.normal(0.0, 0.3, 5), rng.normal(0.0, 1, 5))
        u_pd = PD(kp=(200.0,) * 3, kd=(80.0,) * 3, ts=0.01)(0.0, x, ref)
        u = c(0.0, x, ref)
        idx = [0, 1, 4]
        v = ref.qd[idx]
        Y = np.stack([ref.qdd[idx], v, np.tanh(v / 0.02), np.ones(3)], axis=1)
        np.testing.assert_allclose(u, u_pd + (theta * Y).sum(axis=1), rtol=1e-12, atol=1e-9)
        r = (x[5:][idx] - ref.qd[idx]) + (200.0 / 80.0) * (x[idx] - ref.q[idx])
        raw = theta - 0.01 * c.gamma * Y * r[:, None]
        hit += int(np.any(np.abs(raw) > c.theta_max))
        theta = np.clip(raw, -c.theta_max, c.theta_max)
        np.testing.assert_allclose(c.theta, theta, rtol=1e-12, atol=1e-12)
    assert hit > 10  # the box did act
