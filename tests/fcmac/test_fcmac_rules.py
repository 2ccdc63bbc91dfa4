"""The FCMAC network's smaller rules: a learning step after a call at another input
learns from its own input's forward pass, and a width of zero is refused."""

import copy

import numpy as np
import pytest

from cranectl.fcmac import FCMAC, FCMACConfig, FCMACParams
from tests.fcmac._support import random_params


def _net(seed=0):
    cfg = FCMACConfig(n_inputs=2, n_outputs=1, n_rules=6, law="full")
    net = FCMAC(cfg, seed=seed)
    net.params = random_params(cfg, np.random.default_rng(seed))
    return net


def test_a_learning_step_after_a_call_at_another_input_uses_its_own_input():
    a, b, r = np.array([0.2, 0.7]), np.array([0.8, 0.1]), np.array([0.5])
    net = _net()
    twin = copy.deepcopy(net)
    net(a)  # the forward pass at a is cached
    net.learn(b, r, 0.01)
    twin(b)
    twin.learn(b, r, 0.01)
    for name in ("W", "c", "sigma"):
        np.testing.assert_array_equal(getattr(net.params, name), getattr(twin.params, name))


def test_a_width_of_zero_is_refused():
    net = _net()
    p = net.params
    sigma = p.sigma.copy()
    sigma[0, 0] = 0.0
    with pytest.raises(ValueError, match=r"sigma must be > 0, got min .*0\.0"):
        FCMACParams(W=p.W, c=p.c, sigma=sigma).check(net.config)
    FCMACParams(W=p.W, c=p.c, sigma=p.sigma).check(net.config)  # positive widths pass

