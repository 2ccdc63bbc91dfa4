"""The compiled single-sample path of the FCMAC agrees with the NumPy reference."""

import numpy as np
import pytest

from cranectl.fcmac import FCMAC, FCMACConfig, forward, scale, update
from cranectl.fcmac._kernels import KERNELS

pytestmark = pytest.mark.skipif(KERNELS is None, reason="Numba not active")


@pytest.mark.parametrize("law", ["weights", "full"])
@pytest.mark.parametrize("robust", ["none", "sigma", "deadzone", "projection"])
def test_compiled_object_matches_the_pure_functions(law, robust):
    cfg = FCMACConfig(5, n_outputs=2, law=law, robust=robust, k_c=0.5, k_b=0.5, w_max=2.0,
                      deadzone=0.05, lo=-1.0, hi=1.0)
    net = FCMAC(cfg, seed=3)
    ref = net.params.copy()
    rng = np.random.default_rng(1)
    for _ in range(300):
        x = rng.uniform(-1.2, 1.2, 5)
        r = rng.normal(0, 0.5, 2)
        s = scale(cfg, x)
        y_ref, phi_ref = forward(ref, s)
        y = net(x)  # compiled forward
        np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(net.last_phi, phi_ref, rtol=1e-12, atol=1e-15)
        net.learn(x, r, 0.01)  # compiled step, from the cached forward pass
        ref = update(cfg, ref, s, r, 0.01)
        for a, b in ((net.params.W, ref.W), (net.params.c, ref.c), (net.params.sigma, ref.sigma)):
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-12)
    assert np.abs(ref.W).max() > 0.01  # it did learn


def test_compiled_learn_without_a_preceding_call_and_overflow_guard():
    cfg = FCMACConfig(3)
    net, ref = FCMAC(cfg, seed=0), FCMAC(cfg, seed=0).params
    x = np.array([0.2, 0.7, 0.4])
    net.learn(x, [0.3], 0.01)
    ref = update(cfg, ref, scale(cfg, x), [0.3], 0.01)
    np.testing.assert_allclose(net.params.W, ref.W, rtol=1e-12)
    # an input so far out that every squared distance overflows takes the guarded path
    far = np.array([1e200, -1e200, 1e200])
    y = net(far)
    assert np.all(np.isfinite(y)) and net.last_phi.sum() == pytest.approx(1.0)
    net.learn(far, [0.1], 0.01)
    assert np.all(np.isfinite(net.params.W))
