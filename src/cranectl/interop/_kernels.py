"""Compiled steps of the Gymnasium environments: one crane (:func:`crane_step`) and many
in one call (:func:`vector_step`), over the plant's RK4 kernel
(:func:`cranectl.plant._kernels.rk4_ext_into`).

The observation layout is that of :data:`cranectl.interop.control_sys.CONTROLLER_INPUTS`:
the state (10), then the reference positions, velocities and accelerations of
(x_w, y_w, R) (9). The reward, per step of ``ts`` seconds, is

    r = -ts (|q_act - q_act,d|^2 / L^2 + (alpha^2 + beta^2) / theta_0^2 + w_u |u / u_max|^2)

with ``wts = [ts, 1 / L^2, 1 / theta_0^2, w_u]``; it is computed on the true state after
the step, the force ``u`` as applied.
"""

from __future__ import annotations

import math

import numpy as np

from .._compile import njit
from ..plant._kernels import KERNELS
from ..sim._kernels import drive_law, measure_law

_jit = njit(cache=True)
_rk4 = KERNELS.rk4_ext_into


def _k(f):
    return _jit(f) if _jit is not None else f


@_k
def observe(x, rq, rqd, rqdd, obs):
    """The observation of state ``x`` and the reference sample: 19 values to ``obs``."""
    for i in range(10):
        obs[i] = x[i]
    for a in range(3):
        j = 4 if a == 2 else a
        obs[10 + a] = rq[j]
        obs[13 + a] = rqd[j]
        obs[16 + a] = rqdd[j]


@_k
def crane_step(x, u, fp, p, fr, h, n_sub, rq, rqd, rqdd, bounds, umax, wts, obs):
    """Advance ``x`` (in place) by ``n_sub`` RK4 steps of ``h`` with the force ``u`` (as
    applied) and the payload force ``fp`` held; the observation of the new state and the
    next reference sample goes to ``obs``. Returns ``(reward, terminated)``: terminated
    when the state is not finite or outside ``bounds`` (5 x 2: x_w, y_w, R, alpha,
    beta, as the closed loop checks them)."""
    _rk4(x, u, fp, p, fr, h, n_sub, x)
    observe(x, rq, rqd, rqdd, obs)
    bad = False
    for i in range(10):
        if not math.isfinite(x[i]):
            bad = True
    if not bad:
        for j in range(5):
            i = 0 if j == 0 else 1 if j == 1 else 4 if j == 2 else 2 if j == 3 else 3
            if x[i] < bounds[j, 0] or x[i] > bounds[j, 1]:
                bad = True
    e2 = 0.0
    for a in range(3):
        j = 4 if a == 2 else a
        d = x[j] - rq[j]
        e2 += d * d
    s2 = x[2] * x[2] + x[3] * x[3]
    u2 = 0.0
    for a in range(3):
        v = u[a] / umax[a]
        u2 += v * v
    r = -wts[0] * (e2 * wts[1] + s2 * wts[2] + wts[3] * u2)
    if bad or not math.isfinite(r):
        r = -wts[0] * 1e3
    return r, bad


@_k
def vector_step(X, U, P, FR, h, n_sub, RQ, RQD, RQDD, K, bounds, umax, wts, OBS, REW,
                TERM):
    """:func:`crane_step` for every crane ``i`` (rows of ``X``, ``U`` (saturated here at
    ``umax``, row ``i`` of the crane's limits), ``P``, ``FR``), at its sample ``K[i]`` of
    its reference table (``RQ[i, K[i] + 1]`` is the next sample); ``K`` advances."""
    fp = np.zeros(3)
    u = np.empty(3)
    for i in range(X.shape[0]):
        for a in range(3):
            u[a] = min(max(U[i, a], -umax[i, a]), umax[i, a])
        k = K[i] + 1
        r, bad = crane_step(X[i], u, fp, P[i], FR[i], h, n_sub, RQ[i, k], RQD[i, k],
                            RQDD[i, k], bounds[i], umax[i], wts[i], OBS[i])
        REW[i] = r
        TERM[i] = bad
        K[i] = k


@_k
def vector_step_cond(X, U, P, FR, h, n_sub, RQ, RQD, RQDD, K, bounds, umax, wts, OBS, REW,
                     TERM, drive, DP, DS, FP, sense, SP, SS, NOISE, NT, use_noise):
    """:func:`vector_step` under realistic conditions, as :class:`CraneEnv.step` runs them
    for one crane: when ``drive``, the saturated force goes through
    :func:`cranectl.sim._kernels.drive_law` (parameters ``DP``, crane ``i``'s state
    ``DS[i]``); the payload force of the step is ``FP[i, K[i]]`` (the wind's table); when
    ``sense``, the observation's state is measured by
    :func:`cranectl.sim._kernels.measure_law` (parameters ``SP``, state ``SS[i]``, the
    noise row ``NOISE[i, min(K[i], NT[i] - 1)]`` of the new sample) unless the step
    ended on a limit."""
    u = np.empty(3)
    y = np.empty(10)
    for i in range(X.shape[0]):
        for a in range(3):
            u[a] = min(max(U[i, a], -umax[i, a]), umax[i, a])
        if drive:
            drive_law(DP, DS[i], u)
        k = K[i] + 1
        r, bad = crane_step(X[i], u, FP[i, K[i]], P[i], FR[i], h, n_sub, RQ[i, k], RQD[i, k],
                            RQDD[i, k], bounds[i], umax[i], wts[i], OBS[i])
        if sense and not bad:
            measure_law(SP, SS[i], NOISE[i, min(k, NT[i] - 1)], use_noise, X[i], y)
            for j in range(10):
                OBS[i, j] = y[j]
        REW[i] = r
        TERM[i] = bad
        K[i] = k


__all__ = ["crane_step", "observe", "vector_step", "vector_step_cond"]
