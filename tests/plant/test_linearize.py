"""The linearisation against what it must agree with: directional derivatives of the
state derivative along random directions, and the hanging crane's closed-form inputs."""

import numpy as np
import pytest

from cranectl.plant import CraneModel, preset

P = preset("chapter").viscous_only()
MODEL = CraneModel(P)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobians_predict_the_change_of_the_derivative(seed):
    rng = np.random.default_rng(seed)
    x = np.array([0.1, -0.2, 0.2, -0.1, 0.7, 0.3, -0.2, 0.5, -0.4, 0.1])
    u = rng.uniform(-10, 10, 3)
    A, B = MODEL.linearize(x, u)
    f0 = MODEL.derivative(0.0, x, u)
    for _ in range(5):
        dx = rng.normal(size=10) * 1e-5
        du = rng.normal(size=3) * 1e-3
        df = MODEL.derivative(0.0, x + dx, u + du) - f0
        np.testing.assert_allclose(A @ dx + B @ du, df, rtol=1e-3,
                                   atol=1e-6 * np.abs(df).max())
        # and not with the inputs' part left out: B matters here
        assert np.abs(B @ du).max() > 100 * 1e-6 * np.abs(df).max()


def test_input_matrix_of_the_hanging_crane_in_closed_form():
    x0 = np.zeros(10)
    x0[4] = 0.6
    A, B = MODEL.linearize(x0, MODEL.hanging_force())
    assert B[5, 0] == pytest.approx(1 / (P.M_s + P.M_w), rel=1e-6)
    assert B[6, 1] == pytest.approx(1 / P.M_w, rel=1e-6)
    assert B[9, 2] == pytest.approx(1 / P.M_c, rel=1e-6)
    # a rail force swings the payload back: alpha_dd = -F_x / ((M_s + M_w) R)
    assert B[7, 0] == pytest.approx(-1 / ((P.M_s + P.M_w) * 0.6), rel=1e-6)
    np.testing.assert_allclose(B[:5], 0.0, atol=1e-9)  # forces act on accelerations
    np.testing.assert_allclose(A[:5, 5:], np.eye(5), atol=1e-8)
