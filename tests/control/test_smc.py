"""Hierarchical sliding-mode control: the sliding surfaces converge and stay in the
boundary layer, and the transfer completes."""

import numpy as np
import pytest

from cranectl.campaigns.baselines import build_baseline
from cranectl.control.smc import HierarchicalSMC
from cranectl.plant import CHAPTER, CraneModel
from cranectl.reference import PointToPoint
from cranectl.sim import simulate

X0 = np.zeros(10)
X0[:5] = (0.1, -0.08, 0.05, -0.04, 0.6)
X0[5 + 2] = 0.1
HOLD = PointToPoint(start=(0.0, 0.0, 0.6), goal=(0.0, 0.0, 0.6), duration=1.0, t0=0.0)


def test_surfaces_converge_from_an_offset_swinging_start():
    """Regulation to the origin from 10 cm / 8 cm off with the payload swinging: the
    hierarchical surfaces S reach the boundary layer |S| < phi and stay there, and the
    first-layer surfaces (cart error, swing) then decay as the sliding motion dictates."""
    ctrl = build_baseline("smc", CHAPTER)
    res = simulate(CraneModel(CHAPTER), ctrl, HOLD, 14.0, x0=X0)
    assert res.ok, res.status
    t = res.time
    phi = ctrl.gains["phi"]
    # the heavy rail reaches the layer in under 2 s; the light cart creeps against its
    # 7.5 N Coulomb friction and takes longer
    for axis, t_reach in (("x", 2.0), ("y", 11.0)):
        S = np.abs(res[f"ctrl.S_{axis}"])
        assert S[0] > 2 * phi  # starts well off the surface
        assert np.all(S[t > t_reach] < phi), (axis, S[t > t_reach].max())
        s1 = np.abs(res[f"ctrl.s1_{axis}"])
        assert s1[t > 13.0].max() < 0.05 * s1[0]
    assert np.abs(res["ctrl.s_R"]).max() < ctrl.gains["phi_R"]
    assert np.hypot(res["x_w"][-1], res["y_w"][-1]) < 0.01
    # and the swing dies out with the sliding motion: under a tenth of its start by the end
    assert np.abs(res["alpha"][t > 13]).max() < 0.1 * abs(X0[2])


def test_transfer_with_hoisting_reaches_the_goal():
    ctrl = build_baseline("smc", CHAPTER)
    ref = PointToPoint(start=(0.0, 0.0, 0.6), goal=(0.4, 0.3, 0.4), duration=8.0, t0=1.0)
    res = simulate(CraneModel(CHAPTER), ctrl, ref, 20.0)
    assert res.ok, res.status
    assert abs(res["x_w"][-1] - 0.4) < 0.02 and abs(res["y_w"][-1] - 0.3) < 0.03
    assert abs(res["R"][-1] - 0.4) < 0.01


def test_without_switching_gain_sized_for_friction_the_surface_does_not_hold():
    """The switching gain covers Coulomb friction (the sliding-mode premise); sized for no
    friction, the light cart's surface keeps swinging through and out of the boundary layer."""
    ctrl = HierarchicalSMC(CHAPTER.M_s + CHAPTER.M_w, CHAPTER.M_w, CHAPTER.M_c,
                           fv=CHAPTER.friction.viscous, fc=(0.0, 0.0, 0.0))
    res = simulate(CraneModel(CHAPTER), ctrl, HOLD, 14.0, x0=X0)
    S = np.abs(res["ctrl.S_y"])
    assert S[res.time > 11.0].max() > 3 * ctrl.gains["phi"]


def test_bad_gain_is_named():
    with pytest.raises(ValueError, match="kappa"):
        HierarchicalSMC(7.3, 0.8, 1.3, kappa=-1.0)
    with pytest.raises(ValueError, match="unknown gain 'c3'"):
        HierarchicalSMC(7.3, 0.8, 1.3, c3=1.0)
