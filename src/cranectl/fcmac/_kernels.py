"""Compiled single-sample forward pass and learning step of the fuzzy CMAC.

The same arithmetic as :func:`cranectl.fcmac._fcmac._layers` and ``_update`` (the NumPy
reference, which stays the definition), written as loops for Numba: the control loop
evaluates three small networks every sample, where NumPy's per-call overhead dominates.
``tests/fcmac/test_fcmac_kernels.py`` checks the two agree to round-off. Without Numba
(or with ``CRANECTL_NO_NUMBA`` set) ``KERNELS`` is None and the NumPy path is used.
"""

from __future__ import annotations

import math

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
