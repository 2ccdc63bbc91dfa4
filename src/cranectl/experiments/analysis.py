"""What needs the plant model to judge a model-free controller, computed from a run's
log on the simulation side: the true uncertainty f(s) of (4.11)/(4.15), and the
Lyapunov function V of (4.22).

The true uncertainty. With e = q - q_d, r = e_dot + Lambda e (Lambda zero on the swing
angles, whose references are zero) and the plant M q_dd + C q_d + G + F = tau_pos + D,
where tau_pos is the position law's output and D everything else that acts on the
actuated axes (the anti-swing terms A_2, B_2 and any saturation cut), substituting
q_dot = r + q_d_dot - Lambda e gives (4.11) for a moving reference:

    M r_dot = tau_pos - C r + f,
    f = M Lambda e_dot - M q_d_dd - C (q_d_dot - Lambda e) - G - F + D

which reduces to the chapter's f = M Lambda x_dot + C Lambda x~_1 - G - T x_dot - D for
regulation (q_d_dot = q_d_dd = 0). The printed sign of D in (4.10) contradicts (4.7)
(F_x = A_1 + A_2 puts the anti-swing force on the plant with a plus sign); the plus
sign here is the physical one. The compensator estimates the actuated rows
(x_w, y_w, R) of f.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .._layout import ACTUATED, COORD_NAMES, INPUT_NAMES

if TYPE_CHECKING:
    from .setup import ChapterSetup

ACT = list(ACTUATED)


class TrackedReference:
    """The reference the position law actually tracked in a run: the manoeuvre's, or,
    where a swing damper shifted it through the reference (its log ``ctrl.shift_x``,
    ``ctrl.theta_a``, ``ctrl.c_a`` and the same for y), the shifted one on (x_w, y_w):
    ``q + delta``, ``q_dot + c theta - delta / t_return``, ``q_dd + c theta_dot`` (the
    damper's law, :class:`cranectl.control.SwingDamper`), at the run's samples. The
    uncertainty the compensator estimates is defined against this reference."""

    def __init__(self, res, reference, t_return: float = math.inf):
        self.reference = reference
        self.shifted = "ctrl.shift_x" in res and "ctrl.c_a" in res
        if self.shifted:
            self.t = np.asarray(res.time)
            self.t_return = float(t_return)
            self.log = {k: np.asarray(res[f"ctrl.{k}"]) for k in
                        ("shift_x", "shift_y", "theta_a", "theta_b", "c_a", "c_b")}
            self.rates = (np.asarray(res["alpha_dot"]), np.asarray(res["beta_dot"]))

    def __call__(self, t):
        rs = self.reference(t)
        if not self.shifted:
            return rs
        k = int(np.clip(np.searchsorted(self.t, t - 1e-9), 0, len(self.t) - 1))
        g = self.log
        q, qd, qdd = rs.q.copy(), rs.qd.copy(), rs.qdd.copy()
        for i, (s, th, c, rate) in enumerate((("shift_x", "theta_a", "c_a", self.rates[0]),
                                              ("shift_y", "theta_b", "c_b", self.rates[1]))):
            q[i] += g[s][k]
            qd[i] += g[c][k] * g[th][k] - g[s][k] / self.t_return
            qdd[i] += g[c][k] * rate[k]
        return type(rs)(q, qd, qdd)


def _lambda5(lam3):
    L = np.zeros(5)
    L[ACT] = lam3
    return L


def true_uncertainty(model, res, reference, lam, t_return: float = math.inf) -> np.ndarray:
    """(N, 3) true f(s) on (x_w, y_w, R) at every sample of ``res`` (against the
    reference the position law tracked, :class:`TrackedReference`; ``t_return`` is a
    reference-shifting damper's return time)."""
    reference = TrackedReference(res, reference, t_return)
    L = _lambda5(lam)
    X = res.states
    n = len(res)
    out = np.full((n, 3), np.nan)
    u = res.inputs
    if "ctrl.A1" in res:
        u_pos = np.column_stack([res["ctrl.A1"], res["ctrl.B1"], res["F_R_cmd"]])
    else:
        u_pos = np.column_stack([res[n_ + "_cmd"] for n_ in INPUT_NAMES])
    for k in range(n):
        q, qd = X[k, :5], X[k, 5:]
        rs = reference(res.time[k])
        e = q - rs.q
        e[[2, 3]] = q[[2, 3]]
        ed = qd - rs.qd
        M = model.mass_matrix(q)
        C = model.coriolis_matrix(q, qd)
        G = model.gravity(q)
        F = model.friction(qd)
        D = np.zeros(5)
        D[ACT] = u[k] - u_pos[k]
        f = M @ (L * ed) - M @ rs.qdd - C @ (rs.qd - L * e) - G - F + D
        out[k] = f[ACT]
    return out


def filtered_error_5(res, reference, lam, t_return: float = math.inf) -> np.ndarray:
    """(N, 5) r = e_dot + Lambda e on all coordinates (on the angles r is their rate)."""
    reference = TrackedReference(res, reference, t_return)
    L = _lambda5(lam)
    X = res.states
    out = np.empty((len(res), 5))
    for k in range(len(res)):
        rs = reference(res.time[k])
        e = X[k, :5] - rs.q
        out[k] = X[k, 5:] - rs.qd + L * e
    return out


def recorded(res, prefix: str, axis: str) -> np.ndarray:
    """(N, l) matrix of a recorded per-rule channel, e.g. ``W``/``phi`` of axis x."""
    cols = sorted((k for k in res.channels if k.startswith(f"ctrl.{prefix}_{axis}_")),
                  key=lambda k: int(k.rsplit("_", 1)[1]))
    if not cols:
        raise KeyError(f"run has no recorded {prefix}_{axis}_* channels (use record=True)")
    return np.column_stack([res[c] for c in cols])


def fit_w0(res, f_true, ridge: float = 1e-3) -> list[np.ndarray]:
    """W0 per axis fitted to the true uncertainty along the run, f_p ~ W0_p phi_p, by
    regularised least squares: minimise |Phi w - f|^2 + lam |w|^2 with
    lam = ridge * tr(Phi^T Phi) / l. Rules that barely fire along the run leave plain
    least squares ill-posed (weights of 1e4 N and more on rules that never act); the
    Lyapunov argument holds for any fixed W0, and a small ridge picks a sensible one."""
    out = []
    for p, axis in enumerate(("x", "y", "R")):
        Phi = recorded(res, "phi", axis)
        ok = np.isfinite(f_true[:, p]) & np.all(np.isfinite(Phi), axis=1)
        A, f = Phi[ok], f_true[ok, p]
        G = A.T @ A
        lam = ridge * np.trace(G) / G.shape[0]
        out.append(np.linalg.solve(G + lam * np.eye(G.shape[0]), A.T @ f))
    return out


def lyapunov(model, res, reference, lam, k_w: float, w0=None,
             t_return: float = math.inf) -> dict[str, np.ndarray]:
    """V of (4.22) along the run: r^T M r + sum_p |W_p - W0_p|^2 / k_w,p.

    ``k_w`` is one learning gain or one per axis (x, y, R). ``w0`` defaults to the
    least-squares fit of the true uncertainty along the run. V is a diagnostic, not a
    certificate: Theorems 4.1/4.2 need K > 0 on all five coordinates, and the swing
    angles have no actuator (see :mod:`cranectl.fcmac._fcmac`, "What the theorems cover").
    Returns the two parts, V, and ||r|| (5-vector r, see :func:`filtered_error_5`).
    """
    f = true_uncertainty(model, res, reference, lam, t_return)
    if w0 is None:
        w0 = fit_w0(res, f)
    r5 = filtered_error_5(res, reference, lam, t_return)
    X = res.states
    kin = np.array([r5[k] @ model.mass_matrix(X[k, :5]) @ r5[k] for k in range(len(res))])
    wt = np.zeros(len(res))
    kw = np.broadcast_to(np.asarray(k_w, dtype=float), 3)
    for p, axis in enumerate(("x", "y", "R")):
        W = recorded(res, "W", axis)
        wt += np.sum((W - w0[p]) ** 2, axis=1) / kw[p]
    return {"V": kin + wt, "V_r": kin, "V_w": wt, "r_norm": np.linalg.norm(r5, axis=1),
            "f_true": f, "w0": w0}


def compare_estimate(res, f_true, t0: float = 0.0) -> dict[str, dict[str, float]]:
    """Correlation and RMS gap between f_hat (logged) and the true f per axis, t >= t0."""
    m = res.time >= t0
    out = {}
    for p, axis in enumerate(("x", "y", "R")):
        fh = res[f"ctrl.f_hat_{axis}"][m]
        ft = f_true[m, p]
        ok = np.isfinite(fh) & np.isfinite(ft)
        fh, ft = fh[ok], ft[ok]
        if fh.size < 2:
            out[axis] = {"corr": float("nan"), "rms_gap": float("nan"), "rms_f": float("nan")}
            continue
        corr = float(np.corrcoef(fh, ft)[0, 1]) if fh.std() > 0 and ft.std() > 0 else float("nan")
        out[axis] = {"corr": corr, "rms_gap": float(np.sqrt(np.mean((fh - ft) ** 2))),
                     "rms_f": float(np.sqrt(np.mean(ft**2)))}
    return out


__all__ = ["COORD_NAMES", "analyse", "analyse_reading", "compare_estimate", "filtered_error_5",
           "fit_w0", "lyapunov", "payload_path", "recorded", "swing_modes", "true_uncertainty"]


def swing_modes(model, kp, kd, antiswing_kp=(0.0, 0.0), antiswing_kd=(0.0, 0.0), R_d=0.6,
                eps=1e-6) -> dict[str, complex]:
    """The alpha and beta swing modes of the plant closed with position PD (kp, kd on
    x_w, y_w, R) and the anti-swing PD part of (4.9), linearised at the hanging
    equilibrium with Coulomb friction left out (it does not linearise at zero speed) and
    the integral terms left out (their gains are small). Returns, for each angle, the
    eigenvalue (Im > 0) whose eigenvector moves that angle most: a negative real part
    is damped, a positive one grows."""
    p = model.params
    lin = type(model)(p.viscous_only())
    kp, kd = np.asarray(kp, float), np.asarray(kd, float)
    akp, akd = np.asarray(antiswing_kp, float), np.asarray(antiswing_kd, float)
    q_ref = np.array([0.0, 0.0, R_d])
    hold = np.array([0.0, 0.0, -p.M_c * p.g])

    def f(x):
        u = -kp * (x[ACT] - q_ref) - kd * x[[5, 6, 9]] + hold
        u[0] += akp[0] * x[2] + akd[0] * x[7]
        u[1] += akp[1] * x[3] + akd[1] * x[8]
        return lin.derivative(0.0, x, u)

    x0 = np.zeros(10)
    x0[4] = R_d
    J = np.empty((10, 10))
    for i in range(10):
        d = np.zeros(10)
        d[i] = eps
        J[:, i] = (f(x0 + d) - f(x0 - d)) / (2 * eps)
    w, v = np.linalg.eig(J)
    up = np.nonzero(w.imag > 1e-6)[0]
    out = {}
    for name, i in (("alpha", 2), ("beta", 3)):
        k = up[np.argmax(np.abs(v[i, up]) / np.linalg.norm(v[:, up], axis=0))]
        out[name] = complex(w[k])
    return out


def _t_return(spec) -> float:
    """The return time of a config-built run's damper (inf: no damper or none given)."""
    cfg = getattr(spec, "config", None)
    return cfg.antiswing.t_return if cfg is not None and cfg.antiswing.kind == "damper" \
        else math.inf


def payload_path(model, res) -> np.ndarray:
    """(N, 3) payload position in the world frame at every sample of ``res`` [m]."""
    X = res.states
    return np.array([model.payload(X[k])[0] for k in range(len(res))]).reshape(len(res), 3)


def analyse(runs: dict, setup: ChapterSetup) -> dict:
    """Per reading: the true uncertainty f(s) along the main run and how well f_hat
    tracks it over the last lap; the Lyapunov function (4.22) along the Theorem 4.1 run;
    the main run's payload path (:func:`analyse_reading`)."""
    from .runs import ROLES

    return {rd: analyse_reading(runs[f"{rd}/{ROLES['main']}"], runs[f"{rd}/{ROLES['lyapunov']}"],
                                rd, setup) for rd in setup.readings}


def analyse_reading(main_run: tuple, lyapunov_run: tuple, reading: str,
                    setup: ChapterSetup) -> dict:
    """:func:`analyse` of one reading, from its main run and its Theorem 4.1 run, each a
    (RunSpec, SimResult)."""
    from ..plant import CraneModel, preset
    from .setup import gains

    model = CraneModel(preset(setup.preset))
    ref = setup.reference()
    g = gains(reading, setup)
    lam = g["kp"] / g["kd"]
    spec, main = main_run
    f_true = true_uncertainty(model, main, ref, lam, _t_return(spec))
    spec41, r41 = lyapunov_run
    k_w = (setup.k_w if spec41.config is None else
           [getattr(spec41.config.compensator, a).k_w for a in ("x", "y", "R")])
    ly = lyapunov(model, r41, ref, lam, k_w=k_w, t_return=_t_return(spec41))
    dV = np.diff(ly["V"])
    big = ly["r_norm"][:-1] > np.quantile(ly["r_norm"], 0.8)
    return {
        "f_true": f_true,
        "payload": payload_path(model, main),
        "fhat_vs_true_last_lap": compare_estimate(main, f_true, t0=setup.last_lap()[0]),
        "lyapunov_series": ly,
        "lyapunov": {"V0": float(ly["V"][0]), "V_max": float(np.max(ly["V"])),
                     "V_end": float(ly["V"][-1]),
                     "frac_decreasing_when_r_large": float(np.mean(dV[big] < 0)),
                     "status": r41.status},
    }
