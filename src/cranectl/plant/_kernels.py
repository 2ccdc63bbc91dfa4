"""Numeric kernels of the crane model: friction, state derivative and the fixed-step RK4
with a held input. Written once in plain Python over the generated code; compiled with
Numba when it is installed (``KERNELS``), and available uncompiled (``PY_KERNELS``) so
that the two paths can be checked against each other.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from .._compile import njit
from . import _generated as gen


def _make(jit):
    mass_matrix_into = jit(gen.mass_matrix_into)
    bias_into = jit(gen.bias_into)

    def friction_into(qd, fr, out):
        """Friction forces on (x_w, y_w, R) as a 5-vector; fr = [fc_x, fc_y, fc_R,
        fv_x, fv_y, fv_R, v_eps]. Coulomb's sign is smoothed by tanh(v / v_eps)."""
        eps = fr[6]
        out[0] = fr[0] * math.tanh(qd[0] / eps) + fr[3] * qd[0]
        out[1] = fr[1] * math.tanh(qd[1] / eps) + fr[4] * qd[1]
        out[2] = 0.0
        out[3] = 0.0
        out[4] = fr[2] * math.tanh(qd[4] / eps) + fr[5] * qd[4]
        return out

    friction_into = jit(friction_into)

    def solve_spd_into(A, b, out):
        """Solve A x = b for a symmetric positive definite 5x5 A by Cholesky."""
        n = 5
        L = np.zeros((n, n))
        for j in range(n):
            s = A[j, j]
            for k in range(j):
                s -= L[j, k] * L[j, k]
            L[j, j] = math.sqrt(s)
            for i in range(j + 1, n):
                s = A[i, j]
                for k in range(j):
                    s -= L[i, k] * L[j, k]
                L[i, j] = s / L[j, j]
        for i in range(n):
            s = b[i]
            for k in range(i):
                s -= L[i, k] * out[k]
            out[i] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = out[i]
            for k in range(i + 1, n):
                s -= L[k, i] * out[k]
            out[i] = s / L[i, i]
        return out

    solve_spd_into = jit(solve_spd_into)

    def deriv_into(x, u, p, fr, out):
        """x_dot for state x (10), actuator forces u = [F_x, F_y, F_R] (3)."""
        q = x[:5]
        qd = x[5:]
        M = np.empty((5, 5))
        mass_matrix_into(q, p, M)
        h = np.empty(5)
        bias_into(q, qd, p, h)
        F = np.empty(5)
        friction_into(qd, fr, F)
        rhs = np.empty(5)
        rhs[0] = u[0] - h[0] - F[0]
        rhs[1] = u[1] - h[1] - F[1]
        rhs[2] = -h[2]
        rhs[3] = -h[3]
        rhs[4] = u[2] - h[4] - F[4]
        for i in range(5):
            out[i] = qd[i]
        solve_spd_into(M, rhs, out[5:])
        return out

    deriv_into = jit(deriv_into)

    def rk4_hold(x, u, p, fr, h, n):
        """Advance x by n RK4 steps of size h with u held (zero-order hold)."""
        y = x.copy()
        k1 = np.empty(10)
        k2 = np.empty(10)
        k3 = np.empty(10)
        k4 = np.empty(10)
        tmp = np.empty(10)
        for _ in range(n):
            deriv_into(y, u, p, fr, k1)
            for i in range(10):
                tmp[i] = y[i] + 0.5 * h * k1[i]
            deriv_into(tmp, u, p, fr, k2)
            for i in range(10):
                tmp[i] = y[i] + 0.5 * h * k2[i]
            deriv_into(tmp, u, p, fr, k3)
            for i in range(10):
                tmp[i] = y[i] + h * k3[i]
            deriv_into(tmp, u, p, fr, k4)
            for i in range(10):
                y[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        return y

    rk4_hold = jit(rk4_hold)

    return SimpleNamespace(
        mass_matrix_into=mass_matrix_into,
        bias_into=bias_into,
        coriolis_matrix_into=jit(gen.coriolis_matrix_into),
        gravity_into=jit(gen.gravity_into),
        energy_into=jit(gen.energy_into),
        payload_into=jit(gen.payload_into),
        friction_into=friction_into,
        solve_spd_into=solve_spd_into,
        deriv_into=deriv_into,
        rk4_hold=rk4_hold,
    )


PY_KERNELS = _make(lambda f: f)


# No on-disk cache: these closures capture compiled functions, whose cache key changes in
# every process, so caching would only grow the cache folder.
_jit = njit(cache=False)
_NB = _make(_jit) if _jit is not None else None
#: The kernels the package uses: compiled when Numba is available.
KERNELS = _NB if _NB is not None else PY_KERNELS
COMPILED = _NB is not None
