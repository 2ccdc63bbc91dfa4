"""Velocity estimation from measured positions and angles, as on the rig.

The rig measures positions and angles only (encoders); velocities come from filtered
differences. :class:`VelocityEstimator` is that filter: a backward difference of the
measured coordinates followed by a first-order low-pass with time constant ``tau``
(discretised exactly at the sample time). :class:`WithVelocityEstimate` wraps any
controller so that it sees these estimates instead of the velocities it is handed.
"""

from __future__ import annotations

import math

import numpy as np

from ._base import check_positive


class VelocityEstimator:
    """v_k = a v_{k-1} + (1 - a) (q_k - q_{k-1}) / Ts,  a = exp(-Ts / tau)."""

    def __init__(self, ts: float = 0.01, tau: float = 0.02):
        self.ts = check_positive("VelocityEstimator", "ts", ts)
        self.tau = check_positive("VelocityEstimator", "tau", tau)
        self.a = math.exp(-self.ts / self.tau)
        self.reset()

    def reset(self) -> None:
        self._q_prev = None
        self._v = np.zeros(5)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if self._q_prev is None:
            self._q_prev = q.copy()
            return self._v.copy()
        diff = (q - self._q_prev) / self.ts
        self._v = self.a * self._v + (1.0 - self.a) * diff
        self._q_prev = q.copy()
        return self._v.copy()


class WithVelocityEstimate:
    """Give ``controller`` estimated velocities from the measured coordinates x[:5]
    (whatever velocities the caller passes are ignored)."""

    def __init__(self, controller, estimator: VelocityEstimator | None = None):
        self.controller = controller
        self.estimator = estimator if estimator is not None else VelocityEstimator()
        self.name = controller.name

    @property
    def log(self):
        return self.controller.log

    def reset(self) -> None:
        self.estimator.reset()
        self.controller.reset()

    def __call__(self, t, x, ref):
        q = np.asarray(x[:5], dtype=float)
        xe = np.concatenate([q, self.estimator(q)])
        return self.controller(t, xe, ref)
