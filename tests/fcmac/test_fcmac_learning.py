"""The learning laws (Theorems 4.1 and 4.2, eqs. 4.19 and 4.32, derived signs), the
width floor, the robust modifications, and online function approximation."""

import numpy as np
import pytest

from cranectl.fcmac import (
    FCMAC,
    AlbusCMAC,
    AlbusConfig,
    FCMACConfig,
    forward,
    gradients,
    update,
)

from ._support import random_params

# ------------------------------------------------------------------ Lyapunov identity

DTS = (4e-3, 2e-3, 1e-3)


def lyapunov_residuals(config, params, s, r, W0, sign, c0=None, b0=None):
    """Per-step change of the parameter part of V (4.22)/(4.33) minus its first order.

    With W~ = W - W0, the law must give, for every dt,
        Delta tr(W~' K_w^-1 W~) = 2 dt r' W~ phi + O(dt^2),
    cancelling the cross term -2 r' W~ Phi of (4.24) (and, for law "full", the centre
    and width terms -2 r' Psi C~ I, -2 r' Psi B~ I of (4.35), linearised).
    """
    _, phi = forward(params, s)
    _, dy_dc, dy_ds = gradients(params, s)
    Wt = params.W - W0
    first = 2.0 * r @ Wt @ phi  # per unit dt
    full = config.law == "full"
    if full:
        first += 2.0 * np.einsum("p,pij,ij->", r, dy_dc, params.c - c0)
        first += 2.0 * np.einsum("p,pij,ij->", r, dy_ds, params.sigma - b0)

    def V(p):
        v = np.sum((p.W - W0) ** 2) / config.k_w
        if full:
            v += np.sum((p.c - c0) ** 2) / config.k_c + np.sum((p.sigma - b0) ** 2) / config.k_b
        return v

    out = []
    for dt in DTS:
        new = update(config, params, s, r, dt, _sign=sign)
        out.append((V(new) - V(params)) - dt * first)
    return np.array(out), first


def identity_holds(residuals, first):
    """Residual O(dt^2): it shrinks 4x per halving of dt, and at the smallest dt it is a
    small fraction of the first-order term ``dt * first``."""
    ratios = residuals[1:] / residuals[:-1]
    small = abs(residuals[-1]) < 0.1 * abs(first) * DTS[-1]
    return bool(np.all(np.abs(ratios - 0.25) < 0.02) and small)


@pytest.mark.parametrize("seed", range(5))
def test_weights_law_cancels_the_lyapunov_cross_term(seed):
    rng = np.random.default_rng(seed)
    cfg = FCMACConfig(5, n_outputs=3, law="weights", k_w=10.0)
    p = random_params(cfg, rng, sigma_lo=0.3)
    W0 = rng.normal(0.0, 1.0, p.W.shape)
    s, r = rng.uniform(0, 1, 5), rng.normal(0, 1, 3)
    res, first = lyapunov_residuals(cfg, p, s, r, W0, sign=+1.0)
    assert abs(first) > 1e-2  # the cross term is really there to cancel
    assert identity_holds(res, first)
    # for the weights law the remainder is exactly dt^2 k_w |r|^2 |phi|^2 (Euler)
    _, phi = forward(p, s)
    np.testing.assert_allclose(res, np.square(DTS) * cfg.k_w * (r @ r) * (phi @ phi), rtol=1e-6)
    # the printed sign of (4.32) does NOT satisfy it: the cross term doubles instead
    res_flip, _ = lyapunov_residuals(cfg, p, s, r, W0, sign=-1.0)
    assert not identity_holds(res_flip, first)
    np.testing.assert_allclose(res_flip, -2.0 * np.array(DTS) * first, rtol=1e-2)


@pytest.mark.parametrize("seed", range(5))
def test_full_law_cancels_the_lyapunov_cross_terms(seed):
    rng = np.random.default_rng(100 + seed)
    cfg = FCMACConfig(3, n_outputs=2, n_rules=8, law="full", k_w=10.0, k_c=0.5, k_b=0.5)
    p = random_params(cfg, rng, w_scale=2.0, sigma_lo=0.3)
    W0 = rng.normal(0.0, 1.0, p.W.shape)
    c0 = p.c + rng.normal(0.0, 0.1, p.c.shape)
    b0 = p.sigma + rng.normal(0.0, 0.1, p.sigma.shape)
    s, r = rng.uniform(0, 1, 3), rng.normal(0, 1, 2)
    res, first = lyapunov_residuals(cfg, p, s, r, W0, +1.0, c0, b0)
    assert abs(first) > 1e-2
    assert identity_holds(res, first)
    res_flip, _ = lyapunov_residuals(cfg, p, s, r, W0, -1.0, c0, b0)
    assert not identity_holds(res_flip, first)


# ------------------------------------------------------------------ gradient flow


@pytest.mark.parametrize("seed", range(5))
def test_full_law_output_change_is_the_gradient_flow(seed):
    """y(after) - y(before) = dt r (k_w |phi|^2 + k_c |dy/dc|^2 + k_b |dy/dsigma|^2) + O(dt^2)."""
    rng = np.random.default_rng(200 + seed)
    cfg = FCMACConfig(5, n_outputs=1, law="full", k_w=10.0, k_c=0.3, k_b=0.2)
    p = random_params(cfg, rng, w_scale=2.0, sigma_lo=0.3)
    s, r = rng.uniform(0, 1, 5), rng.normal(0, 1, 1)
    y0, phi = forward(p, s)
    _, dy_dc, dy_ds = gradients(p, s)
    rate = cfg.k_w * phi @ phi + cfg.k_c * np.sum(dy_dc**2) + cfg.k_b * np.sum(dy_ds**2)
    resid = []
    for dt in DTS:
        dy = forward(update(cfg, p, s, r, dt), s)[0] - y0
        pred = dt * r * rate
        assert np.sign(dy[0]) == np.sign(r[0])
        assert abs(dy[0] - pred[0]) < 1e-2 * abs(pred[0])
        resid.append(dy[0] - pred[0])
        dy_flip = forward(update(cfg, p, s, r, dt, _sign=-1.0), s)[0] - y0
        assert np.sign(dy_flip[0]) == -np.sign(r[0])  # the flipped law climbs the error
    ratios = np.array(resid[1:]) / np.array(resid[:-1])
    np.testing.assert_allclose(ratios, 0.25, atol=0.03)
    # the premise terms are a real part of the rate (not just k_w |phi|^2)
    assert rate > 1.05 * cfg.k_w * phi @ phi


def test_weights_law_output_change_is_exact():
    rng = np.random.default_rng(3)
    cfg = FCMACConfig(5, n_outputs=2, law="weights")
    p = random_params(cfg, rng, sigma_lo=0.3)
    s, r, dt = rng.uniform(0, 1, 5), rng.normal(0, 1, 2), 0.01
    y0, phi = forward(p, s)
    y1, _ = forward(update(cfg, p, s, r, dt), s)
    np.testing.assert_allclose(y1 - y0, dt * cfg.k_w * (phi @ phi) * r, rtol=1e-12)


@pytest.mark.parametrize("law", ["weights", "full"])
def test_update_is_pure_and_premises_follow_the_law(law):
    rng = np.random.default_rng(4)
    cfg = FCMACConfig(5, law=law)
    p = random_params(cfg, rng, sigma_lo=0.3)
    copy = p.copy()
    new = update(cfg, p, rng.uniform(0, 1, 5), [0.7], 0.01)
    for name in ("W", "c", "sigma"):
        np.testing.assert_array_equal(getattr(p, name), getattr(copy, name))
    assert not np.array_equal(new.W, p.W)
    moved = not np.array_equal(new.c, p.c) and not np.array_equal(new.sigma, p.sigma)
    assert moved == (law == "full")


# ------------------------------------------------------------------ floors and robustness


def test_widths_never_fall_below_the_floor():
    rng = np.random.default_rng(5)
    cfg = FCMACConfig(5, law="full", k_c=1.0, k_b=1.0, sigma_min=0.05)
    net = FCMAC(cfg, seed=0)
    touched = False
    for _ in range(3000):
        x = rng.uniform(-0.5, 1.5, 5)
        net(x)
        net.learn(x, rng.choice([-1.0, 1.0], 1) * 1e3, 0.01)
        sig = net.params.sigma
        assert np.all(np.isfinite(sig)) and sig.min() >= cfg.sigma_min
        touched |= bool(np.any(sig == cfg.sigma_min))
        assert np.all(np.isfinite(net.params.W)) and np.all(np.isfinite(net.params.c))
    assert touched, "the floor was never needed: the test did not exercise it"


def drive(cfg, steps, rng_seed, r_mean=1.0, r_scale=1e-3):
    rng = np.random.default_rng(rng_seed)
    net = FCMAC(cfg, seed=0)
    norms = []
    for _ in range(steps):
        x = rng.uniform(0, 1, cfg.n_inputs)
        net.learn(x, r_mean + r_scale * rng.normal(size=cfg.n_outputs), 0.01)
        norms.append(net.norms()["W"])
    return net, np.array(norms)


def test_sigma_modification_bounds_the_weights():
    base = {"n_inputs": 3, "n_outputs": 2, "law": "weights", "k_w": 10.0}
    r_max = 1.0 + 5e-1 * 5  # |r_p| bound of the drive below (mean 1, noise 0.5, 5 sd)
    sm = 0.5
    _, n_sig = drive(FCMACConfig(**base, robust="sigma", sigma_mod=sm), 4000, 0, 1.0, 0.5)
    _, n_none = drive(FCMACConfig(**base), 4000, 0, 1.0, 0.5)
    # W_{k+1} = (1 - k_w dt sm) W_k + k_w dt r phi': |W| <= sqrt(P) r_max |phi| / sm
    bound = np.sqrt(2) * r_max / sm
    assert n_sig.max() <= bound
    assert n_sig[-1] == pytest.approx(n_sig[-500], rel=0.1)  # settled, not drifting
    assert n_none[-1] > 10 * bound  # without it the same drive makes W drift


def test_dead_zone_freezes_inside_and_learns_outside():
    cfg = FCMACConfig(5, law="full", robust="deadzone", deadzone=0.2)
    rng = np.random.default_rng(6)
    net = FCMAC(cfg)
    p0 = net.params
    for _ in range(200):
        x = rng.uniform(0, 1, 5)
        net.learn(x, rng.uniform(-0.199, 0.199, 1), 0.01)
    assert net.params is p0
    net.learn(rng.uniform(0, 1, 5), [0.21], 0.01)
    assert not np.array_equal(net.params.W, p0.W)
    # norm over outputs, not per component
    cfg2 = FCMACConfig(5, n_outputs=2, robust="deadzone", deadzone=0.2)
    p = FCMAC(cfg2).params
    assert update(cfg2, p, np.full(5, 0.5), [0.14, 0.14], 0.01) is p  # |r| = 0.198
    assert update(cfg2, p, np.full(5, 0.5), [0.15, 0.15], 0.01) is not p  # |r| = 0.212


def test_projection_keeps_the_weights_in_the_ball():
    w_max = 3.0
    base = {"n_inputs": 3, "law": "full", "k_c": 0.5, "k_b": 0.5}
    _, n_proj = drive(FCMACConfig(**base, robust="projection", w_max=w_max), 2000, 1, 1.0, 2.0)
    _, n_none = drive(FCMACConfig(**base), 2000, 1, 1.0, 2.0)
    assert n_proj.max() <= w_max * (1 + 1e-12)
    assert n_proj.max() >= 0.999 * w_max  # it reached the boundary and stayed on it
    assert n_none.max() > 2 * w_max  # the same drive leaves the ball without it


# ------------------------------------------------------------------ approximation


def f3(s):
    return np.sin(2 * s[..., 0]) * np.cos(s[..., 1]) + s[..., 1] * s[..., 2] - 0.5 * s[..., 2] ** 2


def f5(s):
    return (
        np.sin(s[..., 0] + 2 * s[..., 1]) * np.cos(s[..., 2])
        + s[..., 3] * s[..., 4]
        - 0.5 * s[..., 0] * s[..., 4]
    )


def online_rms(net, f, n, steps, dt, seed=1):
    """Online training on random samples with r = target - y; held-out RMS before/after."""
    rng = np.random.default_rng(seed)
    X_test = rng.uniform(0, 1, (1000, n))
    y_test = f(X_test)

    def rms():
        y = np.array([net(x)[0] for x in X_test])
        return float(np.sqrt(np.mean((y - y_test) ** 2)))

    before = rms()
    X = rng.uniform(0, 1, (steps, n))
    for x, t in zip(X, f(X)):
        net.learn(x, t - net(x), dt)
    return before, rms(), float(np.std(y_test))


# (network, input dim, steps, dt). Notes on the configurations:
# - law "full" uses the chapter's structure (20 rules, centres and widths drawn in (0,1)).
#   k_c = k_b = 1 rather than the default 0.1: the default is scaled for outputs of tens of
#   newtons (the premise gradients carry w - y); these targets are O(1).
# - law "weights" only adjusts W over fixed premises, so it can do no better than the
#   least-squares fit of its fixed basis: with 20 randomly drawn rules that fit leaves
#   about 0.5 of the target's spread in 5-D. The test gives it a basis that covers the
#   box (fixed widths 0.5 / 0.6; 20 rules in 3-D, 80 in 5-D).
# - the Albus CMAC needs coarse cells in 5-D to generalise from 30000 samples.
CASES = {
    "weights-3": (
        lambda: FCMAC(FCMACConfig(3, law="weights", init="fixed_width", init_width=0.5)),
        3, 20000, 0.05,
    ),
    "weights-5": (
        lambda: FCMAC(
            FCMACConfig(5, n_rules=80, law="weights", init="fixed_width", init_width=0.6)
        ),
        5, 40000, 0.1,
    ),
    "full-3": (lambda: FCMAC(FCMACConfig(3, law="full", k_c=1.0, k_b=1.0)), 3, 20000, 0.02),
    "full-5": (lambda: FCMAC(FCMACConfig(5, law="full", k_c=1.0, k_b=1.0)), 5, 20000, 0.02),
    "albus-3": (lambda: AlbusCMAC(AlbusConfig(3, resolution=4, n_tilings=8)), 3, 10000, 0.2),
    "albus-5": (lambda: AlbusCMAC(AlbusConfig(5, resolution=2, n_tilings=8)), 5, 30000, 0.2),
}


@pytest.mark.parametrize("case", list(CASES))
def test_online_learning_approximates_a_smooth_function(case):
    make, n, steps, dt = CASES[case]
    before, after, spread = online_rms(make(), f3 if n == 3 else f5, n, steps, dt)
    assert after <= before / 10
    # and it learned the shape, not only the mean (best constant: RMS = spread)
    assert after <= 0.35 * spread


@pytest.mark.parametrize("law", ["weights", "full"])
@pytest.mark.parametrize("robust", ["none", "sigma", "deadzone", "projection"])
def test_pure_update_and_compiled_learning_agree_in_every_mode(law, robust):
    """Two implementations of one law: the pure NumPy :func:`update` and the compiled
    step :meth:`FCMAC.learn` takes. Driven so that each robust mode acts (the projection
    binds, the dead zone freezes some steps), they give the same parameters."""
    from cranectl.fcmac._fcmac import scale

    cfg = FCMACConfig(4, n_outputs=2, law=law, robust=robust, k_w=20.0, k_c=0.5, k_b=0.5,
                      sigma_mod=0.3, deadzone=0.5, w_max=0.3)
    net = FCMAC(cfg, seed=2)
    p = net.params
    rng = np.random.default_rng(7)
    acted = 0
    for _ in range(60):
        x = rng.uniform(0, 1, 4)
        r = rng.normal(size=2) * 0.6
        p_next = update(cfg, p, scale(cfg, x), r, 0.01)
        net.learn(x, r, 0.01)
        np.testing.assert_allclose(net.params.W, p_next.W, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(net.params.c, p_next.c, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(net.params.sigma, p_next.sigma, rtol=1e-9, atol=1e-12)
        if robust == "deadzone":
            acted += p_next is p
        elif robust == "projection":
            acted += np.linalg.norm(p_next.W) >= 0.3 * (1 - 1e-12)
        else:
            acted += 1
        p = p_next
    assert acted >= 5, "the mode never acted: the agreement would prove little"
