"""Compiled kernels of the simulator's own parts (the sensor models), shared by the
Python objects and the compiled closed loop (:mod:`cranectl.sim._fast`)."""

from __future__ import annotations

import math

import numpy as np

from .._compile import njit

_jit = njit(cache=True)


def _k(f):
    return _jit(f) if _jit is not None else f


@_k
def round_half_even(v):
    """numpy.round of one float: the nearest integer, ties to even (NaN and +/-inf
    unchanged)."""
    r = np.floor(v)  # a float (math.floor would be an integer, undefined at inf)
    d = v - r
    if d > 0.5 or (d == 0.5 and r - 2.0 * np.floor(r / 2.0) != 0.0):
        r += 1.0
    if r == 0.0:  # numpy.round keeps the sign of a zero: -0.4 -> -0.0
        r = math.copysign(0.0, v)
    return r


@_k
def sensor_law(step, noise, use_noise, x, y):
    """What an encoder reads: the five coordinates of ``x`` (plus ``noise[0:5]`` when
    ``use_noise``) rounded to the nearest multiple of ``step`` (5), the rates passed
    through; to ``y`` (the size of ``x``)."""
    for i in range(5):
        v = x[i] + noise[i] if use_noise else x[i]
        y[i] = round_half_even(v / step[i]) * step[i]
    for i in range(5, x.size):
        y[i] = x[i]
