"""The tiled fuzzy CMAC of Section 4.2: sparse result against a dense evaluation of the
same network, gradients against finite differences, the Lyapunov identity of the derived
learning laws (and its failure with the printed sign), learning, compiled against plain."""

import itertools

import numpy as np
import pytest

from cranectl.fcmac import TiledConfig, TiledFCMAC, TiledParams, _tiled


def randomise(net, rng, w_scale=1.0, c_jitter=0.3, sigma_lo=0.3, sigma_hi=1.0):
    """Random weights, centres moved off the grid and random widths (in block widths)."""
    cfg = net.config
    h = cfg.block_width
    W = rng.normal(0.0, w_scale, net.W.shape)
    c = net.c + rng.uniform(-c_jitter, c_jitter, net.c.shape) * h
    sigma = rng.uniform(sigma_lo, sigma_hi, net.sigma.shape) * h
    net.params = TiledParams(W, c, sigma)


def field_index(cfg, q, blocks):
    """The weight of field (q, blocks): layer-major, input 0 fastest; hashed as stated."""
    nb = cfg.n_blocks
    a = q * cfg.layer_size + sum(b * nb**j for j, b in enumerate(blocks))
    if cfg.memory_size is None:
        return a
    return ((1103515245 * (a % 2147483647) + 12345) % 2147483647) % cfg.memory_size


def dense_forward(net, x):
    """Every field of every layer, firing times the selection lambda_q, normalised over all
    of them, then y = W varphi: the network of (4.2)-(4.5) evaluated without sparsity."""
    cfg = net.config
    s = np.clip((np.asarray(x) - cfg._lo) * cfg._inv_range, 0.0, 1.0)
    m, p, nb = cfg.resolution, cfg.block, cfg.n_blocks
    e = np.minimum(np.floor(m * s).astype(int), m - 1)
    varphi = np.zeros(cfg.n_weights)
    alpha_all = []
    for q in range(cfg.n_layers):
        d = (q * p) // cfg.n_layers
        for blocks in itertools.product(range(nb), repeat=cfg.n_inputs):
            lam = all(b * p - d <= e[j] < (b + 1) * p - d for j, b in enumerate(blocks))
            mu = [np.exp(-((s[j] - net.c[q, j, b]) / net.sigma[q, j, b]) ** 2)
                  for j, b in enumerate(blocks)]
            alpha_all.append((field_index(cfg, q, blocks), float(lam) * np.prod(mu)))
    tot = sum(a for _, a in alpha_all)
    for k, a in alpha_all:
        varphi[k] += a / tot
    return net.W @ varphi, varphi


@pytest.mark.parametrize("memory_size", [None, 97])
@pytest.mark.parametrize("shape", [(3, 8, 4, 4), (2, 11, 5, 3), (3, 6, 3, 3)])
def test_sparse_equals_dense_evaluation(shape, memory_size):
    n, m, p, l = shape
    cfg = TiledConfig(n, n_outputs=2, resolution=m, block=p, n_layers=l, lo=-1.0, hi=2.0,
                      memory_size=memory_size)
    net = TiledFCMAC(cfg)
    rng = np.random.default_rng(m * 10 + n)
    randomise(net, rng)
    for _ in range(20):
        x = rng.uniform(-1.3, 2.3, n)  # some outside the range: clipped to the edge fields
        y = net(x)
        y_d, varphi = dense_forward(net, x)
        np.testing.assert_allclose(y, y_d, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(net.last_phi, varphi, rtol=1e-12, atol=1e-15)
        assert np.count_nonzero(varphi) <= l  # exactly one field per layer (collisions merge)
        _, idx, _ = net.active
        assert len(set(idx // cfg.layer_size)) == l or memory_size is not None


def test_one_field_per_layer_and_local_generalisation():
    cfg = TiledConfig(2, resolution=16, block=4, n_layers=4)
    net = TiledFCMAC(cfg)
    x = np.array([0.40, 0.61])
    net(x)
    idx = net.active[1]
    assert np.all(idx // cfg.layer_size == np.arange(4))
    # a neighbour within one element shares most fields; a far input shares none
    net(x + 1.0 / 16)
    shared = len(set(idx) & set(net.active[1]))
    assert 1 <= shared < 4
    net(x + 0.5)
    assert not set(idx) & set(net.active[1])
    # the layers' shifts are floor(q p / l) elements
    np.testing.assert_array_equal(cfg._shifts, [0, 1, 2, 3])


@pytest.mark.parametrize("memory_size", [None, 53])
def test_gradients_against_finite_differences(memory_size):
    cfg = TiledConfig(3, n_outputs=2, resolution=12, block=4, n_layers=4,
                      memory_size=memory_size)
    net = TiledFCMAC(cfg)
    rng = np.random.default_rng(5)
    randomise(net, rng, w_scale=2.0)
    x = rng.uniform(0.05, 0.95, 3)
    dW, dc, ds = net.gradients(x)
    eps = 1e-6
    for name, G in (("W", dW), ("c", dc), ("sigma", ds)):
        arr = getattr(net, name)
        nz = np.argwhere(np.any(G != 0, axis=0)) if name != "W" else None
        if name == "W":
            entries = [(k,) for k in np.nonzero(G[0])[0]]
            assert len(entries) >= 2
        else:
            entries = [tuple(e) for e in nz]
            assert len(entries) == cfg.n_layers * cfg.n_inputs  # the active blocks only
        for e in entries:
            for o in range(cfg.n_outputs):
                full = (o,) + e if name == "W" else e
                old = arr[full]
                arr[full] = old + eps
                net._key = None
                yp = net(x)[o]
                arr[full] = old - eps
                net._key = None
                ym = net(x)[o]
                arr[full] = old
                net._key = None
                g = G[(o,) + e]
                assert (yp - ym) / (2 * eps) == pytest.approx(g, rel=1e-5, abs=1e-8)
    # and nothing outside the active fields: perturbing an inactive block changes nothing
    inactive = np.argwhere(np.all(dc == 0, axis=0))[0]
    y0 = net(x)
    net.c[tuple(inactive)] += 0.1
    net._key = None
    np.testing.assert_array_equal(net(x), y0)


DTS = (4e-3, 2e-3, 1e-3)


def lyapunov_residuals(cfg, state, x, r, W0, c0, b0, sign):
    """Change of the parameter part of V (4.22)/(4.33), with K_c = k_c h^2 and
    K_b = k_b h^2, minus its first order 2 dt r'(W~ varphi + dy/dc c~ + dy/dsigma b~)."""
    net = TiledFCMAC(cfg)
    net.load_state_dict(state)
    dW, dc, ds = net.gradients(x)
    first = 2.0 * (r @ (dW * (net.W - W0)).sum(axis=1))
    full = cfg.law == "full"
    h2 = cfg.block_width**2
    if full:
        first += 2.0 * (r @ (dc * (net.c - c0)).reshape(len(r), -1).sum(axis=1))
        first += 2.0 * (r @ (ds * (net.sigma - b0)).reshape(len(r), -1).sum(axis=1))

    def V(n_):
        v = np.sum((n_.W - W0) ** 2) / cfg.k_w
        if full:
            v += np.sum((n_.c - c0) ** 2) / (cfg.k_c * h2)
            v += np.sum((n_.sigma - b0) ** 2) / (cfg.k_b * h2)
        return v

    v0 = V(net)
    out = []
    for dt in DTS:
        net.load_state_dict(state)
        net.learn(x, r, dt, _sign=sign)
        out.append(V(net) - v0 - dt * first)
    return np.array(out), first


def identity_holds(res, first):
    ratios = res[1:] / res[:-1]
    return bool(np.all(np.abs(ratios - 0.25) < 0.02) and abs(res[-1]) < 0.1 * abs(first) * DTS[-1])


@pytest.mark.parametrize("law", ["weights", "full"])
@pytest.mark.parametrize("seed", range(3))
def test_lyapunov_identity_with_the_derived_sign_and_not_the_printed_one(law, seed):
    cfg = TiledConfig(5, n_outputs=2, resolution=16, block=8, n_layers=8, law=law,
                      k_c=0.5, k_b=0.5)
    net = TiledFCMAC(cfg)
    rng = np.random.default_rng(40 + seed)
    randomise(net, rng, w_scale=2.0)
    state = net.state_dict()
    W0 = net.W + rng.normal(0.0, 1.0, net.W.shape) * (net.W != 0)
    c0 = net.c + rng.normal(0.0, 0.02, net.c.shape)
    b0 = net.sigma + rng.normal(0.0, 0.02, net.sigma.shape)
    x, r = rng.uniform(0.02, 0.98, 5), rng.normal(0.0, 1.0, 2)
    res, first = lyapunov_residuals(cfg, state, x, r, W0, c0, b0, +1.0)
    assert abs(first) > 1e-2
    assert identity_holds(res, first)
    flip, _ = lyapunov_residuals(cfg, state, x, r, W0, c0, b0, -1.0)
    assert not identity_holds(flip, first)
    # the printed sign doubles the cross term instead of cancelling it: V is quadratic and
    # the step linear in dt, so V(+) - V(-) is exactly 2 dt times the first order
    np.testing.assert_allclose(flip - res, -2.0 * np.array(DTS) * first, rtol=1e-6)
    if law == "weights":  # Euler's remainder, exactly dt^2 k_w |r|^2 |varphi|^2
        net.load_state_dict(state)
        net(x)
        phi2 = float(net.last_phi @ net.last_phi)
        np.testing.assert_allclose(res, np.square(DTS) * cfg.k_w * (r @ r) * phi2, rtol=1e-6)


@pytest.mark.parametrize("law", ["weights", "full"])
def test_learn_touches_only_the_active_fields(law):
    cfg = TiledConfig(3, resolution=16, block=4, n_layers=4, law=law)
    net = TiledFCMAC(cfg)
    rng = np.random.default_rng(2)
    randomise(net, rng)
    before = net.state_dict()
    x = rng.uniform(0.1, 0.9, 3)
    net(x)
    blk, idx, _ = net.active
    net.learn(x, [0.8], 0.01)
    changed_w = np.nonzero(net.W[0] != before["W"][0])[0]
    assert set(changed_w) == set(idx)
    changed_c = {tuple(e) for e in np.argwhere(net.c != before["c"])}
    active = {(q, j, blk[q, j]) for q in range(4) for j in range(3)}
    assert changed_c == (active if law == "full" else set())


@pytest.mark.parametrize("law", ["weights", "full"])
def test_learning_reduces_the_approximation_error_of_a_smooth_function(law):
    cfg = TiledConfig(2, resolution=16, block=4, n_layers=4, law=law, k_w=50.0)
    net = TiledFCMAC(cfg)
    rng = np.random.default_rng(0)

    def f(x):
        return np.sin(2 * np.pi * x[..., 0]) + (x[..., 1] - 0.5) ** 2

    test = rng.uniform(0, 1, (300, 2))

    def rms():
        return float(np.sqrt(np.mean([(net(x)[0] - f(x)) ** 2 for x in test])))

    e0 = rms()
    for _ in range(6000):
        x = rng.uniform(0, 1, 2)
        net.learn(x, [f(x) - net(x)[0]], 0.01)
    e1 = rms()
    assert e1 < 0.15 * e0 and e1 < 0.12


def test_compiled_kernels_agree_with_their_source():
    k = _tiled.KERNELS["step"]
    if not hasattr(k, "py_func"):
        pytest.skip("Numba not active")
    cfg = TiledConfig(5, n_outputs=1, resolution=32, block=8, n_layers=8, memory_size=4099)
    a, b = TiledFCMAC(cfg), TiledFCMAC(cfg)
    rng = np.random.default_rng(3)
    randomise(a, rng)
    b.load_state_dict(a.state_dict())
    geo = a._geom
    kw, kc, kb, smin, full = a._gains
    bufs = [(np.zeros((8, 5), np.int64), np.zeros(8, np.int64), np.zeros(8), np.zeros(1),
             np.zeros((2, 8, 5))) for _ in range(2)]
    for _ in range(200):
        s = rng.uniform(-0.1, 1.1, 5)
        r = rng.normal(0, 1, 1)
        for net, fn, buf in ((a, k, bufs[0]), (b, k.py_func, bufs[1])):
            assert fn(net.W, net.c, net.sigma, s.copy(), r, 0.01, *geo, *buf, kw, kc, kb, smin,
                      full)
        np.testing.assert_allclose(bufs[0][3], bufs[1][3], rtol=1e-12, atol=1e-13)
        np.testing.assert_array_equal(bufs[0][1], bufs[1][1])
    for name in ("W", "c", "sigma"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-11, atol=1e-13)


def test_state_reset_and_errors():
    cfg = TiledConfig(3, resolution=8, block=4, n_layers=4)
    net = TiledFCMAC(cfg)
    x = np.array([0.2, 0.5, 0.9])
    net.learn(x, [1.0], 0.01)
    st = net.state_dict()
    assert net.norms()["W"] > 0
    net.reset()
    assert net.norms()["W"] == 0 and net(x)[0] == 0
    net.load_state_dict(st)
    assert net(x)[0] > 0
    with pytest.raises(ValueError, match="'W' must be finite of shape"):
        net.load_state_dict({**st, "W": st["W"][:, :3]})
    with pytest.raises(ValueError, match="unknown key 'V'"):
        net.load_state_dict({**st, "V": st["W"]})
    with pytest.raises(ValueError, match="must be finite"):
        net(np.array([0.1, np.nan, 0.2]))
    with pytest.raises(ValueError, match="shape"):
        net(np.zeros(4))
    with pytest.raises(ValueError, match="n_layers must be <= block"):
        TiledConfig(3, block=4, n_layers=5)
    with pytest.raises(ValueError, match="block must be an integer >= 3"):
        TiledConfig(3, block=2, n_layers=2)
    with pytest.raises(ValueError, match="set memory_size to hash"):
        TiledConfig(5, resolution=256, block=4, n_layers=4)
    assert TiledConfig(5, resolution=256, block=4, n_layers=4, memory_size=1 << 16).n_weights == 65536
