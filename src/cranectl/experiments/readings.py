"""The readings of the chapter's unitless gains, checked: the sampled velocity loop's
poles, a short PD run and the linear swing modes with and without the anti-swing PID."""

from __future__ import annotations

import numpy as np

from ..control import CHAPTER_ANTISWING, GAIN_READINGS, PD
from ..plant import CraneModel, preset
from ..sim import simulate
from .analysis import swing_modes
from .setup import ChapterSetup, gains


def reading_checks(setup: ChapterSetup) -> dict:
    """Per reading: the sampled velocity loop's pole of each axis, for m v_dot = -f_v v - K_d v_k
    with the force held between samples (exact ZOH: a - (K_d / f_v)(1 - a), a = exp(-ts f_v / m))
    and the smallest inertia the axis can show (rail M_s + M_w, cart M_w, line M_c); a pole
    outside the unit circle is unstable at the sample time. Also a short PD run (saturation
    keeps an unstable loop bounded, so the time at saturation is reported) and the linear
    swing modes with and without the anti-swing PID. (The chapter's readings only: the
    tuned reading is not a reading of the chapter's numbers.)"""
    p = preset(setup.preset)
    model = CraneModel(p)
    m_min = np.array([p.M_s + p.M_w, p.M_w, p.M_c])
    fv = p.friction.viscous
    out = {}
    for rd in GAIN_READINGS:
        g = gains(rd, setup)
        a = np.exp(-setup.ts * fv / m_min)
        pole = np.abs(a - g["kd"] / fv * (1 - a))
        res = simulate(model, PD(g["kp"], g["kd"]), setup.reference(), 10.0, ts=setup.ts,
                       h=setup.h)
        akp = np.array(CHAPTER_ANTISWING["kp"])
        akd = np.array(CHAPTER_ANTISWING["kd"])
        off = swing_modes(model, g["kp"], g["kd"], R_d=setup.R_d)
        on = swing_modes(model, g["kp"], g["kd"], akp, akd, R_d=setup.R_d)
        sat = float(np.mean(np.maximum.reduce([res["sat_x"], res["sat_y"], res["sat_R"]])))
        out[rd] = {"velocity_pole": pole.tolist(), "pd_10s_status": res.status,
                   "pd_10s_saturated": sat,
                   "swing_off": {k: [v.real, v.imag] for k, v in off.items()},
                   "swing_on": {k: [v.real, v.imag] for k, v in on.items()}}
    return out


__all__ = ["reading_checks"]
