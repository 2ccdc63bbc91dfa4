"""The controllers' laws, written once, as compiled kernels over flat arrays.

Every law of the registry's controllers is a function here: position PD and PID,
the anti-swing PID (4.9), the LQR with integral action, PD with FCMAC compensation
(4.14) with both learning laws (through :mod:`cranectl.fcmac._kernels`), and the swing
damper in both compositions. The Controller classes (:mod:`cranectl.control.pid`,
:mod:`.antiswing`, :mod:`.lqr`, :mod:`.pd_fcmac`) are thin wrappers that call these
kernels once per sample, and the compiled closed loop (:mod:`cranectl.sim._fast`) calls
the very same kernels from inside its sample loop: there is one implementation of each
law, and the per-sample Python loop and the compiled loop run the same arithmetic.

Conventions: ``x`` is the measured state (10), ``rq``, ``rqd``, ``rqdd`` the reference
sample's positions, velocities and accelerations (5 each); ``p`` a law's parameters
and ``s`` its state (flat float arrays, layouts in each docstring); outputs go to
``u`` (3 forces [N]) and ``log`` (the law's logged channels, in the order its class
names them). Kernels are compiled with Numba's on-disk cache (``cache=True``) through
the package's switch :func:`cranectl._compile.njit`; without Numba they are the plain
Python functions.
"""

from __future__ import annotations

import math

import numpy as np

from .._compile import njit
from ..fcmac._kernels import albus_active, albus_forward, albus_learn, net_forward, net_update

_jit = njit(cache=True)
COMPILED = _jit is not None

#: Overflow guard of the FCMAC forward pass (the value of ``cranectl.fcmac.S_CLIP``).
S_CLIP = 1.0e6
#: Gravity constant of the swing damper's gain rule (``antiswing.G0``).
G0 = 9.81
#: Line-length floor of the damper's gain rule [m].
R_MIN = 0.05


def _k(f):
    return _jit(f) if _jit is not None else f


@_k
def sgn(v):
    """numpy.sign for a float (0 at 0)."""
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@_k
def pd_law(p, x, rq, rqd, u):
    """``u = -K_p e - K_d e_dot`` on (x_w, y_w, R); ``p = [kp(3), kd(3)]``."""
    for a in range(3):
        i = 4 if a == 2 else a
        e = x[i] - rq[i]
        ed = x[5 + i] - rqd[i]
        u[a] = -p[a] * e - p[3 + a] * ed


@_k
def pid_law(p, s, x, rq, rqd, u, log):
    """PID with clamping anti-windup. ``p = [kp(3), kd(3), ki(3), u_max(3) (inf: none),
    ts]``, ``s = integral(3)`` (advanced in place), ``log = [int_x, int_y, int_R]``."""
    ts = p[12]
    for a in range(3):
        i = 4 if a == 2 else a
        e = x[i] - rq[i]
        ed = x[5 + i] - rqd[i]
        v = -p[a] * e - p[3 + a] * ed - p[6 + a] * s[a]
        u[a] = v
        grow = True
        if abs(v) > p[9 + a] and sgn(-p[6 + a] * e) == sgn(v):
            grow = False
        s[a] = s[a] + (e * ts if grow else 0.0)
        log[a] = s[a]


@_k
def antiswing_law(p, s, x, f, log):
    """The anti-swing PID (4.9): ``f = [A_2, B_2, 0]``. ``p = [kp(2), kd(2), ki(2), ts]``,
    ``s = integral(2)`` of (alpha, beta), ``log = [A2, B2]``."""
    ts = p[6]
    for a in range(2):
        ang = x[2 + a]
        rate = x[7 + a]
        v = p[a] * ang + p[2 + a] * rate + p[4 + a] * s[a]
        s[a] = s[a] + ang * ts
        f[a] = v
        log[a] = v
    f[2] = 0.0


@_k
def lqi_law(p, s, x, rq, rqd, u, log):
    """LQR with integral action: ``u = u_0 - K_x (x - x_d) - K_i int e``, clamping
    anti-windup. ``p = [K_x (3 x 10, row-major), K_i (3 x 3), u_0(3), u_max(3), ts]``,
    ``s = integral(3)``, ``log = [int_x, int_y, int_R]``."""
    ts = p[45]  # the errors e = x - x_d are formed where used (no work array per sample)
    for a in range(3):
        acc = 0.0
        for j in range(5):
            acc += p[10 * a + j] * (x[j] - rq[j])
        for j in range(5):
            acc += p[10 * a + 5 + j] * (x[5 + j] - rqd[j])
        ai = 0.0
        for j in range(3):
            ai += p[30 + 3 * a + j] * s[j]
        u[a] = p[39 + a] - acc - ai
    for a in range(3):
        ki_e = 0.0
        for j in range(3):
            jj = 4 if j == 2 else j
            ki_e += p[30 + 3 * a + j] * (x[jj] - rq[jj])
        i = 4 if a == 2 else a
        grow = True
        if abs(u[a]) > p[42 + a] and sgn(-ki_e) == sgn(u[a]):
            grow = False
        s[a] = s[a] + ((x[i] - rq[i]) * ts if grow else 0.0)
        log[a] = s[a]


# ------------------------------------------------------------------ PD + fuzzy CMAC

#: Inputs per subsystem (X, Y, R) of (4.12).
FCMAC_INPUTS = (5, 5, 3)
#: The antecedents of (4.12) as positions in the vector ``z = [x (10), e (3)]`` (state,
#: then the tracking errors on x_w, y_w, R): X (x_w, alpha, x_w_dot, alpha_dot, e_x),
#: Y (y_w, beta, y_w_dot, beta_dot, e_y), R (R, R_dot, e_R).
CHAPTER_SELECTION = ((0, 2, 5, 7, 10), (1, 3, 6, 8, 11), (4, 9, 12))
#: Most inputs one subsystem can see (every entry of ``z`` once).
FCMAC_MAX_INPUTS = 13
#: Per-network configuration entries in ``p`` before ``lo`` and ``inv``.
FCMAC_CFG = 9
#: Scratch floats :func:`pdfcmac_law` needs.
FCMAC_WORK = 11 + 2 * FCMAC_MAX_INPUTS
#: Scratch floats :func:`pdalbus_law` needs before the largest tiling count.
ALBUS_WORK = FCMAC_WORK


def selection_array(selection) -> np.ndarray:
    """The ``sel`` argument of :func:`pdfcmac_law` for three index tuples into ``z``:
    ``[n_X, n_Y, n_R, X's indices, Y's, R's]`` (int64)."""
    sel = [len(t) for t in selection] + [int(i) for t in selection for i in t]
    return np.array(sel, dtype=np.int64)


@_k
def _norm(a):
    return _norm_at(a, 0, a.size)


@_k
def _norm_at(a, lo, hi):
    """The Euclidean norm of ``a[lo:hi]``, summed in index order."""
    acc = 0.0
    for i in range(lo, hi):
        acc += a[i] * a[i]
    return math.sqrt(acc)


@_k
def _pd_errors(p, x, rq, rqd, e, r):
    """Tracking errors ``e`` and filtered errors ``r = e_dot + Lambda e`` on (x_w, y_w,
    R) of the PD + compensator laws (``p = [K(3), Lambda(3), ...]``)."""
    _pd_errors_at(p, x, rq, rqd, e, 0, r, 0)


@_k
def _pd_errors_at(p, x, rq, rqd, E, eo, R, ro):
    """:func:`_pd_errors` into ``E[eo:eo + 3]`` and ``R[ro:ro + 3]`` (offsets into
    storage, where a slice would make a new array)."""
    for a in range(3):
        i = 4 if a == 2 else a
        e = x[i] - rq[i]
        E[eo + a] = e
        R[ro + a] = (x[5 + i] - rqd[i]) + p[3 + a] * e


@_k
def _scaled_inputs(sel, qo, n, x, e, lo, inv, raw, sc):
    """A subsystem's inputs gathered from ``[x, e]`` (positions ``sel[qo:qo + n]``) and
    scaled, ``(raw - lo) * inv``."""
    for j in range(n):
        q = sel[qo + j]
        raw[j] = x[q] if q < 10 else e[q - 10]
    _scale_at(n, raw, 0, lo, 0, inv, 0, sc, 0)


@_k
def _scale_at(n, raw, ro, lo, lo0, inv, io, sc, so):
    """``sc[so + j] = (raw[ro + j] - lo[lo0 + j]) * inv[io + j]``, j < n."""
    for j in range(n):
        sc[so + j] = (raw[ro + j] - lo[lo0 + j]) * inv[io + j]


@_k
def _pd_output(p, r, fh, u, log):
    """``u = -K r - f_hat`` (4.14), and the channels ``f_hat``, ``r``."""
    _pd_output_at(p, r, 0, fh, 0, u, log)


@_k
def _pd_output_at(p, R, ro, FH, fo, u, log):
    """:func:`_pd_output` with ``r = R[ro:ro + 3]``, ``f_hat = FH[fo:fo + 3]``."""
    for a in range(3):
        u[a] = -p[a] * R[ro + a] - FH[fo + a]
        log[a] = FH[fo + a]
        log[3 + a] = R[ro + a]


#: Where :func:`pdfcmac_law` keeps its values in the scratch ``w``: r (3), e (3),
#: f_hat (3), y, r of one subsystem, a subsystem's raw inputs, then its scaled inputs.
W_R, W_E, W_FH, W_Y, W_RA, W_RAW, W_SC = 0, 3, 6, 9, 10, 11, 11 + FCMAC_MAX_INPUTS


@_k
def pdfcmac_law(L, sel, p, s, s_new, x, rq, rqd, learning, record, u, log, phis, w):
    """PD with fuzzy CMAC compensation (4.14), three subsystems (X, Y, R).

    ``L`` (int, 3): rules per subsystem. ``sel`` (int, :func:`selection_array`): the
    number of inputs ``n`` of each subsystem, then the positions of its inputs in
    ``z = [x (10), e (3)]`` (the antecedents of (4.12) are :data:`CHAPTER_SELECTION`;
    a configured compensator sees others). ``p = [K(3), Lambda(3), ts]`` then per
    subsystem ``[k_w, k_c, k_b, sigma_min, full, robust, sigma_mod, deadzone, w_max,
    lo(n), inv(n)]`` (``inv = 1/(hi - lo)``). ``s`` holds per subsystem
    ``W (1 x L), c (L x n), sigma (L x n), 1 / sigma (L x n)`` (the reciprocals carried
    with the widths: the learning step reads them and writes those of the new widths,
    so it divides once per width instead of twice, with the same numbers); the learned parameters after the sample go to ``s_new`` (a
    copy of ``s`` when ``learning`` is false). ``log = [f_hat(3), r(3),
    |W|, |c|, |sigma| per subsystem, then with ``record`` per subsystem w_i, phi_i for
    each rule (the weights before the step)]``; ``phis`` (sum of ``L``) gets the
    subsystems' normalised firing strengths; ``w`` is scratch storage (at least
    :data:`FCMAC_WORK` floats, layout ``W_R`` ..). Returns 0, or 1 for a NaN input (or a
    non-finite one while learning, which would poison the parameters for good).

    Storage is addressed by offsets (the networks' in ``s``, the scratch in ``w``), not by
    slices: a slice or a reshape in compiled code is a new reference-counted array, and
    the seventy or so a sample made (slices and their reshapes) cost a third of the
    sample's time.
    """
    _pd_errors_at(p, x, rq, rqd, w, W_E, w, W_R)
    dt = p[6]
    po = 7
    # int64, not the literal 0: the kernels they are passed to would otherwise be
    # compiled twice, for Literal[int](0) while the types settle and for int64
    so = np.int64(0)
    lo_rec = 15
    lo_phi = np.int64(0)
    qo = 3
    for a in range(3):
        n = sel[a]
        nl = L[a]
        for j in range(n):
            q = sel[qo + j]
            w[W_RAW + j] = x[q] if q < 10 else w[W_E + q - 10]
        _scale_at(n, w, W_RAW, p, po + FCMAC_CFG, p, po + FCMAC_CFG + n, w, W_SC)
        qo += n
        if learning:
            for j in range(n):
                if not math.isfinite(w[W_SC + j]):
                    return 1
            if not math.isfinite(w[W_R + a]):
                return 1
        if not net_forward(s, so, 1, nl, n, w, W_SC, w, W_Y, phis, lo_phi):
            for j in range(n):
                if math.isnan(w[W_SC + j]):
                    return 1
                w[W_SC + j] = min(max(w[W_SC + j], -S_CLIP), S_CLIP)
            net_forward(s, so, 1, nl, n, w, W_SC, w, W_Y, phis, lo_phi)
        w[W_FH + a] = w[W_Y]
        if record:
            for i in range(nl):
                log[lo_rec + 2 * i] = s[so + i]
                log[lo_rec + 2 * i + 1] = phis[lo_phi + i]
            lo_rec += 2 * nl
        w[W_RA] = w[W_R + a]
        robust = int(p[po + 5])
        inside = robust == 2 and math.sqrt(w[W_RA] * w[W_RA]) < p[po + 7]
        if learning and not inside:
            qc, qg = net_update(s, so, s_new, 1, nl, n, w, W_SC, w, W_RA, dt, w, W_Y, phis,
                                lo_phi, p[po], p[po + 1], p[po + 2], p[po + 3],
                                p[po + 4] != 0.0, robust, p[po + 6], p[po + 7], p[po + 8])
            log[7 + 3 * a] = math.sqrt(qc)  # |c|, |sigma| of the new parameters
            log[8 + 3 * a] = math.sqrt(qg)
        else:
            for k in range(so, so + nl + 3 * nl * n):
                s_new[k] = s[k]
            log[7 + 3 * a] = _norm_at(s_new, so + nl, so + nl + nl * n)
            log[8 + 3 * a] = _norm_at(s_new, so + nl + nl * n, so + nl + 2 * nl * n)
        lo_phi += nl
        log[6 + 3 * a] = _norm_at(s_new, so, so + nl)
        po += FCMAC_CFG + 2 * n
        so += nl + 3 * nl * n
    _pd_output_at(p, w, W_R, w, W_FH, u, log)
    return 0


@_k
def pdalbus_law(L, sel, p, s, x, rq, rqd, learning, u, log, phis, w):
    """PD with Albus CMAC compensation: (4.14) with the three subsystems' networks
    Albus's crisp CMAC (:mod:`cranectl.fcmac._albus`), learning in place.

    ``L``, ``sel`` as in :func:`pdfcmac_law`; ``p = [K(3), Lambda(3), ts]`` then per
    subsystem ``[k_w, m, l, memory_size (0: none), n_weights, 0, 0, 0, 0, lo(n),
    inv(n)]``; ``s`` holds the subsystems' weight tables one after the other (updated
    in place when ``learning``); ``log = [f_hat(3), r(3), |W| per subsystem]``; ``phis``
    gets the active cells' indices of each subsystem (``l`` each); ``w`` scratch
    (:data:`ALBUS_WORK` + the largest ``l``). Returns 0, or 1 for a non-finite input."""
    r = w[0:3]
    e = w[3:6]
    _pd_errors(p, x, rq, rqd, e, r)
    dt = p[6]
    po = 7
    so = 0
    qo = 3
    lo_phi = 0
    fh = w[6:9]
    y = w[9:10]
    ra = w[10:11]
    idx = np.empty(0, dtype=np.int64)
    for a in range(3):  # every input is checked before any network learns
        n = sel[a]
        sc = w[11 + FCMAC_MAX_INPUTS:11 + FCMAC_MAX_INPUTS + n]
        _scaled_inputs(sel, qo, n, x, e, p[po + FCMAC_CFG:po + FCMAC_CFG + n],
                       p[po + FCMAC_CFG + n:po + FCMAC_CFG + 2 * n], w[11:11 + n], sc)
        for j in range(n):
            if not math.isfinite(sc[j]):
                return 1
        qo += n
        po += FCMAC_CFG + 2 * n
    po = 7
    qo = 3
    for a in range(3):
        n = sel[a]
        m, l, mem, nw = int(p[po + 1]), int(p[po + 2]), int(p[po + 3]), int(p[po + 4])
        sc = w[11 + FCMAC_MAX_INPUTS:11 + FCMAC_MAX_INPUTS + n]
        _scaled_inputs(sel, qo, n, x, e, p[po + FCMAC_CFG:po + FCMAC_CFG + n],
                       p[po + FCMAC_CFG + n:po + FCMAC_CFG + 2 * n], w[11:11 + n], sc)
        qo += n
        if learning and not math.isfinite(r[a]):
            return 1
        if idx.size != l:
            idx = np.empty(l, dtype=np.int64)
        albus_active(sc, m, l, mem, idx)
        W = s[so:so + nw].reshape((1, nw))
        albus_forward(W, idx, w[ALBUS_WORK:ALBUS_WORK + l], y)
        fh[a] = y[0]
        for q in range(l):
            phis[lo_phi + q] = idx[q]
        lo_phi += l
        if learning:
            ra[0] = r[a]
            albus_learn(W, idx, ra, dt, p[po])
        log[6 + a] = _norm(s[so:so + nw])
        po += FCMAC_CFG + 2 * n
        so += nw
    _pd_output(p, r, fh, u, log)
    return 0


# ------------------------------------------------------------------ actuation


@_k
def _clip(v, lo, hi):
    """numpy.clip of one float (NaN stays NaN)."""
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


@_k
def actuation_law(p, s, u, log):
    """Feed-forward, force-rate limit and per-axis force limits of a command ``u`` (3,
    changed in place), in that order. ``p = [u_min(3), u_max(3), rate(3) (N per sample),
    u_ff(3), rate_on]``; ``s = [u_prev(3), started]`` (advanced: the force sent, and 1);
    ``log = [rate_lim(3) (only with rate_on), lim(3)]``, each 1 where that limit acted
    (no rate limit before the first force)."""
    o = 0
    for a in range(3):
        u[a] = u[a] + p[9 + a]
    if p[12] != 0.0:
        for a in range(3):
            v = u[a]
            if s[3] != 0.0:
                v = _clip(v, s[a] - p[6 + a], s[a] + p[6 + a])
            log[a] = 1.0 if v != u[a] else 0.0
            u[a] = v
        o = 3
    for a in range(3):
        v = _clip(u[a], p[a], p[3 + a])
        log[o + a] = 1.0 if v != u[a] else 0.0
        u[a] = v
        s[a] = v
    s[3] = 1.0


# ------------------------------------------------------------------ swing damper


@_k
def damper_swing(p, x, rqdd, th, thd):
    """The damper's ``theta`` (the angles less the lean ``-x_d_dd / g`` the reference
    acceleration explains, when ``p[6]`` (lean) is set) and its rate ``theta_dot``."""
    lean = p[6] != 0.0
    for a in range(2):
        ang = x[2 + a]
        if lean:
            ang = ang + rqdd[a] / G0
        th[a] = ang
        thd[a] = x[7 + a]


@_k
def damper_gain(zeta, R, R_dot, r_min, c):
    """The damper's rate gain ``c = max(2 zeta sqrt(g R) - 2 R_dot, 0)`` [m/s per rad] at
    ``R`` floored at ``r_min``, for the two axes (``zeta[0:2]``)."""
    R = max(R, r_min)
    for a in range(2):
        c[a] = max(2.0 * zeta[a] * math.sqrt(G0 * R) - 2.0 * R_dot, 0.0)


#: The coordinates the damper's entry acts on (x_w, y_w, R).
ENTRY_AXES = (0, 1, 4)
#: Length of the swing damper's kernel state: the shift delta (2), then the entry's
#: sample count, started flag, initial mismatch e0 (3) and its rate v0 (3), then the lean
#: estimate (2).
DAMPER_STATE = 12


@_k
def entry_profile(tau):
    """The entry's two shape functions at ``tau`` = t / T in [0, 1] and their first and
    second derivatives in tau: ``S = 10 tau^3 - 15 tau^4 + 6 tau^5`` (0 -> 1, first and
    second derivatives 0 at both ends) and ``Q = tau (1 - tau)^3 (1 + 3 tau)`` (0 at both
    ends, ``Q'(0) = 1``, ``Q''(0) = 0``, ``Q'(1) = Q''(1) = 0``). Returns ``(S, S', S'',
    Q, Q', Q'')``; past ``tau = 1`` it returns ``(1, 0, 0, 0, 0, 0)``."""
    if tau >= 1.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0, 0.0
    t2 = tau * tau
    S = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2)
    S1 = 30.0 * t2 * (1.0 - tau) * (1.0 - tau)
    S2 = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    m = 1.0 - tau
    Q = tau * m * m * m * (1.0 + 3.0 * tau)
    # expanded: Q = tau - 6 tau^3 + 8 tau^4 - 3 tau^5
    Q1 = 1.0 - 18.0 * t2 + 32.0 * t2 * tau - 15.0 * t2 * t2
    Q2 = -36.0 * tau + 96.0 * t2 - 60.0 * t2 * tau
    return S, S1, S2, Q, Q1, Q2


@_k
def damper_shift_law(p, s, x, rq, rqd, rqdd, q, qd, qdd, log):
    """The swing damper's reference shift: the shifted reference sample goes to ``q``,
    ``qd``, ``qdd`` and the state ``s`` (:data:`DAMPER_STATE` floats: the shift
    ``delta(2)``, then the entry's state) advances one sample. ``p = [zeta(2), kp(2),
    kd(2), lean, t_return, max_shift, ts, fixed, p_gain(2), d_gain(2), entry_time,
    lean_gain]`` (``entry_time`` 0: no entry; ``lean_gain = 1 - exp(-ts / T_l)`` of the
    lean estimate, 0: none, the estimate stays 0); ``log = [shift_x, shift_y, theta_a, theta_b, c_a, c_b,
    entry_x, entry_y, entry_R]``. The entry (see :class:`~cranectl.control.SwingDamper`)
    is added to the reference first, so the lean is that of the reference the loop
    tracks."""
    for j in range(5):
        q[j] = rq[j]
        qd[j] = rqd[j]
        qdd[j] = rqdd[j]
    T = p[15]
    for k in range(3):
        log[6 + k] = 0.0
    if T > 0.0:
        if s[3] == 0.0:  # the first sample: the crane's mismatch with the reference
            for k in range(3):
                i = ENTRY_AXES[k]
                s[4 + k] = x[i] - rq[i]
                s[7 + k] = x[5 + i] - rqd[i]
            s[3] = 1.0
        S, S1, S2, Q, Q1, Q2 = entry_profile(s[2] * p[9] / T)
        for k in range(3):
            i = ENTRY_AXES[k]
            e0 = s[4 + k]
            v0 = s[7 + k]
            q[i] += e0 * (1.0 - S) + v0 * T * Q
            qd[i] += -e0 * S1 / T + v0 * Q1
            qdd[i] += -e0 * S2 / (T * T) + v0 * Q2 / T
            log[6 + k] = q[i] - rq[i]
        s[2] += 1.0
    th = np.empty(2)
    thd = np.empty(2)
    c = np.empty(2)
    damper_swing(p, x, qdd, th, thd)
    gl = p[16]
    if gl != 0.0:  # the slow lean (a steady wind's) is not swing: damp about it
        for a in range(2):
            s[10 + a] += gl * (th[a] - s[10 + a])
            th[a] -= s[10 + a]
    damper_gain(p, x[4], x[9], R_MIN, c)
    rate = np.empty(2)
    for a in range(2):
        rate[a] = c[a] * th[a] - s[a] / p[7]
        q[a] += s[a]
        qd[a] += rate[a]
        qdd[a] += c[a] * thd[a]
    log[0] = s[0]
    log[1] = s[1]
    log[2] = th[0]
    log[3] = th[1]
    log[4] = c[0]
    log[5] = c[1]
    m = p[8]
    for a in range(2):
        s[a] = min(max(s[a] + rate[a] * p[9], -m), m)


@_k
def damper_force_law(p, x, rqdd, f, log):
    """The swing damper as the additive force of (4.7), ``f = [A_2, B_2, 0]`` (``p`` as
    in :func:`damper_shift_law`); ``log = [A2, B2, theta_a, theta_b]``."""
    th = np.empty(2)
    thd = np.empty(2)
    damper_swing(p, x, rqdd, th, thd)
    P = np.empty(2)
    D = np.empty(2)
    if p[10] != 0.0:
        P[0], P[1], D[0], D[1] = p[11], p[12], p[13], p[14]
    else:
        c = np.empty(2)
        damper_gain(p, x[4], x[9], R_MIN, c)
        w2 = G0 / max(x[4], R_MIN)
        for a in range(2):
            P[a] = p[4 + a] * c[a]
            D[a] = -p[2 + a] * c[a] / w2
    for a in range(2):
        f[a] = P[a] * th[a] + D[a] * thd[a]
    f[2] = 0.0
    log[0] = f[0]
    log[1] = f[1]
    log[2] = th[0]
    log[3] = th[1]


# ------------------------------------------------------------------ campaign baselines


#: Entries of :func:`smc_law`'s parameters: the gains of ``smc.SMC_GAINS`` in that order,
#: then m_x, m_y, M_c, fv(3), fc(3), g, margin, R_min.
SMC_PARAMS = ("c1", "c2", "a", "kappa", "eta", "phi", "c_R", "kappa_R", "eta_R", "phi_R")


@_k
def smc_law(p, x, rq, rqd, rqdd, u, log):
    """Hierarchical sliding-mode control (see :mod:`cranectl.control.smc` for the law and
    its source). ``p = [c1, c2, a, kappa, eta, phi, c_R, kappa_R, eta_R, phi_R, m_x, m_y,
    M_c, fv(3), fc(3), g, margin, R_min]``; ``log = [s1_x, s1_y, s2_x, s2_y, S_x, S_y,
    s_R]``."""
    c1, c2, A, kappa, eta0, phi = p[0], p[1], p[2], p[3], p[4], p[5]
    c_R, kappa_R, eta_R, phi_R = p[6], p[7], p[8], p[9]
    M_c, g, margin = p[12], p[19], p[20]
    R = max(x[4], p[21])
    for a in range(2):
        m = p[10 + a]
        e1 = x[a] - rq[a]
        e2 = x[5 + a] - rqd[a]
        th = x[2 + a]
        thd = x[7 + a]
        v = x[5 + a]
        s1 = c1 * e1 + e2
        s2 = c2 * th + thd
        S = A * s1 + s2
        drift = (-p[13 + a] * v + M_c * g * th) / m  # x'' without u
        f1 = drift - rqdd[a]
        b1 = 1.0 / m
        f2 = -(drift + g * th) / R
        b2 = -1.0 / (m * R)
        u_eq1 = -(c1 * e2 + f1) / b1
        u_eq2 = -(c2 * thd + f2) / b2
        den = A * b1 + b2
        eta = eta0 + margin * abs(den) * p[16 + a]
        reach = kappa * S + eta * math.tanh(S / phi)
        u[a] = (A * b1 * u_eq1 + b2 * u_eq2 - reach) / den
        log[a] = s1
        log[2 + a] = s2
        log[4 + a] = S
    # the line: M_c R'' = F_R + M_c g - fv_R R'
    eR = x[4] - rq[4]
    eRd = x[9] - rqd[4]
    sR = c_R * eR + eRd
    etaR = eta_R + margin * p[18] / M_c
    reachR = kappa_R * sR + etaR * math.tanh(sR / phi_R)
    u[2] = M_c * (rqdd[4] - c_R * eRd - reachR) - M_c * g + p[15] * x[9]
    log[6] = sR


@_k
def feedforward_law(p, rqd, rqdd, u, log):
    """The drive's nominal feedforward added to ``u`` on (x_w, y_w, R): ``m a_d + f_v v_d
    + f_c tanh(v_d / v_eps)``, less the payload's weight on the line. ``p = [mass(3),
    fv(3), fc(3), v_eps, weight]``; ``log = [ff_x, ff_y, ff_R]``."""
    for a in range(3):
        i = 4 if a == 2 else a
        v = rqd[i]
        ff = p[a] * rqdd[i] + p[3 + a] * v + p[6 + a] * math.tanh(v / p[9])
        if a == 2:
            ff -= p[10]
        u[a] = u[a] + ff
        log[a] = ff


@_k
def _interp(H, k, w, j):
    return (1 - w) * H[k, j] + w * H[k + 1, j]


@_k
def shaper_law(p, s, TH, QH, QDH, QDDH, n, t, R, rq, rqd, rqdd, q, qd, qdd, log):
    """An input shaper on the horizontal reference, re-tuned to ``omega = sqrt(g / R)``
    at the measured line length (see :mod:`cranectl.control.shaping`).

    ``p = [kind (0 ZV, 1 ZVD, 2 EI), V, g, R_min, ts]``. The reference history is rows
    ``j0 .. n - 1`` of ``TH`` (times) and ``QH``, ``QDH``, ``QDDH`` (positions, velocities,
    accelerations, 5 each), the current sample ``(t, rq, rqd, rqdd)`` its last row;
    ``s = [j0]``: rows before it are forgotten (advanced here: what no delay can reach
    any more, keeping two of the longest delays and at least two rows). The shaped
    sample goes to ``q``, ``qd``, ``qdd``; ``log = [omega, x_shaped, y_shaped]``. A
    delayed sample is interpolated linearly between rows; before the first row it is
    the first row."""
    kind = int(p[0])
    V = p[1]
    ts = p[4]
    w_ = math.sqrt(p[2] / max(R, p[3]))
    half = math.pi / w_
    if kind == 0:
        nA = 2
        A0, A1, A2 = 0.5, 0.5, 0.0
        tau_last = half
    else:
        nA = 3
        if kind == 1:
            A0, A1, A2 = 0.25, 0.5, 0.25
        else:
            A0, A1, A2 = (1 + V) / 4, (1 - V) / 2, (1 + V) / 4
        tau_last = 2 * half
    horizon = 2.0 * tau_last + 2 * ts
    j0 = int(s[0])
    while j0 < n - 2 and TH[j0] < t - horizon:
        j0 += 1
    s[0] = j0
    for j in range(5):
        q[j] = rq[j]
        qd[j] = rqd[j]
        qdd[j] = rqdd[j]
    if n - j0 >= 2:
        acc = np.zeros(6)
        for m in range(nA):
            if m == 0:
                a, d = A0, 0.0
            elif m == 1:
                a, d = A1, half
            else:
                a, d = A2, 2 * half
            td = t - d
            if td <= TH[j0]:
                k, w = j0, 0.0
                first = True
            else:
                first = False
                k = j0 + min(int((td - TH[j0]) / ts), n - j0 - 2)
                while k > j0 and TH[k] > td:
                    k -= 1
                while k < n - 2 and TH[k + 1] < td:
                    k += 1
                w = (td - TH[k]) / (TH[k + 1] - TH[k])
            for j in range(2):
                if first:
                    vq, vqd, vqdd = QH[j0, j], QDH[j0, j], QDDH[j0, j]
                else:
                    vq = _interp(QH, k, w, j)
                    vqd = _interp(QDH, k, w, j)
                    vqdd = _interp(QDDH, k, w, j)
                acc[j] += a * vq
                acc[2 + j] += a * vqd
                acc[4 + j] += a * vqdd
        for j in range(2):
            q[j] = acc[j]
            qd[j] = acc[2 + j]
            qdd[j] = acc[4 + j]
    log[0] = w_
    log[1] = q[0]
    log[2] = q[1]
