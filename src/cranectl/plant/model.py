"""The 5-DOF overhead-crane model, eq. (4.1):

    M(q) q_ddot + C(q, q_dot) q_dot + G(q) + F(q_dot) = tau,   tau = [F_x, F_y, 0, 0, F_R]

M, C (Christoffel form) and G come from the symbolic Lagrangian derivation in
``tools/derive_model.py`` (generated code in ``_generated.py``); F is the rig's
Coulomb-plus-viscous friction on the three actuated axes.
"""

from __future__ import annotations

import numpy as np

from .._layout import NX
from ._kernels import KERNELS
from ._params import CraneParams, preset


def _c(a) -> np.ndarray:
    """``a`` as a C-contiguous, writable float64 array (a copy only when it is not one):
    the kernels are compiled for that one array type, and a view of another layout, or a
    read-only one, would compile each of them again."""
    return np.require(a, dtype=np.float64, requirements=("C", "W"))


def _u3(tau) -> np.ndarray:
    tau = _c(tau)
    if tau.shape == (3,):
        return tau
    if tau.shape == (5,):
        if tau[2] != 0 or tau[3] != 0:
            raise ValueError(f"the swing angles are not actuated: tau[2:4] must be 0, got {tau[2:4]!r}")
        return tau[[0, 1, 4]]
    raise ValueError(f"forces must have shape (3,) [F_x, F_y, F_R] or (5,), got {tau.shape}")


def _f3(f) -> np.ndarray:
    if f is None:
        return np.zeros(3)
    f = _c(f)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise ValueError(f"a payload force must be three finite numbers [N, X, Y, Z], got {f!r}")
    return f


class CraneModel:
    """The crane's dynamics for one parameter set. All methods are pure functions of
    their arguments; the object only holds the parameters and their array forms."""

    def __init__(self, params: CraneParams | str = "chapter", kernels=None):
        self.params = preset(params) if isinstance(params, str) else params
        if not isinstance(self.params, CraneParams):
            raise TypeError(f"CraneModel takes a preset name or CraneParams, got {params!r}")
        self._p = self.params.vector
        self._fr = self.params.friction_vector
        self._k = kernels if kernels is not None else KERNELS

    def mass_matrix(self, q) -> np.ndarray:
        return self._k.mass_matrix_into(_c(q), self._p, np.empty((5, 5)))

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        return self._k.coriolis_matrix_into(
            _c(q), _c(qd), self._p, np.empty((5, 5))
        )

    def gravity(self, q) -> np.ndarray:
        return self._k.gravity_into(_c(q), self._p, np.empty(5))

    def friction(self, qd) -> np.ndarray:
        """Friction forces F(q_dot) (5-vector, zero on the angles) [N]."""
        return self._k.friction_into(_c(qd), self._fr, np.empty(5))

    def energy(self, x) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of state x; potential is zero at the
        suspension point's height."""
        x = _c(x)
        e = self._k.energy_into(x[:5], x[5:], self._p, np.empty(2))
        return float(e[0]), float(e[1])

    def total_energy(self, x) -> float:
        return sum(self.energy(x))

    def payload(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Payload position and velocity in the world frame [m, m/s] (Z up)."""
        x = _c(x)
        o = self._k.payload_into(x[:5], x[5:], np.empty(6))
        return o[:3].copy(), o[3:].copy()

    def payload_jacobian(self, q) -> np.ndarray:
        """J(q) = d(payload position)/dq (3 x 5); a world force F on the payload acts on
        the coordinates as the generalised force J^T F."""
        return self._k.payload_jacobian_into(_c(q), np.empty((3, 5)))

    def derivative(self, t: float, x, tau, payload_force=None) -> np.ndarray:
        """State derivative f(t, x, tau); tau is [F_x, F_y, F_R] or the 5-vector;
        ``payload_force`` an optional world force [N, X, Y, Z] on the payload."""
        x = _c(x)
        if x.shape != (NX,):
            raise ValueError(f"state must have shape ({NX},), got {x.shape}")
        return self._k.deriv_ext_into(x, _u3(tau), _f3(payload_force), self._p, self._fr,
                                      np.empty(NX))

    __call__ = derivative

    def step(self, x, u, h: float, n: int = 1, payload_force=None) -> np.ndarray:
        """Advance by n fixed RK4 steps of size h with u = [F_x, F_y, F_R] (and the
        payload force, if given) held."""
        if payload_force is None:
            return self._k.rk4_hold(_c(x), _u3(u), self._p, self._fr,
                                    float(h), int(n))
        return self._k.rk4_ext_into(_c(x), _u3(u), _f3(payload_force), self._p,
                                    self._fr, float(h), int(n), np.empty(NX))

    def linearize(self, x0, u0, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of x_dot = f(x, u) about (x0, u0) by central differences. Coulomb
        friction's smoothed sign is included as it is (steep at zero speed); pass a model
        without it (``params.replace(friction=...)``) for the linear viscous plant."""
        x0 = np.asarray(x0, float)
        u0 = np.asarray(u0, float)
        A = np.empty((NX, NX))
        B = np.empty((NX, 3))
        for i in range(NX):
            d = np.zeros(NX)
            d[i] = eps
            A[:, i] = (self.derivative(0.0, x0 + d, u0) - self.derivative(0.0, x0 - d, u0)) / (2 * eps)
        for i in range(3):
            d = np.zeros(3)
            d[i] = eps
            B[:, i] = (self.derivative(0.0, x0, u0 + d) - self.derivative(0.0, x0, u0 - d)) / (2 * eps)
        return A, B

    def hanging_force(self) -> np.ndarray:
        """Forces that hold the payload at rest: [0, 0, -M_c g]."""
        return np.array([0.0, 0.0, -self.params.M_c * self.params.g])
