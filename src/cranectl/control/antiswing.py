"""Anti-swing PID on the swing angles, eq. (4.9), and the composition of eq. (4.7).

    A_2 = k_pa2 alpha + k_da2 alpha_dot + k_ia2 int alpha,   added to F_x
    B_2 = k_pb2 beta  + k_db2 beta_dot  + k_ib2 int beta,    added to F_y

The signs are those of (4.9) with the coordinates of this package: a positive alpha
means the payload is ahead of the cart in +X, and pushing the rail towards it (+F_x)
damps the swing (the linearised swing R alpha_dd + g alpha + x_w_dd = 0 gains stiffness
and damping from positive gains). The lift-line force does not take part (4.7).
"""

from __future__ import annotations

import numpy as np

from .._layout import IA, IB
from ._base import check_gains

#: The chapter's anti-swing gains (section 4.6), on (alpha, beta): N/rad, N s/rad, N/(rad s).
CHAPTER_ANTISWING = dict(kp=(2.5, 15.0), kd=(18.0, 10.0), ki=(0.01, 0.6))


class AntiSwingPID:
    """The anti-swing law (4.9); returns forces [A_2, B_2, 0] on (F_x, F_y, F_R)."""

    name = "antiswing"

    def __init__(self, kp=CHAPTER_ANTISWING["kp"], kd=CHAPTER_ANTISWING["kd"],
                 ki=CHAPTER_ANTISWING["ki"], ts: float = 0.01, scale: float = 1.0):
        g = check_gains("AntiSwingPID", kp=kp, kd=kd, ki=ki, scale=scale)
        s = float(g["scale"][0])
        self.kp = np.broadcast_to(g["kp"], 2) * s
        self.kd = np.broadcast_to(g["kd"], 2) * s
        self.ki = np.broadcast_to(g["ki"], 2) * s
        self.ts = float(ts)
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(2)
        self.log = {}

    def __call__(self, t, x, ref):
        ang = x[[IA, IB]]
        rate = x[[5 + IA, 5 + IB]]
        f = self.kp * ang + self.kd * rate + self.ki * self.integral
        self.integral = self.integral + ang * self.ts
        self.log = {"A2": f[0], "B2": f[1]}
        return np.array([f[0], f[1], 0.0])


class Composite:
    """Eq. (4.7): F_x = A_1 + A_2, F_y = B_1 + B_2, F_R from the position law alone."""

    def __init__(self, position, antiswing: AntiSwingPID | None = None):
        self.position = position
        self.antiswing = antiswing
        self.name = position.name + ("+antiswing" if antiswing is not None else "")
        self.log: dict[str, float] = {}

    def reset(self) -> None:
        self.position.reset()
        if self.antiswing is not None:
            self.antiswing.reset()
        self.log = {}

    def __call__(self, t, x, ref):
        u = np.asarray(self.position(t, x, ref), dtype=float)
        log = dict(self.position.log)
        log.update(A1=u[0], B1=u[1])
        if self.antiswing is not None:
            u = u + self.antiswing(t, x, ref)
            log.update(self.antiswing.log)
        self.log = log
        return u
