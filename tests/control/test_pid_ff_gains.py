"""pid+ff on any crane: its PID gains scaled by the moved masses (pid_ff_gains), so the
closed loop keeps its bandwidth and damping from the lab rig to a 20 t crane, and the
registry's pid+ff finishes a move on the heavy presets that the lab gains did not."""

from __future__ import annotations

import numpy as np
import pytest

from cranectl.campaigns.baselines import (BASELINE_KD, BASELINE_KI, BASELINE_KP, pid_ff,
                                          pid_ff_gains)
from cranectl.control import registry
from cranectl.control.fit import moved_masses
from cranectl.plant import PRESETS, CraneModel
from cranectl.reference import PointToPoint
from cranectl.sim import simulate


def _poles(params):
    """Per axis, the closed-loop poles of the PID on the mass its drive moves:
    m s^3 + K_d s^2 + K_p s + K_i = 0."""
    g = pid_ff_gains(params)
    return [np.sort_complex(np.roots([m, g["kd"][k], g["kp"][k], g["ki"][k]]))
            for k, m in enumerate(moved_masses(params))]


def test_the_lab_crane_keeps_the_gains_it_was_tuned_with():
    assert pid_ff_gains(PRESETS["chapter"]) == {"kp": BASELINE_KP, "kd": BASELINE_KD,
                                                "ki": BASELINE_KI}


@pytest.mark.parametrize("crane", [n for n in PRESETS if n != "chapter"])
def test_the_closed_loop_bandwidth_and_damping_are_the_same_on_every_crane(crane):
    lab, other = _poles(PRESETS["chapter"]), _poles(PRESETS[crane])
    for a, b in zip(lab, other):
        assert np.allclose(a, b, rtol=1e-8)
    # and the gains did move with the crane (a 5 t crane is not driven with 400 N/m)
    g = pid_ff_gains(PRESETS[crane])
    ratio = np.array(g["kp"]) / np.array(BASELINE_KP)
    assert np.allclose(ratio, np.array(moved_masses(PRESETS[crane]))
                       / np.array(moved_masses(PRESETS["chapter"])), rtol=1e-9)


def test_a_heavier_line_scales_the_line_gain_alone():
    from dataclasses import replace

    p = PRESETS["workshop"]
    heavy = replace(p, J_R=500.0)
    a, b = pid_ff_gains(p), pid_ff_gains(heavy)
    assert a["kp"][:2] == b["kp"][:2]
    assert b["kp"][2] == pytest.approx(a["kp"][2] * (p.M_c + 500.0) / p.M_c)


@pytest.mark.parametrize("crane, move", [("workshop", 10.0), ("industrial", 12.0)])
def test_the_registrys_pid_ff_finishes_a_move_on_the_heavy_cranes(crane, move):
    """A diagonal move hoisting 2 m: with the gains scaled it tracks to a few mm, ten
    times closer than the lab rig's gains on the same crane."""
    p = PRESETS[crane]
    cx, cy = (p.limits.x[0] + p.limits.x[1]) / 2, (p.limits.y[0] + p.limits.y[1]) / 2
    d = move / 2
    ref = PointToPoint(start=(cx - d, cy - d / 2, 6.0), goal=(cx + d, cy + d / 2, 4.0),
                       duration=20.0, t0=1.0)
    model = CraneModel(p)
    res = simulate(model, registry.build("pid+ff", model=model, R_d=6.0), ref, 30.0, h=2e-3)
    assert res.ok
    e = np.array([res[k] - res[k + "_ref"] for k in ("x_w", "y_w", "R")])
    assert np.abs(e).max() < 0.005
    lab = {"kp": BASELINE_KP, "kd": BASELINE_KD, "ki": BASELINE_KI}
    old = simulate(model, pid_ff(p, 0.01, gains=lab), ref, 30.0, h=2e-3)
    if old.ok:
        e_old = np.array([old[k] - old[k + "_ref"] for k in ("x_w", "y_w", "R")])
        assert np.abs(e_old).max() > 10 * np.abs(e).max()
