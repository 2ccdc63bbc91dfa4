"""The fuzzy CMAC's forward pass and gradients (eqs. 4.4, 4.5, 4.18, and under 4.29)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranectl.fcmac import (
    FCMAC,
    FCMACConfig,
    FCMACParams,
    forward,
    gradients,
    init_params,
    scale,
)

from ._support import random_params


def naive_phi(params, s):
    """The printed form phi_i = z_i / sum_k z_k, z_i = prod_j mu_ij (4.18)."""
    mu = np.exp(-(((s - params.c) / params.sigma) ** 2))
    z = mu.prod(axis=1)
    return z / z.sum(), z


CFG5 = FCMACConfig(5, n_outputs=2)
PARAMS5 = random_params(CFG5, np.random.default_rng(7))


# ------------------------------------------------------------------ normalisation


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False),
        min_size=5,
        max_size=5,
    )
)
def test_phi_is_a_partition_of_unity(s):
    y, phi = forward(PARAMS5, np.array(s))
    assert np.all(np.isfinite(phi)) and np.all(np.isfinite(y))
    assert np.all(phi >= 0.0) and np.all(phi <= 1.0)
    assert phi.sum() == pytest.approx(1.0, abs=1e-12)
    # y is a convex combination of each output's weights
    assert np.all(y <= PARAMS5.W.max(axis=1) + 1e-12)
    assert np.all(y >= PARAMS5.W.min(axis=1) - 1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_phi_where_every_firing_strength_underflows(seed):
    rng = np.random.default_rng(seed)
    params = random_params(CFG5, rng)
    for scale_ in (30.0, 1e3, 1e8, 1e200):
        s = rng.choice([-1.0, 1.0], 5) * scale_ * rng.uniform(1.0, 2.0, 5)
        with np.errstate(all="ignore"):
            _, z = naive_phi(params, s)
        assert np.all(z == 0.0), "this input was meant to underflow every z_i"
        y, phi = forward(params, s)
        assert np.all(np.isfinite(phi)) and np.all(np.isfinite(y))
        assert np.all((phi >= 0.0) & (phi <= 1.0))
        assert phi.sum() == pytest.approx(1.0, abs=1e-12)
    for s in (np.full(5, np.inf), np.array([-np.inf, 0.5, 0.5, 0.5, 0.5])):
        y, phi = forward(params, s)
        assert phi.sum() == pytest.approx(1.0, abs=1e-12) and np.all(np.isfinite(y))


def test_nan_input_raises():
    with pytest.raises(ValueError, match="finite"):
        forward(PARAMS5, np.array([0.5, np.nan, 0.5, 0.5, 0.5]))


@pytest.mark.parametrize("seed", range(5))
def test_phi_equals_the_printed_normalisation_where_defined(seed):
    rng = np.random.default_rng(seed)
    params = random_params(CFG5, rng)
    for s in rng.uniform(-0.5, 1.5, (50, 5)):
        _, phi = forward(params, s)
        ref, _ = naive_phi(params, s)
        np.testing.assert_allclose(phi, ref, rtol=1e-12, atol=1e-15)


def test_batch_forward_matches_single():
    rng = np.random.default_rng(3)
    S = rng.uniform(-1, 2, (40, 5))
    yb, phib = forward(PARAMS5, S)
    assert yb.shape == (40, 2) and phib.shape == (40, CFG5.n_rules)
    for k, s in enumerate(S):
        y, phi = forward(PARAMS5, s)
        np.testing.assert_allclose(yb[k], y, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(phib[k], phi, rtol=1e-13, atol=1e-15)


# ------------------------------------------------------------------ smoothness


def directional_derivative(params, s, v):
    """dy/dt along s + t v from the analytic gradients: dy/ds_j = -sum_i dy/dc_ij."""
    _, dy_dc, _ = gradients(params, s)
    return -(dy_dc.sum(axis=1) @ v)


@pytest.mark.parametrize("seed", range(4))
def test_output_is_smooth_along_lines(seed):
    rng = np.random.default_rng(seed)
    cfg = FCMACConfig(5, sigma_min=0.05)
    params = random_params(cfg, rng, w_scale=3.0, sigma_lo=cfg.sigma_min)
    a, b = rng.uniform(-0.5, 1.5, 5), rng.uniform(-0.5, 1.5, 5)
    v = b - a
    jumps = []
    for N in (2000, 4000):
        t = np.linspace(0.0, 1.0, N + 1)
        y, _ = forward(params, a + t[:, None] * v)
        y = y[:, 0]
        assert np.all(np.isfinite(y))
        h = t[1] - t[0]
        fd = np.diff(y) / h
        # Bound on |dy/dt|: |w_i - y| <= max W - min W, and
        # |d log z_i/dt| <= 2 sum_j |v_j| |s_j - c_ij| / sigma_ij^2 on the segment.
        far = np.maximum(np.abs(a - params.c), np.abs(b - params.c))  # (L, n)
        bound = np.ptp(params.W) * 2.0 * np.max((np.abs(v) * far / params.sigma**2).sum(1))
        assert np.max(np.abs(fd)) <= bound
        jumps.append(np.max(np.abs(np.diff(y))))
        # the difference quotient converges to the analytic derivative at midpoints
        mid = a + (t[:-1, None] + h / 2) * v
        ana = np.array([directional_derivative(params, m, v)[0] for m in mid[::50]])
        np.testing.assert_allclose(fd[::50], ana, rtol=1e-4, atol=1e-6 * bound)
    # continuity (Lipschitz): halving the grid step halves the largest jump
    assert jumps[1] == pytest.approx(jumps[0] / 2, rel=0.05)


# ------------------------------------------------------------------ gradients


def central_fd(fun, x, h):
    g = np.zeros(x.shape + fun(x).shape)
    for idx in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[idx] += h
        xm[idx] -= h
        g[idx] = (fun(xp) - fun(xm)) / (2 * h)
    return np.moveaxis(g, -1, 0)  # output index first: (P, *x.shape)


def assert_rel(ana, fd, rel=1e-6):
    scale_ = max(np.max(np.abs(fd)), 1e-300)
    err = np.max(np.abs(ana - fd)) / scale_
    assert err <= rel, f"max |analytic - fd| / max |fd| = {err:.2e}"


@pytest.mark.parametrize("seed", range(6))
def test_gradients_match_central_differences(seed):
    rng = np.random.default_rng(seed)
    cfg = FCMACConfig(4, n_outputs=2, n_rules=7)
    p = random_params(cfg, rng, w_scale=2.0, sigma_lo=0.3)
    s = rng.uniform(-0.3, 1.3, 4)
    dW, dc, dsig = gradients(p, s)
    assert dW.shape == (2, 7) and dc.shape == (2, 7, 4) and dsig.shape == (2, 7, 4)

    def y_of(W=p.W, c=p.c, sigma=p.sigma):
        return forward(FCMACParams(W, c, sigma), s)[0]

    h = 1e-5
    fd_W = central_fd(lambda W: y_of(W=W), p.W, h)  # (P, P, L): d y_p / d w_qi
    for q in range(2):
        np.testing.assert_allclose(fd_W[q, q], dW[q], rtol=1e-8, atol=1e-10)
        for other in set(range(2)) - {q}:
            np.testing.assert_allclose(fd_W[q, other], 0.0, atol=1e-10)
    assert_rel(dc, central_fd(lambda c: y_of(c=c), p.c, h))
    assert_rel(dsig, central_fd(lambda sg: y_of(sigma=sg), p.sigma, h))


# ------------------------------------------------------------------ the object


def test_scale_maps_the_range_onto_the_unit_box():
    cfg = FCMACConfig(3, lo=(-2.0, 0.0, 10.0), hi=(2.0, 0.5, 20.0))
    np.testing.assert_allclose(scale(cfg, cfg.lo), 0.0)
    np.testing.assert_allclose(scale(cfg, cfg.hi), 1.0)
    np.testing.assert_allclose(scale(cfg, [0.0, 0.25, 15.0]), 0.5)
    np.testing.assert_allclose(scale(cfg, [4.0, -0.5, 0.0]), [1.5, -1.0, -1.0])


def test_init_is_the_chapters_uniform_draw():
    cfg = FCMACConfig(5, n_rules=400, sigma_min=0.05)
    p = init_params(cfg, seed=11)
    assert np.all(p.W == 0.0)
    assert np.all((p.c > 0) & (p.c < 1))
    assert np.all((p.sigma >= cfg.sigma_min) & (p.sigma < 1))
    assert abs(p.c.mean() - 0.5) < 0.02 and abs(p.sigma.mean() - 0.5) < 0.03
    q = init_params(FCMACConfig(5, n_rules=10, init="fixed_width", init_width=0.4), 0)
    assert np.all(q.sigma == 0.4)


def train(net, n_steps, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n_steps):
        x = rng.uniform(-1, 1, net.config.n_inputs)
        y = net(x)
        net.learn(x, np.sin(3 * x[:1]) - y, 0.01)


def test_same_seed_same_network_and_different_seeds_differ():
    cfg = FCMACConfig(5, lo=-1.0, hi=1.0, law="full", k_c=1.0, k_b=1.0)
    a, b, c = FCMAC(cfg, seed=3), FCMAC(cfg, seed=3), FCMAC(cfg, seed=4)
    for net in (a, b, c):
        train(net, 300, seed=0)
    X = np.random.default_rng(1).uniform(-1, 1, (50, 5))
    np.testing.assert_array_equal(a(X), b(X))
    for name in ("W", "c", "sigma"):
        np.testing.assert_array_equal(getattr(a.params, name), getattr(b.params, name))
    assert np.max(np.abs(a(X) - c(X))) > 1e-3
    assert not np.allclose(a.params.c, c.params.c)


def test_reset_returns_to_the_seeded_init():
    cfg = FCMACConfig(3, law="full")
    net = FCMAC(cfg, seed=5)
    p0 = net.params
    train(net, 50, seed=2)
    assert net.norms()["W"] > 0
    net.reset()
    for name in ("W", "c", "sigma"):
        np.testing.assert_array_equal(getattr(net.params, name), getattr(p0, name))
    assert net.norms() == {
        "W": 0.0,
        "c": float(np.linalg.norm(p0.c)),
        "sigma": float(np.linalg.norm(p0.sigma)),
    }


def test_learn_after_call_equals_learn_alone():
    """The forward cache used by learn() changes nothing, even if the caller edits y."""
    cfg = FCMACConfig(5, law="full", k_c=1.0, k_b=1.0)
    a, b = FCMAC(cfg, 1), FCMAC(cfg, 1)
    rng = np.random.default_rng(0)
    for _ in range(100):
        x, r = rng.uniform(0, 1, 5), rng.normal(size=1)
        y = a(x)
        y *= -5.0  # must not leak into the update
        a.learn(x, r, 0.01)
        b.learn(x, r, 0.01)
        np.testing.assert_array_equal(a.last_phi, b.last_phi)
    for name in ("W", "c", "sigma"):
        np.testing.assert_array_equal(getattr(a.params, name), getattr(b.params, name))


def test_call_shapes_and_last_phi():
    cfg = FCMACConfig(3, n_outputs=2)
    net = FCMAC(cfg)
    y = net([0.1, 0.2, 0.3])
    assert y.shape == (2,) and net.last_phi.shape == (20,)
    assert net.last_phi.sum() == pytest.approx(1.0)
    assert net(np.zeros((7, 3))).shape == (7, 2)
