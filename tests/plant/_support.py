"""Shared helpers of the plant tests: seeded random states in the ranges the tests use."""

from __future__ import annotations

import numpy as np

from cranectl.plant import CraneModel, preset

PRESET_NAMES = ("chapter", "inteco")


def model(name: str, friction: bool = True, kernels=None) -> CraneModel:
    p = preset(name)
    return CraneModel(p if friction else p.without_friction(), kernels=kernels)


def random_q(rng: np.random.Generator) -> np.ndarray:
    """Coordinates: |x_w|, |y_w| < 0.7 m, |alpha|, |beta| < 1 rad, R in [0.2, 1.5] m."""
    return np.r_[rng.uniform(-0.7, 0.7, 2), rng.uniform(-1.0, 1.0, 2), rng.uniform(0.2, 1.5)]


def random_qd(rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    """Rates of order ``scale`` (m/s, rad/s)."""
    return scale * rng.uniform(-1.0, 1.0, 5)


def random_states(rng: np.random.Generator, n: int, small_rates: float = 0.2) -> np.ndarray:
    """n states [q, q_dot]; a fraction ``small_rates`` of them have rates of order 0.01,
    inside the width of the smoothed Coulomb sign (v_eps = 0.01 m/s)."""
    out = np.empty((n, 10))
    for i in range(n):
        scale = 0.01 if rng.random() < small_rates else 1.0
        out[i] = np.r_[random_q(rng), random_qd(rng, scale)]
    return out


def random_forces(rng: np.random.Generator) -> np.ndarray:
    """[F_x, F_y, F_R] within +-40 N."""
    return rng.uniform(-40.0, 40.0, 3)
