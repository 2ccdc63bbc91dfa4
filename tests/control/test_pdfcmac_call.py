"""The PD + fuzzy CMAC controller's compiled call from Python keeps its state in flat
buffers between samples; the networks read it back only when asked. These tests hold
that bookkeeping to the law kernel itself, step by step and bitwise."""

import copy
import pickle

import numpy as np
import pytest

from cranectl.control import _kernels as K
from cranectl.control.pd_fcmac import PDFCMAC, make_networks
from cranectl.fcmac import FCMACParams
from cranectl.reference import Circle

REF = Circle(R_d=0.6)


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    xs = np.zeros((n, 10))
    xs[:, :2] = rng.uniform(-0.5, 0.5, (n, 2))
    xs[:, 2:4] = rng.uniform(-0.05, 0.05, (n, 2))
    xs[:, 4] = rng.uniform(0.5, 0.8, n)
    xs[:, 5:] = rng.normal(0.0, 0.1, (n, 5))
    return xs


def _ctrl(**kw):
    return PDFCMAC(networks=make_networks(law="full", k_w=50.0, seed=3), **kw)


class LawByHand:
    """The law kernel called directly on a state array carried by hand: the reference
    the controller object must equal (outputs, channels, state, firing strengths)."""

    def __init__(self, c):
        self.L, self.sel, self.p = c._fused
        self.s = c.kernel_state()
        self.names = c.log_names()
        self.learning = c.learning
        self.record = c.record

    def __call__(self, x, ref):
        s_new = np.empty_like(self.s)
        u, lg, phis = np.empty(3), np.empty(len(self.names)), np.empty(int(self.L.sum()))
        bad = K.pdfcmac_law(self.L, self.sel, self.p, self.s, s_new, x, ref.q, ref.qd,
                            self.learning, self.record, u, lg, phis, np.empty(K.FCMAC_WORK))
        assert bad == 0
        self.s = s_new
        return u, dict(zip(self.names, lg.tolist())), phis


def _net_state(c):
    """The networks' parameters as they read them back (W, c, sigma per network)."""
    return [(n.params.W.copy(), n.params.c.copy(), n.params.sigma.copy()) for n in c.nets]


def _split(s, c):
    out, o = [], 0
    for n in c.nets:
        L, m = n.config.n_rules, n.config.n_inputs
        out.append((s[o:o + L].reshape(1, L), s[o + L:o + L + L * m].reshape(L, m),
                    s[o + L + L * m:o + L + 2 * L * m].reshape(L, m)))
        o += L + 3 * L * m
    return out


@pytest.mark.parametrize("record", [False, True])
def test_every_step_equals_the_law_kernel_bitwise(record):
    """Outputs, log, learned state and firing strengths after each call are those of the
    law kernel on a state carried by hand, with learning switched off and on again."""
    c = _ctrl(record=record)
    assert c.fused
    ref = LawByHand(c)
    for k, x in enumerate(_states(40)):
        if k == 15:
            c.learning = ref.learning = False
        if k == 25:
            c.learning = ref.learning = True
        r = REF(0.01 * k)
        u = c(0.01 * k, x, r)
        u_ref, log_ref, phis_ref = ref(x, r)
        assert np.array_equal(u, u_ref)
        if k % 3 == 0:  # some steps' logs are never read: the next ones must still be right
            assert c.log == log_ref
        for (W, cc, sg), n in zip(_split(ref.s, c), c.nets):
            assert np.array_equal(n.params.W, W) and np.array_equal(n.params.c, cc) \
                and np.array_equal(n.params.sigma, sg)
        assert np.array_equal(np.concatenate([n.last_phi for n in c.nets]), phis_ref)
        assert np.array_equal(c.kernel_state(), ref.s)
    assert np.abs(c.nets[0].params.W).max() > 1e-3  # it learned: the comparison has content


def test_network_parameters_are_snapshots():
    """Parameters and firing strengths read from a network stay as they were while the
    controller goes on (the buffers they came from are reused)."""
    c = _ctrl()
    xs = _states(6)
    c(0.0, xs[0], REF(0.0))
    p, phi = c.nets[1].params, c.nets[1].last_phi
    kept = (p.W.copy(), p.c.copy(), p.sigma.copy(), phi.copy())
    for k in range(1, 6):
        c(0.01 * k, xs[k], REF(0.01 * k))
    assert all(np.array_equal(a, b) for a, b in zip((p.W, p.c, p.sigma, phi), kept))
    assert not np.array_equal(c.nets[1].params.W, kept[0])  # while the network moved on


def test_a_network_changed_by_hand_is_what_the_next_call_uses():
    """Resetting one network, or giving it parameters, between calls: the controller's
    next step starts from that network's new parameters (and the others' current)."""
    xs = _states(12)
    a, b = _ctrl(), _ctrl()
    for k in range(6):
        a(0.01 * k, xs[k], REF(0.01 * k))
        b(0.01 * k, xs[k], REF(0.01 * k))
    a.nets[0].reset()
    p = a.nets[2].params
    a.nets[2].params = FCMACParams(p.W + 1.0, p.c.copy(), p.sigma.copy())
    ref = LawByHand(b)  # b's state, with the same two changes made by hand
    s = ref.s.copy()
    n0 = b.nets[0]
    from cranectl.fcmac import init_params

    p0 = init_params(n0.config, n0.seed)
    L0 = n0.config.n_rules
    m0 = n0.config.n_inputs
    s[:L0] = p0.W.ravel()
    s[L0:L0 + L0 * m0] = p0.c.ravel()
    s[L0 + L0 * m0:L0 + 2 * L0 * m0] = p0.sigma.ravel()
    s[L0 + 2 * L0 * m0:L0 + 3 * L0 * m0] = 1.0 / p0.sigma.ravel()
    o2 = s.size - (20 + 3 * 20 * 3)
    s[o2:o2 + 20] += 1.0
    ref.s = s
    for k in range(6, 12):
        u = a(0.01 * k, xs[k], REF(0.01 * k))
        u_ref, log_ref, _ = ref(xs[k], REF(0.01 * k))
        assert np.array_equal(u, u_ref)
        assert a.log == log_ref


def test_a_refused_input_changes_nothing():
    """A NaN state raises ValueError and leaves the log, the parameters, the firing
    strengths and the following steps as they were."""
    xs = _states(8)
    a, b = _ctrl(), _ctrl()
    for k in range(4):
        a(0.01 * k, xs[k], REF(0.01 * k))
        b(0.01 * k, xs[k], REF(0.01 * k))
    a.log  # noqa: B018  (the one case: the log was read before the failure)
    log_a, params_a = dict(a.log), _net_state(a)
    bad = xs[4].copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        a(0.04, bad, REF(0.04))
    assert a.log == log_a
    assert all(all(np.array_equal(u, v) for u, v in zip(p, q))
               for p, q in zip(_net_state(a), params_a))
    assert np.array_equal(np.concatenate([n.last_phi for n in a.nets]),
                          np.concatenate([n.last_phi for n in b.nets]))
    with pytest.raises(ValueError, match="finite"):  # and without reading the log first
        b(0.04, bad, REF(0.04))
    assert b.log == log_a
    for k in range(4, 8):
        assert np.array_equal(a(0.01 * k, xs[k], REF(0.01 * k)), b(0.01 * k, xs[k], REF(0.01 * k)))
        assert a.log == b.log


def test_a_refused_input_after_a_network_was_changed_keeps_the_log():
    """The step that finds a network changed by hand, and refuses its input, leaves the
    previous channels and firing strengths readable."""
    c = _ctrl()
    xs = _states(3)
    c(0.0, xs[0], REF(0.0))
    c(0.01, xs[1], REF(0.01))
    expected = LawByHand(_ctrl())
    expected(xs[0], REF(0.0))
    _, log, _ = expected(xs[1], REF(0.01))
    c.nets[1].reset()
    phis = [n.last_phi.copy() for n in c.nets]
    bad = xs[2].copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match="finite"):
        c(0.02, bad, REF(0.02))
    assert c.log == log
    assert all(np.array_equal(n.last_phi, p) for n, p in zip(c.nets, phis))
    assert np.abs(phis[0]).max() > 0


def test_record_switched_between_calls_changes_the_channels():
    c = _ctrl()
    xs = _states(4)
    c(0.0, xs[0], REF(0.0))
    plain = c.log_names()
    assert tuple(c.log) == plain
    c.record = True
    assert tuple(c.log) == plain  # the latest call's channels, until the next call
    W_before = c.nets[1].params.W[0].tolist()
    c(0.01, xs[1], REF(0.01))
    assert tuple(c.log) == c.log_names() and len(c.log) == len(plain) + 2 * 60
    assert [c.log[f"W_y_{i}"] for i in range(20)] == W_before  # the weights the output used
    assert [c.log[f"phi_y_{i}"] for i in range(20)] == c.nets[1].last_phi.tolist()
    assert W_before != c.nets[1].params.W[0].tolist()
    c.record = False
    c(0.02, xs[2], REF(0.02))
    assert tuple(c.log) == plain


def test_a_copy_continues_like_the_original():
    """The real-time loop warms a deep copy up, a tuner pickles: copies must be
    independent and step alike."""
    xs = _states(10)
    c = _ctrl()
    for k in range(5):
        c(0.01 * k, xs[k], REF(0.01 * k))
    d = copy.deepcopy(c)
    e = pickle.loads(pickle.dumps(c))
    for k in range(5, 10):
        u = c(0.01 * k, xs[k], REF(0.01 * k))
        assert np.array_equal(u, d(0.01 * k, xs[k], REF(0.01 * k)))
        assert np.array_equal(u, e(0.01 * k, xs[k], REF(0.01 * k)))
        assert c.log == d.log == e.log
    assert all(n._bound[0] is d._flat for n in d.nets)  # still the fast path
    assert all(np.array_equal(p, q) for a, b in zip(_net_state(c), _net_state(d))
               for p, q in zip(a, b))


@pytest.mark.parametrize("tilings", [8, 128, 129])
def test_albus_networks_run_fused_up_to_the_most_tilings_the_kernel_takes(tilings):
    """Three Albus CMACs run as one compiled law with up to ALBUS_MAX_TILINGS (128)
    tilings, and beyond it on the networks' own path; either way the forces are the ones
    the networks give on the generic path (record on)."""
    from cranectl.fcmac._kernels import ALBUS_MAX_TILINGS

    def build(record):
        nets = make_networks(kind="albus", k_w=5.0, seed=2, memory_size=4096,
                             n_tilings=tilings)
        return PDFCMAC(networks=nets, record=record)

    c, generic = build(False), build(True)
    assert c.fused is (tilings <= ALBUS_MAX_TILINGS) and not generic.fused
    for k, x in enumerate(_states(5)):
        np.testing.assert_allclose(c(k * 0.01, x, REF(k * 0.01)),
                                   generic(k * 0.01, x, REF(k * 0.01)), rtol=1e-12, atol=1e-12)


def test_what_was_learned_stays_when_learning_stops():
    """Learning switched off after some samples freezes the networks at what they had
    learned: the following calls change none of their parameters (and the forces still
    come from them)."""
    c = _ctrl()
    xs = _states(12, seed=5)
    for k in range(6):
        c(k * 0.01, xs[k], REF(k * 0.01))
    learned = {k: np.array(v) for k, v in c.state_dict().items()}
    assert any(np.any(v != _ctrl().state_dict()[k]) for k, v in learned.items())  # it learned
    c.learning = False
    for k in range(6, 12):
        c(k * 0.01, xs[k], REF(k * 0.01))
    for k in c.learned_keys:
        np.testing.assert_array_equal(c.state_dict()[k], learned[k], err_msg=k)
