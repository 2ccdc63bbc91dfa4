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


def _forward(W, c, sigma, s, y, phi):
    """y = W phi at scaled input s; returns False if every squared distance overflowed
    (the caller then takes the guarded NumPy path)."""
    L, n = c.shape
    m = -math.inf
    for i in range(L):
        acc = 0.0
        for j in range(n):
            d = (s[j] - c[i, j]) / sigma[i, j]
            acc += d * d
        phi[i] = -acc
        if phi[i] > m:
            m = phi[i]
    if not math.isfinite(m):
        return False
    tot = 0.0
    for i in range(L):
        phi[i] = math.exp(phi[i] - m)
        tot += phi[i]
    inv = 1.0 / tot
    for i in range(L):
        phi[i] *= inv
    P = W.shape[0]
    for p in range(P):
        acc = 0.0
        for i in range(L):
            acc += W[p, i] * phi[i]
        y[p] = acc
    return True


def _update(W, c, sigma, inv, s, r, dt, y, phi, k_w, k_c, k_b, sigma_min, full, robust,
            sigma_mod, deadzone, w_max, W_new, c_new, sigma_new, inv_new):
    """One explicit-Euler step of the learning law (sign +), from y, phi at (W, c, sigma),
    with ``inv = 1 / sigma`` computed beforehand (by the previous step, which writes
    ``inv_new = 1 / sigma_new``: the same numbers as dividing now, one division per
    width and step instead of two). The dead zone (robust
    code 2) is decided by the caller, which keeps the parameters object itself when
    inside it."""
    P, L = W.shape
    n = c.shape[1]
    for p in range(P):
        g = dt * k_w * r[p]
        for i in range(L):
            W_new[p, i] = W[p, i] + g * phi[i]
            if robust == 1:
                W_new[p, i] -= dt * k_w * sigma_mod * W[p, i]
    if full:
        for i in range(L):
            rg = 0.0
            for p in range(P):
                rg += r[p] * (W[p, i] - y[p])
            rg *= phi[i] * 2.0 * dt
            for j in range(n):
                iv = inv[i, j]
                u = s[j] - c[i, j]
                t = u * iv * iv * rg
                c_new[i, j] = c[i, j] + k_c * t
                sg = sigma[i, j] + k_b * t * u * iv
                sg = sg if sg > sigma_min else sigma_min
                sigma_new[i, j] = sg
                inv_new[i, j] = 1.0 / sg
    else:
        c_new[:, :] = c
        sigma_new[:, :] = sigma
        inv_new[:, :] = inv
    if robust == 3:
        nw = 0.0
        for p in range(P):
            for i in range(L):
                nw += W_new[p, i] * W_new[p, i]
        nw = math.sqrt(nw)
        if nw > w_max:
            f = w_max / nw
            for p in range(P):
                for i in range(L):
                    W_new[p, i] *= f


_jit = njit(cache=True)
#: The forward pass and the learning step as the compiled controller kernels call them
#: (compiled, or the plain-Python functions without Numba).
forward_kernel = _jit(_forward) if _jit is not None else _forward
update_kernel = _jit(_update) if _jit is not None else _update
#: (forward, update) compiled, or None.
KERNELS = (forward_kernel, update_kernel) if _jit is not None else None

__all__ = ["KERNELS", "ROBUST_CODES", "forward_kernel", "update_kernel"]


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
