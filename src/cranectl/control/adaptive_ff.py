"""An adaptive feed-forward on the reference: ``u = inner(t, x, ref) + theta_hat . Y_d``.

On each actuated axis i (x_w, y_w, R) the regressor is built from the reference alone,

    Y_d,i = [ a_d,i,  v_d,i,  tanh(v_d,i / v_eps),  1 ],

(the reference's acceleration, velocity, the sign of its velocity, smoothed, and a
constant), and the parameters ``theta_hat_i = [m_hat, fv_hat, fc_hat, b_hat]`` (a moved
mass [kg], a viscous [N s/m] and a Coulomb [N] friction coefficient, a constant force [N]:
the payload's weight on the line that a prior did not hold, a slope) start at zero, or at
a stated prior ``theta0`` (the crane's nominal masses and friction, what a model-based
feed-forward would use as its truth), and are learned on line.
No plant model is inside: nothing says what the mass or the friction is, only that the
drive's force along the reference has this linear-in-parameters form.

Derivation (the desired-compensation adaptive law of Sadegh and Horowitz, 1990, on
the filtered error of the chapter's laws). One axis,
``M q_dd + F(q_d) + b = u + d`` with ``F(v) = f_v v + f_c tanh(v / v_eps)``, ``b`` a
constant force and ``d`` what the axis model leaves out (swing coupling, the friction's
dependence on the actual rather than the reference velocity). With ``e = q - q_d``, ``r = e_dot + Lambda e`` (``Lambda = K_d^-1
K_p``, the chapter's) and a position law ``-K_d r`` (PD is exactly this; the FCMAC's
``f_hat`` and a damper's reference shift sit inside ``inner``),

    M r_dot = u - M a_d - F(v_d) - b + d + M Lambda e_dot,
    u = -K_d r + theta_hat . Y_d   =>   M r_dot = -K_d r + theta_tilde . Y_d + delta,

with ``theta_tilde = theta_hat - theta`` (``theta = [M, f_v, f_c, b]``) and ``delta = d +
M Lambda e_dot`` the remainder. ``V = M r^2 / 2 + theta_tilde' Gamma^-1 theta_tilde / 2`` gives

    V_dot = -K_d r^2 + r delta + theta_tilde' (Y_d r + Gamma^-1 theta_hat_dot),

and the update ``theta_hat_dot = -Gamma Y_d r`` cancels the last term: ``V_dot = -K_d r^2
+ r delta``, so r is ultimately bounded by about ``|delta| / K_d`` and, when ``delta`` is 0,
``r -> 0`` (Barbalat; ``Y_d`` is bounded because it is the reference's). The regressor is
the reference's, not the measured state's, so the law adds no feedback of the noisy
velocity and acceleration. Each parameter is projected onto a box ``|theta_j| <=
theta_max,j`` after the step; for a diagonal ``Gamma`` and a box that holds the true
``theta`` the projection can only lower ``V`` (it moves ``theta_hat`` towards the box,
hence towards ``theta``), so the bound on r stands and the estimates stay bounded
whatever ``delta`` does (no drift).

Gains by a stated rule. While the estimate is off, the position loop settles the
filtered error quasi-statically at ``r ~ theta_tilde . Y_d / K_d``, so along one
regressor ``theta_tilde_j_dot ~ -(Gamma_j Y_j^2 / K_d) theta_tilde_j``: an adaptation
time ``tau`` [s] at the regressor's scale ``s_j`` is ``Gamma_j = K_d / (tau s_j^2)``,
with ``s = (a_s, v_s, 1, 1)``: ``v_s`` the axis's top speed and ``a_s = v_s / t_acc`` (the
drive reaching top speed in ``t_acc`` s). The box: ``theta_max,j = u_lim / s_j``, no
term may ask more than the drive's force limit ``u_lim`` at its regressor's scale.
``tau = inf`` leaves an axis without the term. Discretised at the sample time: the
force uses the estimate held since the last sample, then the estimate steps by
``-ts Gamma Y_d r``.
"""

from __future__ import annotations

import math

import numpy as np

from ._base import DEFAULT_TS, check_parts_ts, check_state_dict

AXES = ("x", "y", "R")
#: Where the regressor's reference comes from (:class:`AdaptiveFeedforward`).
REGRESSORS = ("tracked", "manoeuvre")
TERMS = ("m", "fv", "fc", "b")


def adaptation_gains(kd, tau, v_s, t_acc: float):
    """``Gamma`` (3 axes x 4 terms) by the rule of the module docstring: ``K_d / (tau
    s_j^2)`` with ``s = (v_s / t_acc, v_s, 1, 1)``; 0 on an axis with ``tau = inf``.
    Returns ``(Gamma, s)``."""
    kd, tau, v_s = (np.broadcast_to(np.asarray(v, float), 3) for v in (kd, tau, v_s))
    s = np.stack([v_s / t_acc, v_s, np.ones(3), np.ones(3)], axis=1)
    rate = np.where(np.isfinite(tau), kd / np.where(np.isfinite(tau), tau, 1.0), 0.0)
    return rate[:, None] / s ** 2, s


def prior_outside(theta0, theta_max):
    """``(axis, term)`` of the first prior estimate outside the projection's box
    ``|theta| <= theta_max`` (both (3, 4)), or None when the prior is inside it."""
    out = np.abs(np.asarray(theta0, float)) > np.asarray(theta_max, float) * (1 + 1e-12)
    return tuple(map(int, np.argwhere(out)[0])) if out.any() else None


class AdaptiveFeedforward:
    """``u = inner(t, x, ref) + theta_hat . Y_d`` with ``theta_hat_dot = -Gamma Y_d r``,
    projected on ``|theta_hat| <= theta_max`` (the module docstring has the derivation).

    ``kp``, ``kd``: the position law's gains (Lambda = kp / kd and the rule's K_d);
    ``gamma``, ``theta_max``: (3, 4) arrays, axes x terms (m, fv, fc, b); ``v_eps``
    [m/s]. ``learning = False`` freezes the estimates (and the inner law's learning)."""

    def __init__(self, inner, kp, kd, gamma, theta_max, v_eps: float = 0.01,
                 ts: float = DEFAULT_TS, regressor: str = "tracked", theta0=None):
        self.inner = inner
        if regressor not in REGRESSORS:
            raise ValueError(f"AdaptiveFeedforward: regressor must be one of "
                             f"{', '.join(REGRESSORS)}, got {regressor!r}")
        #: ``tracked``: Y_d of the reference the position loop tracks (a damper's shift
        #: included); ``manoeuvre``: of the manoeuvre's reference, before the shift
        self.regressor_source = regressor
        #: the manoeuvre's reference sample of the current call (set by a
        #: :class:`~cranectl.control.antiswing.DampedComposite` around this law)
        self.manoeuvre_ref = None
        kp = np.broadcast_to(np.asarray(kp, float), 3)
        kd = np.broadcast_to(np.asarray(kd, float), 3)
        if np.any(kd <= 0) or np.any(kp < 0):
            raise ValueError(f"AdaptiveFeedforward: kd must be > 0 and kp >= 0, got {kp!r}, "
                             f"{kd!r}")
        self.Lam = kp / kd
        self.gamma = np.array(gamma, dtype=float)
        self.theta_max = np.array(theta_max, dtype=float)
        for n, v in (("gamma", self.gamma), ("theta_max", self.theta_max)):
            if v.shape != (3, 4) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"AdaptiveFeedforward: {n} must be a finite (3, 4) array "
                                 f">= 0, got {v!r}")
        if not (math.isfinite(v_eps) and v_eps > 0):
            raise ValueError(f"AdaptiveFeedforward: v_eps must be > 0 m/s, got {v_eps!r}")
        #: the estimates' start (a prior; zeros: none), inside the projection's box
        self.theta0 = np.zeros((3, 4)) if theta0 is None else np.array(theta0, dtype=float)
        if self.theta0.shape != (3, 4) or not np.all(np.isfinite(self.theta0)):
            raise ValueError(f"AdaptiveFeedforward: theta0 must be a finite (3, 4) array, got "
                             f"{theta0!r}")
        bad = prior_outside(self.theta0, self.theta_max)
        if bad is not None:
            i, j = bad
            raise ValueError(f"AdaptiveFeedforward: the prior's {TERMS[j]} on {AXES[i]}, "
                             f"{self.theta0[i, j]:g}, is outside the box |theta| <= "
                             f"{self.theta_max[i, j]:g} the drive's force limit allows")
        self.v_eps = float(v_eps)
        self.ts = float(ts)
        check_parts_ts("AdaptiveFeedforward", self.ts, inner_law=inner)
        #: the channels the kernel logs, in order
        self.LOG = tuple(n for a in AXES for n in [f"aff_{a}"] + [f"aff_{t}_{a}" for t in TERMS])
        self.name = getattr(inner, "name", type(inner).__name__) + "+aff"
        self._learning = True
        self.reset()

    @property
    def kernel_params(self) -> np.ndarray:
        """The law's parameters as its kernel (:func:`_learning_kernels.aff_law`) takes
        them, from the current ``Lam``, ``gamma``, ``theta_max``, ``v_eps`` and ``ts``."""
        return np.concatenate([np.asarray(self.Lam, float), np.asarray(self.gamma, float).ravel(),
                               np.asarray(self.theta_max, float).ravel(),
                               [float(self.v_eps), float(self.ts),
                                float(self.regressor_source == "manoeuvre")]])

    def compiled_form(self):
        """The feed-forward around its inner law's form: its parameters, its estimates
        as state."""
        from .compiled import CompiledForm, child_form

        def put(s, end, c=self):
            c.theta = s.reshape(3, 4).copy()

        return CompiledForm("adaptive_ff", self, params=self.kernel_params,
                            state=self.theta.ravel().copy(), log=self.LOG,
                            children=(child_form(self.inner),), put=put,
                            learning=self.learning)

    @property
    def learning(self) -> bool:
        return self._learning

    @learning.setter
    def learning(self, v) -> None:
        self._learning = bool(v)
        if hasattr(self.inner, "learning"):
            self.inner.learning = bool(v)

    @property
    def learned_keys(self) -> tuple[str, ...]:
        return ("aff.theta",) + tuple(getattr(self.inner, "learned_keys", ()))

    def state_dict(self) -> dict:
        out = {"aff.theta": self.theta.copy()}
        if hasattr(self.inner, "state_dict"):
            out.update(self.inner.state_dict())
        return out

    def load_state_dict(self, d) -> None:
        check_state_dict(f"AdaptiveFeedforward {self.name}", self.state_dict(), d)
        self.theta = np.array(d["aff.theta"], dtype=float)
        if hasattr(self.inner, "load_state_dict"):
            self.inner.load_state_dict({k: v for k, v in d.items() if k != "aff.theta"})

    def reset(self) -> None:
        if hasattr(self.inner, "reset"):
            self.inner.reset()
        self.theta = self.theta0.copy()
        self.manoeuvre_ref = None
        self.log: dict[str, float] = {}

    def regressor(self, ref) -> np.ndarray:
        """``Y_d`` (3 axes x 4 terms) of a reference sample."""
        idx = [0, 1, 4]
        a = np.asarray(ref.qdd, float)[idx]
        v = np.asarray(ref.qd, float)[idx]
        return np.stack([a, v, np.tanh(v / self.v_eps), np.ones(3)], axis=1)

    def __call__(self, t, x, ref):
        from ._learning_kernels import aff_law

        u = np.array(self.inner(t, x, ref), dtype=float)
        if u.shape != (3,):
            raise ValueError(f"AdaptiveFeedforward: the inner law returned forces of shape "
                             f"{u.shape}, not (3,)")
        s = self.theta.ravel().copy()
        lg = np.empty(len(self.LOG))
        m = self.manoeuvre_ref if self.manoeuvre_ref is not None else ref
        aff_law(self.kernel_params, s, np.asarray(x, dtype=float), np.asarray(ref.q, float),
                np.asarray(ref.qd, float), np.asarray(ref.qdd, float),
                np.asarray(m.qd, float), np.asarray(m.qdd, float), bool(self.learning), u, lg)
        self.theta = s.reshape(3, 4)
        log = dict(getattr(self.inner, "log", {}))
        log.update(zip(self.LOG, lg.tolist()))
        self.log = log
        return u


__all__ = ["AdaptiveFeedforward", "adaptation_gains", "prior_outside"]
