"""Numeric kernels of the crane model: friction, state derivative and the fixed-step RK4
with a held input.

Written once, as module-level functions over flat arrays (``p = [M_s, M_w, M_c, g]``,
``fr`` = the friction vector, states and forces as float arrays), and bound twice:

- ``KERNELS``: compiled with Numba (``cache=True``: compiled once per install into
  Numba's on-disk cache, loaded by later processes), or the plain-Python functions when
  Numba is off (``CRANECTL_NO_NUMBA``) or missing;
- ``PY_KERNELS``: always the plain-Python functions, calling each other uncompiled, so
  the two paths can be checked against each other.

A kernel calls the others by their global names; :func:`_python_twin` gives each a
twin whose globals bind those names to the plain-Python twins.
"""

from __future__ import annotations

import math
from types import FunctionType, SimpleNamespace

import numpy as np

from .._compile import njit
from . import _generated as gen

_jit = njit(cache=True)
#: The integrator's hot path is inlined into its callers (Numba IR inlining): a call
#: between compiled functions passes every array as a reference-counted structure.
_jit_inline = njit(cache=True, inline="always")
_PY: dict[str, FunctionType] = {}
_PY_GLOBALS: dict = {}  # filled at the end of the module


def _python_twin(f):
    return FunctionType(f.__code__, _PY_GLOBALS, f.__name__, f.__defaults__, f.__closure__)


def kernel(f, inline=False):
    """Register ``f`` as a kernel: its compiled form (or ``f`` without Numba) is bound
    to its name in this module, its plain-Python twin goes to ``PY_KERNELS``."""
    _PY[f.__name__] = _python_twin(f)
    if _jit is None:
        return _PY[f.__name__]
    return _jit_inline(f) if inline else _jit(f)


def hot_kernel(f):
    """A :func:`kernel` inlined into its compiled callers."""
    return kernel(f, inline=True)


def _generated(f, inline=False):
    _PY[f.__name__] = f
    if _jit is None:
        return f
    return _jit_inline(f) if inline else _jit(f)


mass_matrix_into = _generated(gen.mass_matrix_into)
mass_bias_into = _generated(gen.mass_bias_into, inline=True)
bias_into = _generated(gen.bias_into)
coriolis_matrix_into = _generated(gen.coriolis_matrix_into)
gravity_into = _generated(gen.gravity_into)
energy_into = _generated(gen.energy_into)
payload_into = _generated(gen.payload_into)
payload_jacobian_into = _generated(gen.payload_jacobian_into)


@hot_kernel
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


@kernel
def solve_spd_into(A, b, out):
    """Solve A x = b for a symmetric positive definite 5x5 A by Cholesky."""
    return solve_spd_ws(A, b, out, np.zeros((5, 5)))


@kernel
def solve_spd_ws(A, b, out, L):
    """:func:`solve_spd_into` with the Cholesky factor's storage ``L`` (5 x 5) given."""
    n = 5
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


if not {(2, 3), (2, 4), (3, 4)} <= set(gen.MASS_ZEROS):  # pragma: no cover
    raise ImportError("the generated mass matrix lost the diagonal (alpha, beta, R) block "
                      "that solve_mass_into relies on; regenerate and revise the solve")


@hot_kernel
def solve_mass_into(M, b, out):
    """Solve M x = b for the crane's mass matrix by its block structure.

    With the coordinates split as a = (x_w, y_w) and d = (alpha, beta, R),
    M = [[A, B], [B^T, D]] where D is diagonal (``_generated.MASS_ZEROS``, derived
    symbolically in ``tools/derive_model.py``). Eliminating d,

        S = A - B D^-1 B^T (2 x 2, SPD as M is),   S x_a = b_a - B D^-1 b_d,
        x_d = D^-1 (b_d - B^T x_a),

    which is about 40 flops and three divisions, against a general Cholesky's square
    roots and triangular solves."""
    d2 = 1.0 / M[2, 2]
    d3 = 1.0 / M[3, 3]
    d4 = 1.0 / M[4, 4]
    g02 = M[0, 2] * d2
    g03 = M[0, 3] * d3
    g04 = M[0, 4] * d4
    g12 = M[1, 2] * d2
    g13 = M[1, 3] * d3
    g14 = M[1, 4] * d4
    s00 = M[0, 0] - M[0, 2] * g02 - M[0, 3] * g03 - M[0, 4] * g04
    s01 = M[0, 1] - M[1, 2] * g02 - M[1, 3] * g03 - M[1, 4] * g04
    s11 = M[1, 1] - M[1, 2] * g12 - M[1, 3] * g13 - M[1, 4] * g14
    r0 = b[0] - g02 * b[2] - g03 * b[3] - g04 * b[4]
    r1 = b[1] - g12 * b[2] - g13 * b[3] - g14 * b[4]
    det = s00 * s11 - s01 * s01
    x0 = (s11 * r0 - s01 * r1) / det
    x1 = (s00 * r1 - s01 * r0) / det
    out[0] = x0
    out[1] = x1
    out[2] = (b[2] - M[0, 2] * x0 - M[1, 2] * x1) * d2
    out[3] = (b[3] - M[0, 3] * x0 - M[1, 3] * x1) * d3
    out[4] = (b[4] - M[0, 4] * x0 - M[1, 4] * x1) * d4
    return out


@kernel
def payload_force_into(q, fp, out):
    """Generalised force J(q)^T fp (5) of a world force fp (3) [N] on the payload."""
    return payload_force_ws(q, fp, out, np.empty((3, 5)))


@kernel
def payload_force_ws(q, fp, out, J):
    """:func:`payload_force_into` with the Jacobian's storage ``J`` (3 x 5) given."""
    payload_jacobian_into(q, J)
    for j in range(5):
        out[j] = J[0, j] * fp[0] + J[1, j] * fp[1] + J[2, j] * fp[2]
    return out


@kernel
def deriv_ext_into(x, u, fp, p, fr, out):
    """x_dot for state x (10), actuator forces u = [F_x, F_y, F_R] (3) and a world force
    fp (3) on the payload (skipped when zero)."""
    return deriv_ws(x, u, fp, p, fr, out, np.empty((5, 5)), np.empty(5), np.empty(5),
                    np.empty(5), np.empty(5), np.empty((3, 5)))


@hot_kernel
def deriv_ws(x, u, fp, p, fr, out, M, h, F, rhs, Q, J):
    """:func:`deriv_ext_into` with its storage given (no allocation): M (5 x 5), h, F,
    rhs, Q (5 each), J (3 x 5)."""
    mass_bias_into(x, p, M, h)
    friction_into(x[5:], fr, F)
    rhs[0] = u[0] - h[0] - F[0]
    rhs[1] = u[1] - h[1] - F[1]
    rhs[2] = -h[2]
    rhs[3] = -h[3]
    rhs[4] = u[2] - h[4] - F[4]
    if fp[0] != 0.0 or fp[1] != 0.0 or fp[2] != 0.0:
        payload_force_ws(x[:5], fp, Q, J)
        for i in range(5):
            rhs[i] += Q[i]
    for i in range(5):
        out[i] = x[5 + i]
    solve_mass_into(M, rhs, out[5:])
    return out


@kernel
def deriv_into(x, u, p, fr, out):
    """x_dot for state x (10) and actuator forces u = [F_x, F_y, F_R] (3)."""
    return deriv_ext_into(x, u, np.zeros(3), p, fr, out)


@kernel
def rk4_ext_into(x, u, fp, p, fr, h, n, y):
    """Advance x by n RK4 steps of size h with u and the payload force fp held
    (zero-order hold); the result goes to y (which may be x)."""
    return rk4_ws(x, u, fp, p, fr, h, n, y, np.empty((7, 10)), np.empty((5, 5)),
                  np.empty((3, 5)))


@kernel
def rk4_ws(x, u, fp, p, fr, h, n, y, K, M, J):
    """:func:`rk4_ext_into` with its storage given (no allocation): K (7 x 10), M (5 x 5),
    J (3 x 5); what a loop calling it every sample preallocates once."""
    for i in range(10):
        y[i] = x[i]
    k1 = K[0]
    k2 = K[1]
    k3 = K[2]
    k4 = K[3]
    tmp = K[4]
    hb = K[5, :5]
    F = K[5, 5:]
    rhs = K[6, :5]
    Q = K[6, 5:]
    for _ in range(n):
        deriv_ws(y, u, fp, p, fr, k1, M, hb, F, rhs, Q, J)
        for i in range(10):
            tmp[i] = y[i] + 0.5 * h * k1[i]
        deriv_ws(tmp, u, fp, p, fr, k2, M, hb, F, rhs, Q, J)
        for i in range(10):
            tmp[i] = y[i] + 0.5 * h * k2[i]
        deriv_ws(tmp, u, fp, p, fr, k3, M, hb, F, rhs, Q, J)
        for i in range(10):
            tmp[i] = y[i] + h * k3[i]
        deriv_ws(tmp, u, fp, p, fr, k4, M, hb, F, rhs, Q, J)
        for i in range(10):
            y[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return y


@kernel
def rk4_hold(x, u, p, fr, h, n):
    """Advance x by n RK4 steps of size h with u held (zero-order hold)."""
    y = np.empty(10)
    return rk4_ext_into(x, u, np.zeros(3), p, fr, h, n, y)


_NAMES = ("mass_matrix_into", "mass_bias_into", "solve_mass_into", "bias_into", "coriolis_matrix_into", "gravity_into",
          "energy_into", "payload_into", "payload_jacobian_into", "friction_into",
          "solve_spd_into", "solve_spd_ws", "payload_force_into", "payload_force_ws",
          "deriv_ext_into", "deriv_ws", "deriv_into",
          "rk4_ext_into", "rk4_ws", "rk4_hold")

_PY_GLOBALS.update({k: v for k, v in globals().items() if not k.startswith("__")})
_PY_GLOBALS.update(_PY)

#: The plain-Python kernels (each calls the plain-Python others).
PY_KERNELS = SimpleNamespace(**{k: _PY[k] for k in _NAMES})
#: The kernels the package uses: compiled when Numba is available.
KERNELS = SimpleNamespace(**{k: globals()[k] for k in _NAMES})
COMPILED = _jit is not None
