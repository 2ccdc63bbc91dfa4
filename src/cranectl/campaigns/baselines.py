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
| ``pid+ff`` | the same inner loop without a shaper | - | as above; on another crane the gains scaled by its moved masses (:func:`pid_ff_gains`) |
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
#: used on all three axes (the chapter's R gains cannot hold the load). These are the
#: gains on the ``chapter`` preset; :func:`pid_ff_gains` carries them to any crane.
BASELINE_KP = (400.0, 400.0, 400.0)
BASELINE_KD = (80.0, 80.0, 80.0)
BASELINE_KI = (20.0, 20.0, 20.0)
#: The moved masses [kg] the gains above were set on (the ``chapter`` preset's: rail
#: M_s + M_w + M_c, cart M_w + M_c, line M_c).
BASELINE_MASSES = (8.6, 2.1, 1.3)


@dataclass(frozen=True)
class Baseline:
    build: object  # (params: CraneParams, ts: float, line: float) -> controller
    doc: str
    model_based: bool = True


def _moved_masses(p: CraneParams) -> np.ndarray:
    """Inertia each drive moves with the payload hanging still [kg]."""
    return np.array([p.M_s + p.M_w + p.M_c, p.M_w + p.M_c, p.M_c])


def pid_ff_gains(p: CraneParams) -> dict[str, tuple[float, float, float]]:
    """The inner PID's gains (kp, kd, ki) for the crane ``p``, by the rule: the same
    closed-loop bandwidth and damping on every crane. Per axis ``k`` with ``m_k`` the
    moved mass (rail ``M_s + M_w + M_c``, cart ``M_w + M_c``, line ``M_c + J_R``), each
    gain is ``BASELINE_K* x m_k / m_k,chapter``: the loop ``m s^2 + K_d s + K_p`` (+ ``K_i / s``)
    keeps its poles, ``sqrt(K_p / m)`` = 6.8, 13.8, 17.5 rad/s and damping ratio
    ``K_d / (2 sqrt(K_p m))`` = 0.68, 1.38, 1.75 on x_w, y_w, R, whatever the crane's
    masses. (The drive's feedforward carries the masses and friction; the line length
    does not enter: the PID drives the trolley, the cart and the hoist, not the swing.)
    On the ``chapter`` preset this gives :data:`BASELINE_KP`, :data:`BASELINE_KD` and
    :data:`BASELINE_KI` exactly; it is the rule :func:`cranectl.control.fit.adapt_config`
    applies to a config's position gains.
    """
    moved = (p.M_s + p.M_w + p.M_c, p.M_w + p.M_c, p.M_c + p.J_R)  # as control.fit's
    r = [float(f"{m / m0:.12g}") for m, m0 in zip(moved, BASELINE_MASSES)]
    return {n: tuple(float(f"{g * a:.12g}") for g, a in zip(base, r))
            for n, base in (("kp", BASELINE_KP), ("kd", BASELINE_KD), ("ki", BASELINE_KI))}


def pid_ff(p: CraneParams, ts: float, gains=None, u_max=None):
    """PID + the drive's nominal feedforward on crane ``p``; ``gains`` (kp, kd, ki) by
    default :func:`pid_ff_gains` of the crane, ``u_max`` [N] (the PID's anti-windup) by
    default its drive limits."""
    f = p.friction
    g = pid_ff_gains(p) if gains is None else gains
    inner = PID(g["kp"], g["kd"], g["ki"], ts=ts,
                u_max=p.limits.u_max if u_max is None else u_max)
    return DriveFeedforward(inner, mass=_moved_masses(p), fv=f.viscous, fc=f.coulomb,
                            v_eps=f.v_eps, weight=p.M_c * p.g, ts=ts)


def shaped(kind: str):
    def build(p: CraneParams, ts: float, line: float, V: float = 0.05, gains=None,
              u_max=None):
        return InputShaper(pid_ff(p, ts, gains, u_max), kind, ts=ts, g=p.g, V=V)

    return build


def smc(p: CraneParams, ts: float, line: float, margin: float = 1.5, **gains):
    """The sliding-mode baseline on the nominal crane ``p`` (its masses, friction and
    gravity); ``gains`` replace those of :data:`cranectl.control.smc.SMC_GAINS`."""
    f = p.friction
    return HierarchicalSMC(p.M_s + p.M_w, p.M_w, p.M_c, fv=f.viscous, fc=f.coulomb, g=p.g,
                           ts=ts, margin=margin, **gains)


def lqi_tolerances(limits) -> dict:
    """Bryson's rule on a crane's limits (a :class:`~cranectl.plant.Limits` or a
    config's :class:`~cranectl.control.config.LimitsConfig`: its travel ``x``, ``y``,
    top speeds ``v_max`` and force limits ``u_max``); the rule is stated at
    :func:`cranectl.control.registry.lqi_tolerances`."""
    pos = min(limits.x[1] - limits.x[0], limits.y[1] - limits.y[0]) / 150.0
    v = tuple(s / 3.0 for s in limits.v_max)
    out = {"state": (pos, pos, 0.02, 0.02, pos, v[0], v[1], 0.1, 0.1, v[2]),
           "force": tuple(abs(u) / 4.0 for u in limits.u_max), "integral": (2.0 * pos,) * 3}
    # to 12 digits: 0.3 / 3 is 0.1, as the constants were written, not 0.09999999999999999
    return {k: tuple(float(f"{x:.12g}") for x in t) for k, t in out.items()}


def lqi_design(model, R_d: float, ts: float, tolerances=None, u_max=None):
    """LQR with integral action designed on ``model`` linearised at the hanging payload,
    R = R_d, viscous friction only; weights ``1 / tolerance^2`` (default: Bryson's rule
    on the model's limits, :func:`lqi_tolerances`); ``u_max`` [N] the anti-windup's
    limits (default the model's drives). See :func:`cranectl.control.registry.lqi_design`."""
    from ..control.lqr import LQI, lqi_gains

    p = model.params
    if tolerances is None:
        tolerances = lqi_tolerances(p.limits)
    lin = type(model)(p.viscous_only())
    x0 = np.zeros(10)
    x0[4] = R_d
    u0 = lin.hanging_force()
    A, B = lin.linearize(x0, u0)
    K = lqi_gains(A, B, ts, 1 / np.square(tolerances["state"]),
                  1 / np.square(tolerances["force"]), 1 / np.square(tolerances["integral"]))
    return LQI(K, u0, ts=ts, u_max=p.limits.u_max if u_max is None else u_max)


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
