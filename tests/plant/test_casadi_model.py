"""The CasADi model is the simulator's model: the same state derivative at random
states and forces (friction included), and the same Jacobian as finite differences."""

import numpy as np
import pytest

pytest.importorskip("casadi")

from cranectl.plant import CHAPTER, INTECO, CraneModel
from cranectl.plant.casadi_model import casadi_dynamics


@pytest.mark.parametrize("params", [CHAPTER, INTECO])
def test_casadi_derivative_equals_the_numeric_model(params):
    f, m = casadi_dynamics(params), CraneModel(params)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(0, 0.3, 10)
        x[4] = rng.uniform(0.2, 1.2)
        u = rng.normal(0, 10, 3)
        a = np.asarray(f(x, u)).ravel()
        np.testing.assert_allclose(a, m.derivative(0.0, x, u), rtol=1e-10, atol=1e-10)


def test_wider_friction_smoothing_changes_only_the_friction():
    import casadi as ca

    f = casadi_dynamics(CHAPTER, v_eps=0.2)
    m = CraneModel(CHAPTER.replace(friction=CHAPTER.friction.__class__(v_eps=0.2)))
    x = np.zeros(10)
    x[4], x[5], x[6] = 0.6, 0.05, -0.03
    np.testing.assert_allclose(np.asarray(f(x, [1.0, 2.0, -12.0])).ravel(),
                               m.derivative(0.0, x, np.array([1.0, 2.0, -12.0])), atol=1e-10)
    # and the Jacobian CasADi differentiates is the finite-difference one
    xs = ca.SX.sym("x", 10)
    J = ca.Function("J", [xs], [ca.jacobian(f(xs, [1.0, 2.0, -12.0]), xs)])
    Jn = np.asarray(J(x))
    eps = 1e-6
    for i in range(10):
        d = np.zeros(10)
        d[i] = eps
        fd = (m.derivative(0.0, x + d, np.array([1.0, 2.0, -12.0]))
              - m.derivative(0.0, x - d, np.array([1.0, 2.0, -12.0]))) / (2 * eps)
        np.testing.assert_allclose(Jn[:, i], fd, rtol=1e-5, atol=1e-6)
