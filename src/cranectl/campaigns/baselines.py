"""The baselines a user would pick instead, built from the *nominal* crane parameters.

Each baseline is model-based to some degree (it is handed nominal masses, friction
levels or the whole model), so it is built here, on the side that may see the plant,
and handed to the loop as an ordinary controller. They are in the controller registry
as model-based entries (``registry.build(name, model=nominal_model, R_d=line)``). None of them is tuned on a campaign:
each was tuned once on the nominal ``chapter`` preset by the procedure stated with it
(``benchmarks/tune_baselines.py`` reruns those procedures).

| name | what | source | tuning |
|---|---|---|---|
| ``zv+pid+ff``, ``zvd+pid+ff``, ``ei+pid+ff`` | input shaper on the reference, re-tuned to sqrt(g/R), in front of PID + drive feedforward | Singer and Seering 1990; Singhose et al. 1994 | none: frequency from the measured line; PID gains = the chapter's lambda reading on x, y, used on all three axes |
| ``pid+ff`` | the same inner loop without a shaper | - | as above |
| ``smc`` | hierarchical sliding-mode control | Wang, Yi, Zhao and Liu 2004 | grid over (a, c1, c2, kappa), cost ISE + RMS swing on two nominal transfers |
| ``mpc`` | nonlinear MPC by real-time iterations (CasADi, DAQP) | Diehl, Bock and Schloeder 2005 | Bryson's rule with the LQR baseline's tolerances; horizon 2 s (above one swing period at the longest line) |
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.pid import PID
from ..control.shaping import DriveFeedforward, InputShaper
from ..control.smc import HierarchicalSMC
from ..plant import CraneParams

#: Inner position loop of the shaper baselines [N/m, N s/m, N/(m s)] on (x_w, y_w, R):
#: the chapter's lambda reading on the horizontal axes (K_p = K_d1 K_p1, K_i = K_d1 K_i1),
#: used on all three axes (the chapter's R gains cannot hold the load).
BASELINE_KP = (400.0, 400.0, 400.0)
BASELINE_KD = (80.0, 80.0, 80.0)
BASELINE_KI = (20.0, 20.0, 20.0)


@dataclass(frozen=True)
class Baseline:
    build: object  # (params: CraneParams, ts: float, line: float) -> controller
    doc: str
    model_based: bool = True


def _moved_masses(p: CraneParams) -> np.ndarray:
    """Inertia each drive moves with the payload hanging still [kg]."""
    return np.array([p.M_s + p.M_w + p.M_c, p.M_w + p.M_c, p.M_c])


def pid_ff(p: CraneParams, ts: float):
    f = p.friction
    inner = PID(BASELINE_KP, BASELINE_KD, BASELINE_KI, ts=ts, u_max=p.limits.u_max)
    return DriveFeedforward(inner, mass=_moved_masses(p), fv=f.viscous, fc=f.coulomb,
                            v_eps=f.v_eps, weight=p.M_c * p.g, ts=ts)


def shaped(kind: str):
    def build(p: CraneParams, ts: float, line: float):
        return InputShaper(pid_ff(p, ts), kind, ts=ts, g=p.g)

    return build


def smc(p: CraneParams, ts: float, line: float):
    f = p.friction
    return HierarchicalSMC(p.M_s + p.M_w, p.M_w, p.M_c, fv=f.viscous, fc=f.coulomb, g=p.g,
                           ts=ts)


#: Width [m/s] of the smoothed Coulomb sign in the MPC's prediction model. The plant's
#: 0.01 m/s makes the friction slope f_c / v_eps (up to 1000 N s/m on the light axes) a
#: pole far beyond what RK4 over the prediction's 12.5 ms steps can integrate stably;
#: at 0.2 m/s the fastest pole (cart: (82 + 37.5) N s/m / 0.8 kg) is 150 1/s, h lambda
#: = 1.9, inside RK4's stability interval (2.78).
MPC_V_EPS = 0.2


def mpc(p: CraneParams, ts: float, line: float):
    from ..control.mpc import NMPC
    from ..plant.casadi_model import casadi_dynamics

    return NMPC(casadi_dynamics(p, v_eps=max(p.friction.v_eps, MPC_V_EPS)), ts=ts,
                u_max=p.limits.u_max, limits=p.limits, u_hold=(0.0, 0.0, -p.M_c * p.g))


BASELINES: dict[str, Baseline] = {
    "pid+ff": Baseline(lambda p, ts, line: pid_ff(p, ts),
                       "PID with the drive's nominal feedforward (the shapers' inner loop)"),
    "zv+pid+ff": Baseline(shaped("zv"), "ZV input shaper + PID + feedforward"),
    "zvd+pid+ff": Baseline(shaped("zvd"), "ZVD input shaper + PID + feedforward"),
    "ei+pid+ff": Baseline(shaped("ei"), "EI input shaper (V = 5 %) + PID + feedforward"),
    "smc": Baseline(smc, "hierarchical sliding-mode control (Wang et al. 2004)"),
    "mpc": Baseline(mpc, "nonlinear MPC on the crane model (real-time iterations, CasADi)"),
}


def build_baseline(name: str, params: CraneParams, ts: float = 0.01, line: float = 0.6):
    """Build the named baseline for the nominal ``params`` (the design model: never the
    sampled plant), sample time ``ts`` and the line length ``line`` [m] it starts at."""
    try:
        b = BASELINES[name]
    except KeyError:
        raise ValueError(f"unknown baseline {name!r}; choose one of {', '.join(BASELINES)}") from None
    return b.build(params, ts, line)
