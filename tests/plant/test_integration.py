"""The fixed-step RK4 with a held input (``CraneModel.step``) converges at fourth order
on a smooth trajectory (friction off), and converges with friction on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ._support import PRESET_NAMES, model

T_END = 2.0  # s


def _start(m):
    x = np.array([0.1, -0.2, 0.5, -0.4, 0.7, 0.3, -0.2, 0.8, -0.6, 0.1])
    u = np.array([6.0, -4.0, -1.02 * m.params.M_c * m.params.g])
    return x, u


def _final(m, x, u, h):
    n = round(T_END / h)
    assert math.isclose(n * h, T_END)
    return m.step(x, u, h, n)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_rk4_fourth_order_without_friction(name):
    """Error at T = 2 s against a fine reference (h = 1.25e-4 s) for h = 0.02, 0.01,
    0.005 s: each halving divides it by ~16 (observed order in [3.5, 4.5])."""
    m = model(name, friction=False)
    x, u = _start(m)
    ref = _final(m, x, u, 1.25e-4)
    hs = [0.02, 0.01, 0.005]
    errs = [np.abs(_final(m, x, u, h) - ref).max() for h in hs]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(hs) - 1)]
    print(f"{name}: errors {np.array(errs)}, orders {np.round(orders, 3)}")
    assert all(3.5 <= p <= 4.5 for p in orders), (errs, orders)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_rk4_converges_with_friction(name):
    """With the tanh-smoothed Coulomb friction (v_eps = 0.01 m/s) the result does not
    depend on the step once h resolves the smoothing: differences between successive
    halvings of h shrink, at close to fourth order for h <= 5e-4 s."""
    m = model(name, friction=True)
    x, u = _start(m)
    hs = [1e-3, 5e-4, 2.5e-4, 1.25e-4]
    ends = [_final(m, x, u, h) for h in hs]
    diffs = [np.abs(ends[i] - ends[i + 1]).max() for i in range(len(hs) - 1)]
    orders = [math.log2(diffs[i] / diffs[i + 1]) for i in range(len(diffs) - 1)]
    print(f"{name}: successive differences {np.array(diffs)}, orders {np.round(orders, 3)}")
    assert diffs[-1] < 1e-8
    assert all(p > 3.0 for p in orders), (diffs, orders)
