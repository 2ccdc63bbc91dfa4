"""The Albus CMAC's compiled kernels against a NumPy statement of the same arithmetic:
the active cells (quantisation, shifted tilings, linear address or the SplitMix64
hash), the output (the mean of the active weights, summed as numpy.sum does) and the
learning step (repeats accumulate)."""

from __future__ import annotations

import numpy as np
import pytest

from cranectl.fcmac import AlbusCMAC, AlbusConfig
from cranectl.fcmac._kernels import albus_active, albus_forward, albus_learn


def _cells_numpy(cfg, s):
    m, l, n = cfg.resolution, cfg.n_tilings, cfg.n_inputs
    s = np.minimum(np.maximum(s, 0.0), np.nextafter(1.0, 0.0))
    k = np.minimum((m * s + np.arange(l, dtype=float)[:, None] / l).astype(np.int64), m)
    if cfg.memory_size is None:
        return np.arange(l) * (m + 1) ** n + k @ ((m + 1) ** np.arange(n))
    with np.errstate(over="ignore"):
        r = np.uint64(m + 1)
        z = np.arange(l, dtype=np.uint64) * r ** np.uint64(n) + k.astype(np.uint64) @ (
            r ** np.arange(n, dtype=np.uint64))
        z = z * np.uint64(0x9E3779B97F4A7C15) + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z % np.uint64(cfg.memory_size)).astype(np.int64)


@pytest.mark.parametrize("mem", [None, 4096, 97])
@pytest.mark.parametrize("n", [1, 3, 5])
def test_active_cells_equal_the_numpy_statement(mem, n):
    cfg = AlbusConfig(n_inputs=n, memory_size=mem, resolution=7, n_tilings=6)
    rng = np.random.default_rng(n)
    for t in range(500):
        s = rng.uniform(-0.3, 1.3, n)
        if t % 5 == 0:
            s[0] = (t % 3) / 2  # 0, 0.5 and 1: the edges and a cell boundary
        idx = np.empty(cfg.n_tilings, dtype=np.int64)
        albus_active(s.copy(), cfg.resolution, cfg.n_tilings, mem or 0, idx)
        np.testing.assert_array_equal(idx, _cells_numpy(cfg, s))
        assert idx.min() >= 0 and idx.max() < cfg.n_weights


@pytest.mark.parametrize("l", [1, 5, 8, 13, 40, 128])
def test_output_is_numpys_mean_of_the_active_weights_bit_for_bit(l):
    rng = np.random.default_rng(l)
    W = rng.normal(0.0, 1.0, (2, 5000)) * 10.0 ** rng.uniform(-3, 3, (2, 5000))
    for _ in range(200):
        idx = rng.integers(0, 5000, l)
        y = np.empty(2)
        albus_forward(W, idx, np.empty(l), y)
        np.testing.assert_array_equal(y, W[:, idx].sum(axis=1) * (1.0 / l))


def test_more_tilings_than_the_kernel_sums_take_numpys_sum():
    net = AlbusCMAC(AlbusConfig(n_inputs=2, memory_size=512, resolution=4, n_tilings=200))
    net.W = np.random.default_rng(0).normal(0.0, 1.0, net.W.shape)
    x = np.array([0.2, 0.9])
    idx = net._active(x)
    assert net(x)[0] == net.W[:, idx].sum(axis=1)[0] * (1.0 / 200)


def test_learning_accumulates_repeated_cells_and_the_object_runs_the_kernels():
    W = np.zeros((1, 10))
    idx = np.array([3, 3, 7, 1], dtype=np.int64)
    albus_learn(W, idx, np.array([2.0]), 0.01, 10.0)
    want = np.zeros((1, 10))
    np.add.at(want, (slice(None), idx), 0.01 * 10.0 / 4 * 2.0)
    np.testing.assert_array_equal(W, want)
    net = AlbusCMAC(AlbusConfig(n_inputs=2, resolution=4, n_tilings=4))  # no collisions
    x = np.array([0.3, 0.7])
    for _ in range(30):  # LMS towards 1 on one set of cells: y gains dt k_w / l of r
        net.learn(x, np.array([1.0 - net(x)[0]]), 0.01)
    assert net(x)[0] == pytest.approx(1.0 - (1.0 - 0.01 * 10.0 / 4) ** 30, rel=1e-12)
