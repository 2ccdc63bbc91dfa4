"""Parameter validation: bad values raise ValueError naming the value."""

from __future__ import annotations

import math
import re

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


def test_presets_are_valid_and_named():
    assert preset("chapter") is CHAPTER and preset("inteco") is INTECO
    assert (CHAPTER.M_s, CHAPTER.M_w, CHAPTER.M_c) == (6.5, 0.8, 1.3)
    assert (INTECO.M_s, INTECO.M_w, INTECO.M_c) == (2.2, 1.155, 1.0)
    assert Friction.off().is_off and not CHAPTER.friction.is_off
    assert CHAPTER.without_friction().friction.is_off


def test_industrial_preset_can_hold_and_move_its_load():
    """The industrial preset is in tonnes and kilonewtons, and its drives can do the job:
    the hoist holds the load with its friction, the travel drives beat rolling friction."""
    p = preset("industrial")
    assert p.M_c >= 1000.0 and p.limits.x[1] - p.limits.x[0] >= 10.0
    assert p.limits.u_max[2] > p.M_c * p.g + p.friction.fc_R
    assert p.limits.u_max[0] > 2 * p.friction.fc_x and p.limits.u_max[1] > 2 * p.friction.fc_y
