"""Compiled single-sample forward pass and learning step of the fuzzy CMAC.

The same arithmetic as :func:`cranectl.fcmac._fcmac._layers` and ``_update`` (the NumPy
reference, which stays the definition), written as loops for Numba: the control loop
evaluates three small networks every sample, where NumPy's per-call overhead dominates.
``tests/fcmac/test_fcmac_kernels.py`` checks the two agree to round-off. Without Numba
(or with ``CRANECTL_NO_NUMBA`` set) ``KERNELS`` is None and the NumPy path is used.
"""

from __future__ import annotations

import math

import numpy as np

from .._compile import njit

ROBUST_CODES = {"none": 0, "sigma": 1, "deadzone": 2, "projection": 3}


def _net_forward(A, o, P, L, n, s, so, y, yo, phi, fo):
    """The forward pass of one network stored flat in ``A`` from ``o``: ``W`` (P x L),
    then ``c`` and ``sigma`` (L x n each), row-major. ``y[yo:yo + P] = W phi`` at the
    scaled input ``s[so:so + n]``, the normalised firing strengths to ``phi[fo:fo + L]``.
    Returns False if every squared distance overflowed (the caller then takes the
    guarded path).

    Offsets instead of slices: a slice or a reshape in compiled code is a new array
    (a reference-counted structure), which costs more than the arithmetic of a small
    network inside a control loop."""
    co = o + P * L
    go = co + L * n
    m = -math.inf
    for i in range(L):
        acc = 0.0
        b = i * n
        for j in range(n):
            d = (s[so + j] - A[co + b + j]) / A[go + b + j]
            acc += d * d
        v = -acc
        phi[fo + i] = v
        if v > m:
            m = v
    if not math.isfinite(m):
        return False
    tot = 0.0
    for i in range(L):
        v = math.exp(phi[fo + i] - m)
        phi[fo + i] = v
        tot += v
    inv = 1.0 / tot
    for i in range(L):
        phi[fo + i] *= inv
    for p in range(P):
        acc = 0.0
        for i in range(L):
            acc += A[o + p * L + i] * phi[fo + i]
        y[yo + p] = acc
    return True


def _net_update(A, o, B, P, L, n, s, so, r, ro, dt, y, yo, phi, fo, k_w, k_c, k_b,
                sigma_min, full, robust, sigma_mod, deadzone, w_max):
    """One explicit-Euler step of the learning law (sign +) of the network stored in
    ``A`` from ``o`` (``W`` (P x L), ``c``, ``sigma``, ``1 / sigma`` (L x n each),
    row-major), from ``y``, ``phi`` of its forward pass (:func:`_net_forward`) at the
    scaled input ``s[so:]`` with the error ``r[ro:ro + P]``; the new parameters go to
    ``B`` from ``o``, in the same layout. The reciprocals are computed beforehand (by
    the previous step, which writes ``1 / sigma_new``: the same numbers as dividing
    now, one division per width and step instead of two). The dead zone (robust code
    2) is decided by the caller, which keeps the parameters themselves when inside it.

    Returns the sums of squares of the new ``c`` and ``sigma``, each summed in storage
    order (what a norm of them sums, without reading them again)."""
    co = o + P * L
    go = co + L * n
    io = go + L * n
    qc = 0.0
    qg = 0.0
    for p in range(P):
        g = dt * k_w * r[ro + p]
        for i in range(L):
            k = o + p * L + i
            v = A[k] + g * phi[fo + i]
            if robust == 1:
                v -= dt * k_w * sigma_mod * A[k]
            B[k] = v
    if full:
        for i in range(L):
            rg = 0.0
            for p in range(P):
                rg += r[ro + p] * (A[o + p * L + i] - y[yo + p])
            rg *= phi[fo + i] * 2.0 * dt
            b = i * n
            for j in range(n):
                iv = A[io + b + j]
                ci = A[co + b + j]
                u = s[so + j] - ci
                t = u * iv * iv * rg
                cn = ci + k_c * t
                B[co + b + j] = cn
                qc += cn * cn
                sg = A[go + b + j] + k_b * t * u * iv
                sg = sg if sg > sigma_min else sigma_min
                B[go + b + j] = sg
                qg += sg * sg
                B[io + b + j] = 1.0 / sg
    else:
        for k in range(co, go):
            v = A[k]
            B[k] = v
            qc += v * v
        for k in range(go, io):
            v = A[k]
            B[k] = v
            qg += v * v
        for k in range(io, io + L * n):
            B[k] = A[k]
    if robust == 3:
        nw = 0.0
        for k in range(o, co):
            nw += B[k] * B[k]
        nw = math.sqrt(nw)
        if nw > w_max:
            f = w_max / nw
            for k in range(o, co):
                B[k] *= f
    return qc, qg


def _forward(W, c, sigma, s, y, phi):
    """y = W phi at scaled input s (``W`` P x L, ``c``, ``sigma`` L x n); returns False
    if every squared distance overflowed (the caller then takes the guarded NumPy
    path). :func:`_net_forward` on the three arrays packed in one."""
    P, L = W.shape
    n = c.shape[1]
    A = np.empty(P * L + 2 * L * n)
    _pack(A, 0, W, c, sigma, sigma)
    return net_forward(A, 0, P, L, n, s, 0, y, 0, phi, 0)


def _update(W, c, sigma, inv, s, r, dt, y, phi, k_w, k_c, k_b, sigma_min, full, robust,
            sigma_mod, deadzone, w_max, W_new, c_new, sigma_new, inv_new):
    """One explicit-Euler step of the learning law (sign +), from y, phi at (W, c, sigma),
    with ``inv = 1 / sigma`` computed beforehand: :func:`_net_update` on the arrays
    packed in one; the new parameters to ``W_new``, ``c_new``, ``sigma_new``,
    ``inv_new``."""
    P, L = W.shape
    n = c.shape[1]
    A = np.empty(P * L + 3 * L * n)
    _pack(A, 1, W, c, sigma, inv)
    B = np.empty_like(A)
    net_update(A, 0, B, P, L, n, s, 0, r, 0, dt, y, 0, phi, 0, k_w, k_c, k_b, sigma_min,
               full, robust, sigma_mod, deadzone, w_max)
    k = 0
    for p in range(P):
        for i in range(L):
            W_new[p, i] = B[k]
            k += 1
    for M in (c_new, sigma_new, inv_new):
        for i in range(L):
            for j in range(n):
                M[i, j] = B[k]
                k += 1


def _pack(A, with_inv, W, c, sigma, inv):
    """W, c, sigma (and, with ``with_inv``, inv) one after the other, row-major, into A."""
    P, L = W.shape
    n = c.shape[1]
    k = 0
    for p in range(P):
        for i in range(L):
            A[k] = W[p, i]
            k += 1
    for i in range(L):
        for j in range(n):
            A[k] = c[i, j]
            A[k + L * n] = sigma[i, j]
            if with_inv:
                A[k + 2 * L * n] = inv[i, j]
            k += 1


_jit = njit(cache=True)
#: The forward pass and the learning step as the compiled controller kernels call them
#: (compiled, or the plain-Python functions without Numba).
#: The network kernels divide only by widths (positive: ``FCMACParams.check``, and the
#: learning law floors them at ``sigma_min > 0``), by the firing strengths' sum (at
#: least 1, the largest term is exp(0))
#: and by a weight norm above ``w_max``: never by zero. Numba's default error model
#: tests every divisor for zero (to raise ZeroDivisionError as Python would), a branch
#: in every inner loop; the NumPy error model leaves IEEE division as it is (same
#: quotients) and the loops without it (about 7 % of the law's sample).
_jit_ieee = njit(cache=True, error_model="numpy")
net_forward = _jit_ieee(_net_forward) if _jit_ieee is not None else _net_forward
net_update = _jit_ieee(_net_update) if _jit_ieee is not None else _net_update
_pack = _jit(_pack) if _jit is not None else _pack
forward_kernel = _jit(_forward) if _jit is not None else _forward
update_kernel = _jit(_update) if _jit is not None else _update
#: (forward, update) compiled, or None.
KERNELS = (forward_kernel, update_kernel) if _jit is not None else None

__all__ = ["KERNELS", "ROBUST_CODES", "forward_kernel", "net_forward", "net_update",
           "update_kernel"]


# ---------------------------------------------------------------------- Albus CMAC

_GOLD = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_ONE_MINUS = float(np.nextafter(1.0, 0.0))


def _albus_active(s, m, l, memsize, idx):
    """Weight indices of the ``l`` cells the scaled input ``s`` activates (one per
    tiling; see :mod:`cranectl.fcmac._albus`): ``s`` clipped to ``[0, 1)``, tiling ``q``
    shifted by ``q / l`` of a cell, the linear address ``q (m+1)^n + sum_j k_j (m+1)^j``
    (``memsize`` 0), or with ``memsize`` that address modulo 2^64 through the SplitMix64
    finaliser, modulo ``memsize``."""
    n = s.size
    m1 = m + 1
    if memsize == 0:
        top = 1
        for _ in range(n):
            top *= m1
        for q in range(l):
            off = q / l
            a = q * top
            stride = 1
            for j in range(n):
                v = min(max(s[j], 0.0), _ONE_MINUS)
                k = min(int(m * v + off), m)
                a += k * stride
                stride *= m1
            idx[q] = a
    else:
        radix = np.uint64(m1)  # unsigned arithmetic, wrapping (separate names: Numba
        utop = np.uint64(1)  # would unify a signed and an unsigned variable to float)
        for _ in range(n):
            utop = utop * radix
        for q in range(l):
            off = q / l
            z = np.uint64(q) * utop
            ustride = np.uint64(1)
            for j in range(n):
                v = min(max(s[j], 0.0), _ONE_MINUS)
                kk = min(int(m * v + off), m)
                z = z + np.uint64(kk) * ustride
                ustride = ustride * radix
            z = z * _GOLD + _GOLD
            z = (z ^ (z >> np.uint64(30))) * _M1
            z = (z ^ (z >> np.uint64(27))) * _M2
            z = z ^ (z >> np.uint64(31))
            idx[q] = np.int64(z % np.uint64(memsize))


#: Most tilings the compiled Albus output takes: numpy's pairwise sum is one block up to
#: 128 terms and recursive beyond (a recursive kernel does not load from Numba's cache).
ALBUS_MAX_TILINGS = 128


def _pairwise_sum(a, lo, n):
    """numpy's pairwise summation of ``a[lo:lo + n]``, ``n <= 128`` (what ``ndarray.sum``
    computes for a contiguous row of that length), so that the compiled output equals
    the NumPy one bit for bit."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


def _albus_forward(W, idx, g, y):
    """``y = W phi``: per output the mean of the active weights (``g``: scratch of
    ``len(idx)``), summed as NumPy sums ``W[:, idx]`` along its rows: pairwise for one
    output, in order for several (bit for bit the NumPy form this replaces)."""
    l = idx.size
    P = W.shape[0]
    for p in range(P):
        for q in range(l):
            g[q] = W[p, idx[q]]
        if P == 1:
            acc = _pairwise_sum(g, 0, l)
        else:
            acc = 0.0
            for q in range(l):
                acc += g[q]
        y[p] = acc * (1.0 / l)


def _albus_learn(W, idx, r, dt, k_w):
    """``W <- W + dt k_w r phi^T`` on the active cells (repeats accumulate)."""
    l = idx.size
    f = dt * k_w / l
    for p in range(W.shape[0]):
        step = f * r[p]
        for q in range(l):
            W[p, idx[q]] += step


if _jit is not None:
    albus_active = _jit(_albus_active)
    pairwise_sum = _jit(_pairwise_sum)
    _pairwise_sum = pairwise_sum
    albus_forward = _jit(_albus_forward)
    albus_learn = _jit(_albus_learn)
else:
    albus_active, pairwise_sum = _albus_active, _pairwise_sum
    albus_forward, albus_learn = _albus_forward, _albus_learn
