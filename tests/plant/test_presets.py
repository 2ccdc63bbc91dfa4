"""The presets are the cranes they say they are: the InTeCo rig's published parameters,
the relations the industrial and workshop presets state for their numbers, and limits
that keep a run inside what the model can represent."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranectl.plant import INDUSTRIAL, INTECO, PRESETS, WORKSHOP, CraneModel, Limits


def test_the_inteco_preset_is_the_manual_rig():
    """The InTeCo 3DCrane manual's rig (as tabulated in the design notes, section 4):
    rail 2.2 kg, cart 1.155 kg, payload 1.0 kg; travel X 0.72 m, Y 0.88 m, line 0.62 m.
    The travel is stated about the centre of the workspace."""
    p = INTECO
    assert (p.M_s, p.M_w, p.M_c) == pytest.approx((2.2, 1.155, 1.0), rel=1e-12)
    lim = p.limits
    for (lo, hi), span in ((lim.x, 0.72), (lim.y, 0.88)):
        assert hi - lo == pytest.approx(span, rel=1e-12)
        assert lo == pytest.approx(-hi, rel=1e-12)  # about the centre
    assert lim.R[1] - lim.R[0] == pytest.approx(0.62, rel=1e-12)


@pytest.mark.parametrize("axis", [0, 1])
def test_the_inteco_drives_at_full_force_reach_the_rigs_measured_top_speed(axis):
    """0.3 m/s is the top speed measured on an InTeCo rig (design notes, section 4), and
    the drive force at full PWM was inferred from it: at full force against the rig's
    friction, the rail (cart) still accelerates at 90 % of its stated top speed and is
    slowed at 110 % of it, so the model's steady speed is within 10 % of ``v_max``."""
    m = CraneModel(INTECO)
    v_max, u_max = INTECO.limits.v_max[axis], INTECO.limits.u_max[axis]
    u = m.hanging_force()
    u[axis] = u_max
    acc = []
    for v in (0.9 * v_max, 1.1 * v_max):
        x = np.zeros(10)
        x[4] = 0.5
        x[5 + axis] = v  # moving at v, the payload hanging straight and still
        acc.append(m.derivative(0.0, x, u)[5 + axis])
    assert acc[0] > 0 > acc[1], acc


def _beta_singular(m: CraneModel, R: float) -> float:
    return float(np.linalg.cond(m.mass_matrix([0.0, 0.0, 0.0, math.pi / 2, R])))


@pytest.mark.parametrize("lim", [Limits(), *(p.limits for p in PRESETS.values())],
                         ids=["default", *PRESETS])
def test_the_swing_bound_stops_a_run_before_the_coordinates_fail(lim):
    """At |beta| = pi/2 the line lies along Y and alpha no longer moves the payload: the
    mass matrix is singular there. A run counts as diverged beyond ``angle_max``, so the
    bound must lie below pi/2, where the mass matrix is well conditioned."""
    m = CraneModel("inteco")
    R = 0.5
    assert _beta_singular(m, R) > 1e12  # the singularity the bound keeps runs away from
    assert lim.angle_max < math.pi / 2
    at_bound = m.mass_matrix([0.0, 0.0, lim.angle_max, lim.angle_max, R])
    assert np.linalg.cond(at_bound) < 1e4


@pytest.mark.parametrize("bad", [math.pi / 2, 1.6, 3.0])
def test_a_swing_bound_at_or_beyond_the_singularity_is_refused(bad):
    with pytest.raises(ValueError, match=rf"angle_max must be below pi/2.*{bad!r}"):
        Limits(angle_max=bad)
    assert Limits(angle_max=math.pi / 2 - 1e-3).angle_max < math.pi / 2


@pytest.mark.parametrize("p", [INDUSTRIAL, WORKSHOP], ids=["industrial", "workshop"])
def test_industrial_friction_follows_the_stated_derivations(p):
    """Rolling resistance is stated as 0.7 % of the wheel load: the bridge carries the
    whole crane and load (M_s + M_w + M_c), the trolley itself and the load (M_w + M_c);
    the hoist loses about 10 % of the load's weight (90 % efficiency). The presets round
    to a few per cent."""
    f, g = p.friction, p.g
    assert f.fc_x == pytest.approx(0.007 * (p.M_s + p.M_w + p.M_c) * g, rel=0.05)
    assert f.fc_y == pytest.approx(0.007 * (p.M_w + p.M_c) * g, rel=0.05)
    assert f.fc_R == pytest.approx(0.1 * p.M_c * g, rel=0.05)


# the crane class each preset states: runway, span and lift [m]; speeds [m/min]
CLASSES = {
    "industrial": (INDUSTRIAL, 30.0, 20.0, 12.0, (60.0, 30.0, 8.0)),
    "workshop": (WORKSHOP, 30.0, 16.0, 8.0, (40.0, 20.0, 8.0)),
}


@pytest.mark.parametrize("name", CLASSES)
def test_the_travel_fits_the_crane_the_preset_states(name):
    """The bridge travels within its runway, the trolley within the span less its end
    approaches (1 m each side for the workshop crane), the line is at most the lift
    height; each travel is about the middle."""
    p, runway, span, lift, _ = CLASSES[name]
    lim = p.limits
    assert lim.x[1] - lim.x[0] <= runway and lim.x[0] == -lim.x[1]
    assert lim.y[1] - lim.y[0] < span and lim.y[0] == -lim.y[1]
    if name == "workshop":
        assert lim.y[1] - lim.y[0] == pytest.approx(span - 2 * 1.0)
    assert 0 < lim.R[0] < lim.R[1] <= lift


@pytest.mark.parametrize("name", CLASSES)
def test_the_top_speeds_are_the_stated_catalogue_speeds(name):
    """The speeds are stated in m/min, as catalogues give them; v_max holds them in m/s,
    rounded to a few per cent."""
    p, *_, per_minute = CLASSES[name]
    np.testing.assert_allclose(p.limits.v_max, np.array(per_minute) / 60.0, rtol=0.03)
