"""Linear-quadratic state feedback with integral action: the model-based baseline a
control engineer would try before an adaptive compensator.

The design takes a linear model (A, B) handed to it (from
:meth:`cranectl.plant.CraneModel.linearize` on the experiment side: this module, like
every controller, does not import the plant), augments it with the integrals of the
position errors of (x_w, y_w, R), discretises it with python-control's zero-order hold at the
sample time and solves the discrete LQR with python-control::

    u = u_0 - K_x (x - x_d) - K_i int (q_act - q_act,d) dt

with x_d = [q_d, q_d_dot] (angle references zero) and u_0 the force at the design point.
"""

from __future__ import annotations

import numpy as np

from .._layout import ACTUATED, NX
from . import _kernels as K
from ._base import DEFAULT_TS, check_positive, check_state_dict


def _control():
    try:
        import control
    except ImportError:  # pragma: no cover - exercised only without the dependency
        raise ImportError("the LQR baseline needs python-control: pip install control") from None
    return control


def augmented(A, B) -> tuple[np.ndarray, np.ndarray]:
    """The continuous plant (A, B) augmented with the integrals of the actuated position
    errors (x_w, y_w, R): 13 states, the last three those integrals."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    na = NX + 3
    Aa = np.zeros((na, na))
    Aa[:NX, :NX] = A
    for k, i in enumerate(ACTUATED):
        Aa[NX + k, i] = 1.0
    Ba = np.zeros((na, 3))
    Ba[:NX] = B
    return Aa, Ba


def lqi_model(A, B, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d): the :func:`augmented` plant sampled at ``ts`` with a zero-order hold
    (python-control's ``c2d(..., 'zoh')``, exact for a held input)."""
    ctl = _control()
    Aa, Ba = augmented(A, B)
    na = Aa.shape[0]
    sysd = ctl.c2d(ctl.ss(Aa, Ba, np.eye(na), np.zeros((na, 3))), ts, "zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)


def lqi_gains(A, B, ts: float, q_diag, r_diag, qi_diag) -> np.ndarray:
    """Discrete LQR gains [K_x | K_i] (3 x 13) for the plant augmented with the integrals
    of the actuated position errors (:func:`lqi_model`); weights are the diagonals of Q
    (10), R (3), Q_i (3)."""
    ctl = _control()
    Ad, Bd = lqi_model(A, B, check_positive("lqi_gains", "ts", ts))
    Q = np.diag(np.concatenate([np.asarray(q_diag, float), np.asarray(qi_diag, float)]))
    R = np.diag(np.asarray(r_diag, float))
    K, _, _ = ctl.dlqr(Ad, Bd, Q, R)
    return np.asarray(K)


class LQI:
    """State feedback with integral action; ``gains`` from :func:`lqi_gains`."""

    name = "lqr+i"
    learned_keys: tuple[str, ...] = ()

    def __init__(self, gains, u0=(0.0, 0.0, 0.0), ts: float = DEFAULT_TS, u_max=None):
        K = np.asarray(gains, float)
        if K.shape != (3, NX + 3) or not np.all(np.isfinite(K)):
            raise ValueError(f"LQI gains must be a finite 3 x {NX + 3} matrix, got shape {K.shape}")
        self.Kx, self.Ki = K[:, :NX], K[:, NX:]
        self.u0 = np.asarray(u0, float)
        if self.u0.shape != (3,) or not np.all(np.isfinite(self.u0)):
            raise ValueError(f"LQI: u0 must be three finite forces, got {u0!r}")
        self.ts = check_positive("LQI", "ts", ts)
        self.u_max = None if u_max is None else np.broadcast_to(np.asarray(u_max, float), 3)
        self.learning = False  # a fixed design; the integral integrates regardless
        umax = np.full(3, np.inf) if self.u_max is None else np.asarray(self.u_max, float)
        #: the law's parameters as its kernel takes them (:func:`_kernels.lqi_law`)
        self.kernel_params = np.concatenate([self.Kx.ravel(), self.Ki.ravel(), self.u0, umax,
                                             [self.ts]])
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(3)
        self.log = {}

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"integral": self.integral.copy()}

    def load_state_dict(self, d: dict) -> None:
        check_state_dict("LQI", self.state_dict(), d)
        self.integral = np.array(d["integral"], dtype=float)

    LOG = ("int_x", "int_y", "int_R")

    def compiled_form(self):
        from ._laws import LAW_LQI
        from .pid import integrating_form

        return integrating_form(self, LAW_LQI)

    def __call__(self, t, x, ref):
        # clamping anti-windup, as in PID (:func:`_kernels.lqi_law`)
        u, lg = np.empty(3), np.empty(3)
        integral = self.integral.copy()
        K.lqi_law(self.kernel_params, integral, np.asarray(x, dtype=float), ref.q, ref.qd, u, lg)
        self.integral = integral
        self.log = dict(zip(self.LOG, lg.tolist()))
        return u
