"""Albus's crisp CMAC: tilings, normalised selection, clipping, hashing, learning."""

import dataclasses

import numpy as np
import pytest

from cranectl.fcmac import AlbusCMAC, AlbusConfig, active_cells


def test_one_active_cell_per_tiling_and_phi_sums_to_one():
    cfg = AlbusConfig(3, n_outputs=2, lo=(-1, 0, 5), hi=(1, 2, 6), resolution=6, n_tilings=5)
    net = AlbusCMAC(cfg)
    per_tiling = (cfg.resolution + 1) ** 3
    rng = np.random.default_rng(0)
    for x in rng.uniform([-1, 0, 5], [1, 2, 6], (200, 3)):
        y = net(x)
        assert y.shape == (2,)
        idx = net.last_active
        assert idx.shape == (5,) and len(set(idx.tolist())) == 5
        # tiling t owns addresses [t * per_tiling, (t + 1) * per_tiling)
        np.testing.assert_array_equal(idx // per_tiling, np.arange(5))
        phi = net.last_phi
        assert phi.shape == (cfg.n_weights,)
        assert np.count_nonzero(phi) == 5
        np.testing.assert_allclose(phi[idx], 1 / 5)
        assert phi.sum() == pytest.approx(1.0)


def test_tilings_are_shifted_by_a_fraction_of_a_cell():
    cfg = AlbusConfig(1, resolution=4, n_tilings=4)
    per = cfg.resolution + 1
    # s = 0.2 is 0.8 of the way through cell 0 (width 0.25): tilings shifted by 0, 1/4,
    # 2/4, 3/4 of a cell put it in cells 0, 1, 1, 1
    np.testing.assert_array_equal(active_cells(cfg, [0.2]) % per, [0, 1, 1, 1])
    np.testing.assert_array_equal(active_cells(cfg, [0.0]) % per, [0, 0, 0, 0])
    np.testing.assert_array_equal(active_cells(cfg, [1.0]) % per, [3, 4, 4, 4])


def test_local_generalisation():
    """Inputs closer than a cell share cells; a full cell apart in any input, none."""
    cfg = AlbusConfig(4, resolution=8, n_tilings=8)
    rng = np.random.default_rng(1)
    for _ in range(100):
        s = rng.uniform(0.2, 0.8, 4)
        a = set(active_cells(cfg, s).tolist())
        near = set(active_cells(cfg, s + 0.01).tolist())
        far = s.copy()
        far[rng.integers(4)] += 1.0 / cfg.resolution
        assert len(a & near) >= 4
        assert not a & set(active_cells(cfg, far).tolist())


def test_inputs_outside_the_range_clip_to_the_edge_cells():
    cfg = AlbusConfig(2, lo=(0, -1), hi=(1, 1), resolution=5, n_tilings=3)
    np.testing.assert_array_equal(active_cells(cfg, [-3.0, -7.0]), active_cells(cfg, [0.0, 0.0]))
    np.testing.assert_array_equal(active_cells(cfg, [9.0, 1e9]), active_cells(cfg, [1.0, 1.0]))
    net = AlbusCMAC(cfg)
    net.learn([0.0, -1.0], [1.0], 0.1)
    np.testing.assert_array_equal(net([-50.0, -50.0]), net([0.0, -1.0]))


def test_learning_moves_the_output_toward_the_target_exactly():
    """dW = +dt k_w r phi': without collisions y changes by dt k_w r / l."""
    cfg = AlbusConfig(3, n_outputs=2, resolution=5, n_tilings=4, k_w=10.0)
    net = AlbusCMAC(cfg)
    x, r, dt = np.array([0.3, 0.6, 0.9]), np.array([1.0, -2.0]), 0.01
    y0 = net(x)
    net.learn(x, r, dt)
    np.testing.assert_allclose(net(x) - y0, dt * cfg.k_w * r / cfg.n_tilings, rtol=1e-12)
    assert net.norms()["W"] == pytest.approx(np.linalg.norm(dt * cfg.k_w * r / 4) * 2)


def test_hashing_keeps_memory_size_weights_and_still_learns():
    cfg = AlbusConfig(3, resolution=4, n_tilings=8, memory_size=500)  # 8 * 5^3 = 1000 cells
    assert cfg.n_cells_unhashed == 2 * cfg.memory_size
    net = AlbusCMAC(cfg)
    assert net.W.shape == (1, 500)
    rng = np.random.default_rng(2)
    X = rng.uniform(0, 1, (300, 3))
    seen = set()
    for x in X:
        idx = active_cells(cfg, x)
        assert idx.min() >= 0 and idx.max() < 500
        seen.update(idx.tolist())
        # a fixed deterministic hash: another config instance maps identically
        np.testing.assert_array_equal(idx, active_cells(dataclasses.replace(cfg), x))
    assert len(seen) > 250  # spread over the table, not piled up

    def f(s):
        return np.sin(2 * s[..., 0]) * np.cos(s[..., 1]) + s[..., 1] * s[..., 2]

    X_test = rng.uniform(0, 1, (500, 3))

    def rms():
        return np.sqrt(np.mean((np.array([net(x)[0] for x in X_test]) - f(X_test)) ** 2))

    before = rms()
    for x in rng.uniform(0, 1, (10000, 3)):
        net.learn(x, f(x) - net(x), 0.2)
    # half the memory of the full table: collisions cost accuracy (about 0.09 of the
    # initial error here, against 0.035 unhashed) but it still learns
    assert rms() <= before / 5
    # phi still sums to 1 when two tilings hash onto the same weight
    collided = 0
    for x in rng.uniform(0, 1, (2000, 3)):
        net(x)
        assert net.last_phi.sum() == pytest.approx(1.0)
        collided += len(set(net.last_active.tolist())) < cfg.n_tilings
    assert collided > 0


def test_hash_collisions_accumulate_in_learning():
    """With hashing, a weight hit by two tilings gets both increments (np.add.at)."""
    cfg = AlbusConfig(2, resolution=3, n_tilings=8, memory_size=3, k_w=1.0)
    net = AlbusCMAC(cfg)
    x = np.array([0.4, 0.7])
    y0 = net(x)
    assert len(set(net.last_active.tolist())) < 8  # 8 tilings into 3 weights must collide
    net.learn(x, [1.0], 0.1)
    counts = np.bincount(net.last_active, minlength=3)
    np.testing.assert_allclose(net.W[0], 0.1 * counts / 8)
    # y = sum_w W_w * count_w / l, the exact quadratic change
    np.testing.assert_allclose(net(x) - y0, 0.1 * np.sum(counts**2) / 64)


def test_reset_and_interface():
    net = AlbusCMAC(AlbusConfig(2, resolution=4, n_tilings=2))
    net.learn([0.5, 0.5], [1.0], 0.1)
    assert net.norms()["W"] > 0
    net.reset()
    assert net.norms() == {"W": 0.0}
    assert net.params.W is net.W and np.all(net.params.W == 0)
    with pytest.raises(ValueError, match="finite"):
        net([np.nan, 0.5])
    with pytest.raises(ValueError, match="shape"):
        net([0.5])


def test_raw_range_maps_onto_the_unit_box():
    """An input range [lo, hi] is the unit box stretched: the same cells light up at
    lo + s (hi - lo) as at s in the unit box, and learning there is the same."""
    unit = AlbusCMAC(AlbusConfig(2))
    wide = AlbusCMAC(AlbusConfig(2, lo=(-2.0, 10.0), hi=(2.0, 30.0)))
    rng = np.random.default_rng(4)
    for _ in range(20):
        s = rng.uniform(0, 1, 2)
        raw = np.array([-2.0, 10.0]) + s * np.array([4.0, 20.0])
        np.testing.assert_array_equal(wide._active(raw), unit._active(s))
        unit.learn(s, [0.5], 0.01)
        wide.learn(raw, [0.5], 0.01)
        np.testing.assert_allclose(wide(raw), unit(s))
