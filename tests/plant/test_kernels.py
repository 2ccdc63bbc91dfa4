"""The compiled (Numba) kernels and the uncompiled ones (PY_KERNELS) agree."""

from __future__ import annotations

import numpy as np
import pytest

from cranectl.plant import COMPILED, CraneModel, preset
from cranectl.plant._kernels import KERNELS, PY_KERNELS

from ._support import PRESET_NAMES, random_forces, random_states

pytestmark = pytest.mark.skipif(
    not COMPILED, reason="Numba is not installed or CRANECTL_NO_NUMBA is set: one path only")


def _close(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, np.abs(b).max())
    assert np.abs(a - b).max() <= 1e-12 * scale, (what, a, b)


@pytest.mark.parametrize("friction", [False, True], ids=["friction-off", "friction-on"])
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_compiled_and_python_kernels_agree(name, friction):
    assert KERNELS is not PY_KERNELS
    p = preset(name) if friction else preset(name).without_friction()
    nb, py = CraneModel(p, kernels=KERNELS), CraneModel(p, kernels=PY_KERNELS)
    rng = np.random.default_rng(81 + friction)
    for x in random_states(rng, 100):
        u = random_forces(rng)
        q, qd = x[:5], x[5:]
        _close(nb.mass_matrix(q), py.mass_matrix(q), "M")
        _close(nb.coriolis_matrix(q, qd), py.coriolis_matrix(q, qd), "C")
        _close(nb.gravity(q), py.gravity(q), "G")
        _close(nb.friction(qd), py.friction(qd), "friction")
        _close(nb.energy(x), py.energy(x), "energy")
        _close(np.r_[nb.payload(x)], np.r_[py.payload(x)], "payload")
        _close(nb.derivative(0.0, x, u), py.derivative(0.0, x, u), "derivative")
        _close(nb.step(x, u, 1e-3, 5), py.step(x, u, 1e-3, 5), "rk4_hold")


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_structured_mass_solve_and_merged_mass_bias(name):
    """The block solve of M x = b (D block diagonal, as derived) agrees with a general
    solver, M's zeros are exact where the derivation says, and the merged M + bias pass
    equals M and C qd + G computed apart."""
    from cranectl.plant import _generated as gen

    m = CraneModel(preset(name))
    rng = np.random.default_rng(7)
    for x in random_states(rng, 200):
        q, qd = x[:5], x[5:]
        M = m.mass_matrix(q)
        for i, j in gen.MASS_ZEROS:
            assert M[i, j] == 0.0
        assert {(2, 3), (2, 4), (3, 4)} <= set(gen.MASS_ZEROS)
        b = rng.normal(0.0, 10.0, 5)
        for k in (KERNELS, PY_KERNELS):
            got = k.solve_mass_into(M, b, np.empty(5))
            _close(got, np.linalg.solve(M, b), "block solve")
            M2, h2 = np.empty((5, 5)), np.empty(5)
            k.mass_bias_into(x, m._p, M2, h2)
            _close(M2, M, "merged M")
            _close(h2, k.bias_into(q, qd, m._p, np.empty(5)), "merged bias")
