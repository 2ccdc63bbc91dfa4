"""The Controller protocol and the helpers every controller shares.

A controller runs once per sample: it is called with the time, the state it measures
(``x``, the 10-vector of :data:`cranectl.STATE_NAMES`; on a rig the velocities are
estimates, see :class:`VelocityEstimator`) and the reference sample, and returns the
actuator forces ``u = [F_x, F_y, F_R]`` [N]. It may keep state between calls (integrals,
learned weights); ``reset()`` returns it to its initial state. After each call,
``log`` holds the named quantities a user wants to see inside it (floats).

Controllers never import the plant model: they are model-free.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from .._layout import IR, IX, IY
from ..reference import RefSample

ACT = (IX, IY, IR)  # actuated coordinates


@runtime_checkable
class Controller(Protocol):
    name: str
    log: dict[str, float]

    def reset(self) -> None: ...

    def __call__(self, t: float, x: np.ndarray, ref: RefSample) -> np.ndarray: ...


def check_gains(owner: str, **gains) -> dict[str, np.ndarray]:
    """Validate named gain vectors: finite and >= 0. Returns them as float arrays."""
    out = {}
    for name, g in gains.items():
        a = np.atleast_1d(np.asarray(g, dtype=float))
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{owner}: gain {name} must be finite, got {g!r}")
        if np.any(a < 0):
            raise ValueError(f"{owner}: gain {name} must be >= 0, got {g!r}")
        out[name] = a
    return out


def check_positive(owner: str, name: str, v: float) -> float:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise ValueError(f"{owner}: {name} must be a finite positive number, got {v!r}")
    return float(v)


def tracking_errors(x: np.ndarray, ref: RefSample) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity errors (x - x_d, x_dot - x_d_dot) on (x_w, y_w, R)."""
    idx = list(ACT)
    return x[idx] - ref.q[idx], x[5:][idx] - ref.qd[idx]
