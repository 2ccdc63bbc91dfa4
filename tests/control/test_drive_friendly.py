"""The parts of the drive-friendly controller: the damper's lean estimate (a steady wind
leaves no drift, the damping stays) and the adaptive feed-forward's regressor on the
manoeuvre's reference (no measured angle reaches it)."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cranectl.control.adaptive_ff import AdaptiveFeedforward
from cranectl.control.antiswing import DampedComposite, SwingDamper
from cranectl.control.config import ConfigError, build_controller, load_config
from cranectl.control.pid import PD
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle, PointToPoint
from cranectl.sim.conditions import PRESETS, Wind
from cranectl.sim.loop import simulate

CONFIGS = Path(__file__).resolve().parents[2] / "src" / "cranectl" / "configs"
KP, KD = (400.0, 400.0, 800.0), (60.0, 60.0, 60.0)


@pytest.fixture(scope="module")
def model():
    return CraneModel(preset("chapter"))


def _hold_in_wind(model, lean_filter, t_return=10.0, duration=60.0, zeta=0.5):
    ctrl = DampedComposite(PD(KP, KD, ts=0.01),
                           SwingDamper(zeta=(zeta, zeta), t_return=t_return, kp=KP[:2],
                                       kd=KD[:2], lean_filter=lean_filter))
    n = int(round(duration / 0.01))
    F = Wind(lean_deg=1.0).force(model.params, n, 0.01)
    ref = PointToPoint((0.0, 0.0, 0.6), (0.0, 0.0, 0.6), t0=0.0, duration=1.0)
    return simulate(model, ctrl, ref, duration, payload_force=F, engine="compiled")


def test_without_the_lean_estimate_a_steady_wind_shifts_the_trolley_as_derived(model):
    res = _hold_in_wind(model, math.inf)
    # the shift settles at c theta_w t_return, c = 2 zeta sqrt(g R)
    c = 2 * 0.5 * math.sqrt(model.params.g * 0.6)
    expect = c * math.radians(1.0) * 10.0
    assert abs(res["ctrl.shift_x"][-1] - expect) < 0.1 * expect


def test_with_the_lean_estimate_a_steady_wind_leaves_no_shift(model):
    res = _hold_in_wind(model, 1.5)
    bound = 2 * 0.5 * math.sqrt(model.params.g * 0.6) * math.radians(1.0) * 1.5
    assert np.abs(res["ctrl.shift_x"]).max() <= bound * 1.05  # at most c theta_w T_l
    assert abs(res["ctrl.shift_x"][-1]) < 1e-3  # and it has returned
    assert abs(res["x_w"][-1]) < 1e-3


def _decay(model, lean_filter):
    """The swing's decay rate [1/s] after a kick, the damper on."""
    ctrl = DampedComposite(PD(KP, KD, ts=0.01),
                           SwingDamper(zeta=(0.3, 0.3), t_return=math.inf, kp=KP[:2],
                                       kd=KD[:2], lean_filter=lean_filter))
    ref = PointToPoint((0.0, 0.0, 0.6), (0.0, 0.0, 0.6), t0=0.0, duration=1.0)
    x0 = np.zeros(10)
    x0[4] = 0.6
    x0[2] = 0.05
    res = simulate(model, ctrl, ref, 12.0, x0=x0, engine="compiled")
    a = np.abs(res["alpha"])
    t = res.time
    p1 = a[(t > 1) & (t < 3)].max()
    p2 = a[(t > 7) & (t < 9)].max()
    return math.log(p1 / p2) / 6.0


def test_the_lean_estimate_keeps_the_damping(model):
    # T_l of three swing periods: the derived loss of damping is ~0.1 %; allow 10 %
    T = 2 * math.pi * math.sqrt(0.6 / model.params.g)
    full, filtered = _decay(model, math.inf), _decay(model, 3 * T)
    assert full > 0.1  # damped at all (the loop is not stiff: less than zeta omega)
    assert filtered > 0.9 * full


def test_the_manoeuvre_regressor_sees_no_measured_angle(model):
    """With learning off and fixed estimates, the feed-forward is theta . Y_d of the
    manoeuvre's reference exactly, whatever the damper shifts the tracked one by."""
    inner = PD(KP, KD, ts=0.01)
    aff = AdaptiveFeedforward(inner, KP, KD, np.zeros((3, 4)), np.full((3, 4), 1e3),
                              regressor="manoeuvre")
    ctrl = DampedComposite(aff, SwingDamper(zeta=(0.7, 0.7), kp=KP[:2], kd=KD[:2]))
    ctrl.reset()
    aff.theta = np.array([[8.0, 100.0, 5.0, 0.5]] * 3)
    aff.learning = False
    ref_f = Circle(R_d=0.6)
    rng = np.random.default_rng(1)
    for k in range(50):
        t = 0.01 * k
        ref = ref_f(t)
        x = np.zeros(10)
        x[:5] = ref.q
        x[2:4] = rng.normal(0, 0.05, 2)  # swing: the damper shifts the tracked reference
        x[7:9] = rng.normal(0, 0.2, 2)
        ctrl(t, x, ref)
        Y = aff.regressor(ref)
        assert ctrl.log["aff_x"] == pytest.approx(float(aff.theta[0] @ Y[0]), abs=1e-12)
        assert ctrl.log["aff_y"] == pytest.approx(float(aff.theta[1] @ Y[1]), abs=1e-12)
    assert abs(ctrl.log["shift_x"]) > 0  # the shift was active


def test_the_packaged_drive_config_runs_alike_in_both_loops(model):
    cfg = load_config(CONFIGS / "chapter-drive.toml")
    runs = [simulate(model, build_controller(cfg, warn=False), Circle(R_d=0.6), 2.0,
                     conditions=PRESETS["noisy-delay"], seed=2, engine=e)
            for e in ("python", "compiled")]
    for k in ("F_x_cmd", "F_y_cmd", "F_R_cmd", "ctrl.aff_x", "ctrl.shift_y", "ctrl.aff_m_x"):
        np.testing.assert_array_equal(runs[0][k], runs[1][k])
    # both loops start the estimates at the config's prior (the crane's moved mass on x)
    assert cfg.adaptive_ff.m0[0] > 0
    assert runs[1]["ctrl.aff_m_x"][0] == pytest.approx(cfg.adaptive_ff.m0[0], rel=0.01)


def test_bad_values_are_refused():
    cfg = load_config(CONFIGS / "chapter-drive.toml")
    with pytest.raises(ConfigError, match="lean_filter"):
        replace(cfg.antiswing, composition="force")
    with pytest.raises(ConfigError, match="regressor"):
        replace(cfg.adaptive_ff, regressor="measured")
    with pytest.raises(ValueError, match="lean_filter"):
        SwingDamper(lean_filter=0.0)
