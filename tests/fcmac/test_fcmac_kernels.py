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


@pytest.mark.parametrize("law", ["weights", "full"])
@pytest.mark.parametrize("robust", [0, 1, 3])
def test_flat_kernels_read_and_write_only_their_block_at_an_offset(law, robust):
    """The offset forms the compiled laws call (a network stored flat in a longer buffer,
    inputs, outputs and firing strengths at offsets) give what the 2-D kernels give, touch
    nothing outside their block, and return the new c's and sigma's sums of squares as a
    norm sums them."""
    import math

    from cranectl.control._kernels import _norm_at
    from cranectl.fcmac._kernels import net_forward, net_update

    fwd, upd = KERNELS
    rng = np.random.default_rng(5)
    P, L, n, o = 2, 7, 3, 5
    for _ in range(20):
        W = rng.normal(0.0, 1.0, (P, L))
        c = rng.uniform(0.0, 1.0, (L, n))
        sg = rng.uniform(0.05, 0.4, (L, n))
        iv = 1.0 / sg
        s = rng.uniform(-0.1, 1.1, n)
        r = rng.normal(0.0, 1.0, P)
        block = np.concatenate([W.ravel(), c.ravel(), sg.ravel(), iv.ravel()])
        A = np.concatenate([rng.normal(size=o), block, rng.normal(size=4)])
        A0 = A.copy()
        xin = np.r_[9.0, 9.0, s]
        y = np.full(P + 2, np.nan)
        phi = np.full(L + 5, np.nan)
        assert net_forward(A, o, P, L, n, xin, 2, y, 1, phi, 3)
        y2, phi2 = np.empty(P), np.empty(L)
        assert fwd(W, c, sg, s, y2, phi2)
        np.testing.assert_array_equal(y[1:1 + P], y2)
        np.testing.assert_array_equal(phi[3:3 + L], phi2)
        assert np.isnan(y[[0, -1]]).all() and np.isnan(phi[[0, 1, 2, -2, -1]]).all()
        np.testing.assert_allclose(phi2.sum(), 1.0, rtol=1e-12)
        # the update, with sigma_min binding for some widths
        args = (0.01, 40.0, 5.0, 5.0, 0.2, law == "full", robust, 0.5, 0.0, 1.5)
        B = np.full_like(A, np.nan)
        qc, qg = net_update(A, o, B, P, L, n, xin, 2, np.r_[0.0, r], 1, args[0], y, 1, phi, 3,
                            *args[1:])
        np.testing.assert_array_equal(A, A0)
        assert np.isnan(B[:o]).all() and np.isnan(B[o + block.size:]).all()
        Wn, cn, sn, ivn = (np.empty_like(W), np.empty_like(c), np.empty_like(sg),
                           np.empty_like(sg))
        upd(W, c, sg, iv, s, r, args[0], y2, phi2, *args[1:], Wn, cn, sn, ivn)
        np.testing.assert_array_equal(B[o:o + block.size],
                                      np.concatenate([Wn.ravel(), cn.ravel(), sn.ravel(),
                                                      ivn.ravel()]))
        co = o + P * L
        assert math.sqrt(qc) == _norm_at(B, co, co + L * n)
        assert math.sqrt(qg) == _norm_at(B, co + L * n, co + 2 * L * n)
        if law == "full":
            assert (sn == 0.2).any() and (sn > 0.2).any()  # the floor bound for some


def test_the_networks_hand_their_kernels_writable_arrays():
    """What a network hands out is read-only (``last_phi``, ``last_active``, a bound
    network's parameters), and so may be what a caller hands in, but the arrays a network
    gives its kernels are writable: a read-only array is another specialization of a
    kernel, compiled a second time beside the one the compiled laws use. Only what this
    test compiles is looked at (other tests in this process may have compiled others)."""
    from numba import types

    from cranectl.control.pd_fcmac import PDFCMAC
    from cranectl.fcmac import AlbusCMAC, AlbusConfig
    from cranectl.fcmac import _kernels as K
    from cranectl.reference import RefSample

    kernels = (K.forward_kernel, K.update_kernel, K.albus_forward, K.albus_learn)
    before = [set(k.signatures) for k in kernels]
    net = FCMAC(FCMACConfig(2, n_rules=5, lo=-1.0, hi=1.0, law="full"), seed=0)
    albus = AlbusCMAC(AlbusConfig(2, lo=-1.0, hi=1.0))
    r = np.array([0.3])
    r.flags.writeable = False  # a caller's read-only error
    for x in ([0.1, -0.2], [0.3, 0.4]):
        for m in (net, albus):
            m(np.array(x))  # a forward pass, then a step from its cached result
            m.learn(np.array(x), r, 0.01)
    assert not net.last_phi.flags.writeable and not albus.last_active.flags.writeable
    # networks bound to a controller's fused state: their parameters are read-only views
    pd = PDFCMAC(ts=0.01)
    q = np.r_[0.1, 0.2, 0.0, 0.0, 0.6]
    x = np.zeros(10)
    x[4] = 0.6
    pd(0.0, x, RefSample(q, np.zeros(5), np.zeros(5)))
    bound = pd.nets[0]
    assert not bound.params.W.flags.writeable
    z = np.zeros(bound.config.n_inputs)
    bound(z)
    bound.learn(z, r, 0.01)
    for k, old in zip(kernels, before):
        for sig in set(k.signatures) - old:
            assert all(t.mutable for t in sig if isinstance(t, types.Array)), (k, sig)
