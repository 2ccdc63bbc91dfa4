"""The fused (value) forms of the state derivative and of RK4 against the array forms
they replace: the same operations in the same order, so equal bit for bit.

``deriv_values`` / ``rk4_ext_into`` keep every intermediate a local value (what the
compiled loop runs); ``deriv_ws`` / ``rk4_arrays_ws`` compose the mass matrix, the
bias, the friction, the payload force and the block solve through arrays, each a kernel
of its own. Both are checked in both bindings (compiled and plain Python); the fused RK4
of either binding is checked against the array RK4 run as plain Python (compiling that
readable form, which nothing else runs, took 6-14 s of the suite). The fused
derivative's agreement with independent equations (the manual's state equations, the
Lagrangian) is in ``test_model.py``, which goes through ``CraneModel.derivative``.
"""

from __future__ import annotations

import numpy as np
import pytest

from cranectl.plant import CraneModel, preset
from cranectl.plant._kernels import KERNELS, PY_KERNELS

from ._support import PRESET_NAMES, random_forces, random_states

# one process compiles the array forms (kernels of these tests only) for every preset
pytestmark = pytest.mark.xdist_group("fused-forms")

BINDINGS = pytest.mark.parametrize("k", [KERNELS, PY_KERNELS], ids=["compiled", "python"])


def _payload_forces(rng):
    """No payload force, then one component at a time, then all three."""
    out = [np.zeros(3)]
    for i in range(3):
        f = np.zeros(3)
        f[i] = rng.normal(0.0, 5.0)
        out.append(f)
    out.append(rng.normal(0.0, 5.0, 3))
    return out


def _arrays_derivative(k, x, u, fp, m):
    return k.deriv_ws(x, u, fp, m._p, m._fr, np.empty(10), np.empty((5, 5)), np.empty(5),
                      np.empty(5), np.empty(5), np.empty(5), np.empty((3, 5)))


@BINDINGS
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_fused_derivative_equals_the_array_form_bit_for_bit(name, k):
    m = CraneModel(preset(name))
    rng = np.random.default_rng(31)
    for x in random_states(rng, 150):
        u = random_forces(rng)
        for fp in _payload_forces(rng):
            want = _arrays_derivative(k, x, u, fp, m)
            got = k.deriv_ext_into(x, u, fp, m._p, m._fr, np.empty(10))
            np.testing.assert_array_equal(got, want)
            # the value kernel itself, on a tuple state and with the flag given
            vals = k.deriv_values(tuple(x), tuple(u), tuple(fp), bool(fp.any()), m._p, m._fr)
            np.testing.assert_array_equal(np.array(vals), want)


@BINDINGS
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_value_rk4_equals_the_array_rk4_bit_for_bit(name, k):
    m = CraneModel(preset(name))
    rng = np.random.default_rng(32)
    for x in random_states(rng, 40):
        u = random_forces(rng)
        for fp in _payload_forces(rng):
            want = PY_KERNELS.rk4_arrays_ws(x, u, fp, m._p, m._fr, 1e-3, 7, np.empty(10),
                                   np.empty((7, 10)), np.empty((5, 5)), np.empty((3, 5)))
            got = k.rk4_ext_into(x, u, fp, m._p, m._fr, 1e-3, 7, np.empty(10))
            np.testing.assert_array_equal(got, want)
            y = x.copy()  # in place, through the preallocating signature
            k.rk4_ws(y, u, fp, m._p, m._fr, 1e-3, 7, y, None, None, None)
            np.testing.assert_array_equal(y, want)


@BINDINGS
def test_value_forms_of_the_generated_code_equal_the_array_forms(k):
    m = CraneModel(preset("chapter"))
    rng = np.random.default_rng(33)
    for x in random_states(rng, 100):
        M, h = np.empty((5, 5)), np.empty(5)
        k.mass_bias_into(x, m._p, M, h)
        vals = k.mass_bias(x, m._p)
        upper = [M[i, j] for i in range(5) for j in range(i, 5)]
        np.testing.assert_array_equal(np.array(vals), np.r_[upper, h])
        J = k.payload_jacobian_into(x[:5], np.empty((3, 5)))
        np.testing.assert_array_equal(np.array(k.payload_jacobian(x[:5])), J.ravel())
        b = rng.normal(0.0, 10.0, 5)
        got = k.solve_mass(*[M[i, j] for i, j in ((0, 0), (0, 1), (0, 2), (0, 3), (0, 4),
                                                   (1, 1), (1, 2), (1, 3), (1, 4), (2, 2),
                                                   (3, 3), (4, 4))], *b)
        np.testing.assert_allclose(np.array(got), np.linalg.solve(M, b), rtol=1e-12,
                                   atol=1e-12)
