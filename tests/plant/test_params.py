"""Parameter validation: bad values raise ValueError naming the value."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from cranectl.plant import CHAPTER, INTECO, CraneModel, CraneParams, Friction, Limits, preset


@pytest.mark.parametrize("field", ["M_s", "M_w", "M_c", "g"])
@pytest.mark.parametrize("bad", [-1.0, 0.0, math.nan, math.inf])
def test_masses_and_gravity_must_be_finite_positive(field, bad):
    with pytest.raises(ValueError, match=rf"{field}.*{re.escape(repr(bad))}"):
        CraneParams(**{field: bad})


@pytest.mark.parametrize("lo", [0.0, -0.1])
def test_line_lower_limit_must_be_positive(lo):
    with pytest.raises(ValueError, match=rf"R.*{re.escape(repr(lo))}"):
        Limits(R=(lo, 1.0))


@pytest.mark.parametrize("field", ["fc_x", "fv_x", "fc_y", "fv_y", "fc_R", "fv_R", "v_eps"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_friction_values_must_be_finite(field, bad):
    with pytest.raises(ValueError, match=rf"{field}.*{re.escape(repr(bad))}"):
        Friction(**{field: bad})


@pytest.mark.parametrize("field", ["fc_R", "fv_x"])
def test_friction_values_must_not_be_negative(field):
    with pytest.raises(ValueError, match=rf"{field}.*-2\.0"):
        Friction(**{field: -2.0})


@pytest.mark.parametrize("make", [preset, CraneModel])
def test_unknown_preset_name(make):
    with pytest.raises(ValueError, match="'rig-9000'"):
        make("rig-9000")


def test_presets_are_found_by_name_and_their_masses_drive_the_model():
    """Each name gives its own crane, and the model built from it uses that crane's
    masses: the force that holds the payload at rest is its weight, -M_c g."""
    assert preset("chapter") is CHAPTER and preset("inteco") is INTECO
    seen = set()
    for name in ("chapter", "inteco", "industrial"):
        p = preset(name)
        assert p.name == name
        seen.add((p.M_s, p.M_w, p.M_c))
        m = CraneModel(name)
        np.testing.assert_allclose(m.hanging_force(), [0.0, 0.0, -p.M_c * p.g])
        x = np.zeros(10)
        x[4] = np.mean(p.limits.R)  # hanging at rest, mid-line
        np.testing.assert_allclose(m.derivative(0.0, x, m.hanging_force()), 0.0, atol=1e-9)
        assert abs(m.derivative(0.0, x, np.zeros(3))[9] - p.g) < 1e-9  # let go: it falls at g
    assert len(seen) == 3


def test_friction_off_and_viscous_only():
    assert Friction.off().is_off and not CHAPTER.friction.is_off
    assert CHAPTER.without_friction().friction.is_off
    v = CHAPTER.viscous_only().friction
    np.testing.assert_array_equal(v.coulomb, 0.0)
    np.testing.assert_array_equal(v.viscous, CHAPTER.friction.viscous)
    assert v.v_eps == CHAPTER.friction.v_eps and CHAPTER.viscous_only().M_c == CHAPTER.M_c
    for f in ("fc_x", "fc_y", "fc_R", "fv_x", "fv_y", "fv_R"):  # each one counts
        zero = dict.fromkeys(("fc_x", "fc_y", "fc_R", "fv_x", "fv_y", "fv_R"), 0.0)
        assert not Friction(**{**zero, f: 1.0}).is_off


@pytest.mark.parametrize("axis", ["x", "y", "R"])
def test_an_empty_travel_range_is_refused(axis):
    with pytest.raises(ValueError, match=rf"Limits\.{axis}.*\(0\.3, 0\.3\)"):
        Limits(**{axis: (0.3, 0.3)})
    Limits(**{axis: (0.3, 0.30001)})  # any positive width is a range


def test_industrial_preset_can_hold_and_move_its_load():
    """The industrial preset is in tonnes and kilonewtons, and its drives can do the job:
    the hoist holds the load with its friction, the travel drives beat rolling friction."""
    p = preset("industrial")
    assert p.M_c >= 1000.0 and p.limits.x[1] - p.limits.x[0] >= 10.0
    assert p.limits.u_max[2] > p.M_c * p.g + p.friction.fc_R
    assert p.limits.u_max[0] > 2 * p.friction.fc_x and p.limits.u_max[1] > 2 * p.friction.fc_y
