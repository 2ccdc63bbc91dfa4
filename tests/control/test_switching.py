"""Parallel identifiers with switching: the index and the rule (hysteresis, dwell time)
on networks whose outputs are known, the driver's law is the single-network law, an idle
candidate learns its own identification error, and the controller in closed loop."""

import math

import numpy as np
import pytest

from cranectl.control import registry
from cranectl.control.ensemble import PDSwitching, candidate_networks
from cranectl.control.pd_fcmac import PDFCMAC, make_networks
from cranectl.fcmac._switching import SwitchingEnsemble
from cranectl.plant import CraneModel
from cranectl.reference import Circle
from cranectl.sim import simulate


class Const:
    """A 'network' with a settable constant output that records what it learned from."""

    def __init__(self, y=0.0):
        self.y0 = y
        self.reset()

    def reset(self):
        self.y = self.y0
        self.seen = []

    def __call__(self, x):
        return np.array([self.y])

    def learn(self, x, r, dt):
        self.seen.append(float(r[0]))

    @property
    def params(self):
        class P:
            pass

        p = P()
        p.W = np.array([[self.y]])
        return p


def ensemble(outputs, **kw):
    cands = {n: [Const(v) for v in vals] for n, vals in outputs.items()}
    kw.setdefault("K", (2.0, 2.0, 4.0))
    kw.setdefault("ts", 0.01)
    return SwitchingEnsemble(cands, **kw), cands


def test_index_is_the_discounted_identification_error():
    ens, _ = ensemble({"a": (0.0, 0.0, 0.0), "b": (1.0, 0.0, -2.0)}, alpha=0.5, beta=2.0,
                      lam=0.3, dwell=1e9)
    r = np.array([0.1, -0.2, 0.05])
    e_a = ens.K * r  # the driver: K r
    e_b = ens.K * r + (np.zeros(3) - np.array([1.0, 0.0, -2.0]))
    I_a = I_b = 0.0
    for k in range(50):
        ens.step(k * 0.01, [None] * 3, r)
        I_a = math.exp(-0.3 * 0.01) * I_a + 0.01 * (e_a @ e_a)
        I_b = math.exp(-0.3 * 0.01) * I_b + 0.01 * (e_b @ e_b)
    np.testing.assert_allclose(ens.J, [0.5 * e_a @ e_a + 2 * I_a, 0.5 * e_b @ e_b + 2 * I_b],
                               rtol=1e-12)
    # the stationary index of a constant error is alpha e^2 + beta e^2 ts / (1 - exp(-lam ts))
    for k in range(50, 20000):
        ens.step(k * 0.01, [None] * 3, r)
    stat = 0.5 * e_a @ e_a + 2.0 * (e_a @ e_a) * 0.01 / (1 - math.exp(-0.003))
    assert ens.J[0] == pytest.approx(stat, rel=1e-9)


def test_the_candidate_matching_the_measured_uncertainty_takes_over_after_the_dwell_time():
    # the driver estimates 0; the measured y = f_hat_d + K r = K r; candidate "good"
    # estimates exactly that, "bad" the opposite
    r = np.array([0.5, 0.25, 0.0])
    K = np.array([2.0, 2.0, 4.0])
    ens, _ = ensemble({"drv": (0, 0, 0), "bad": tuple(-K * r), "good": tuple(K * r)},
                      dwell=0.5, hysteresis=0.2)
    for k in range(200):
        ens.step(k * 0.01, [None] * 3, r)
        if k < 49:  # the dwell counts samples from the start too
            assert ens.driver == 0
            assert ens.J[2] == 0.0  # e_good = K r + 0 - K r
    assert ens.names[ens.driver] == "good"
    assert ens.n_switches == 1 and ens.switches == [(0.49, "drv", "good")]


def test_hysteresis_keeps_the_driver_when_the_challenger_is_only_slightly_better():
    r = np.array([1.0, 0.0, 0.0])
    # driver error K r = 2, challenger error 2 - 0.1 = 1.9: J ratio 0.9025 > 0.85
    ens, _ = ensemble({"drv": (0, 0, 0), "near": (0.1, 0, 0)}, hysteresis=0.15, dwell=0.0)
    for k in range(300):
        ens.step(k * 0.01, [None] * 3, r)
    assert ens.driver == 0 and ens.n_switches == 0
    ens2, _ = ensemble({"drv": (0, 0, 0), "near": (0.1, 0, 0)}, hysteresis=0.05, dwell=0.0)
    ens2.step(0.0, [None] * 3, r)
    assert ens2.driver == 1


def test_minimum_dwell_time_between_switches():
    # two candidates whose advantage alternates every sample: without a dwell time the
    # rule chatters, with it switches are at least dwell apart
    K = np.array([1.0, 1.0, 1.0])
    for dwell, expect_min_gap in ((0.0, 0.01), (0.3, 0.3)):
        ens, c = ensemble({"a": (0, 0, 0), "b": (0, 0, 0)}, K=K, alpha=1.0, beta=1e-6,
                          hysteresis=0.0, dwell=dwell)
        for k in range(400):
            good = "a" if (k // 3) % 2 else "b"
            bad = "b" if good == "a" else "a"
            d = ens.names[ens.driver]
            # the measured y equals the good one's estimate; the driver's error K r is then
            r = (np.full(3, 1.0) - c[d][0].y) if d == bad else np.zeros(3)
            c[good][0].y, c[bad][0].y = 1.0, 0.0
            ens.step(k * 0.01, [None] * 3, r)
        t = np.array([s[0] for s in ens.switches])
        assert len(t) >= 3
        assert np.min(np.diff(t)) >= expect_min_gap - 1e-9


def test_every_candidate_learns_from_its_own_filtered_error():
    r = np.array([0.5, -0.1, 0.2])
    ens, c = ensemble({"drv": (1.0, 2.0, 3.0), "idle": (0.0, 1.0, 5.0)}, dwell=1e9)
    ens.step(0.0, [None] * 3, r)
    for p in range(3):
        assert c["drv"][p].seen == [r[p]]  # exactly the single-network law's r
        # r_i = r + K^-1 (f_hat_d - f_hat_i)
        want = r[p] + (c["drv"][p].y - c["idle"][p].y) / ens.K[p]
        assert c["idle"][p].seen[0] == pytest.approx(want, rel=1e-15)
    ens.step(0.01, [None] * 3, r, learning=False)
    assert len(c["drv"][0].seen) == 1


def test_one_candidate_is_the_single_network_controller_exactly():
    """With the chapter's network as the only candidate (or driving without a switch) the
    ensemble's forces are bitwise those of pd+fcmac."""
    ref = Circle(R_d=0.6)
    model = CraneModel("chapter")
    solo = PDFCMAC(ts=0.01, networks=make_networks(seed=0))
    ens = PDSwitching(ts=0.01, candidates={"dense20": make_networks(seed=0)})
    never = PDSwitching(ts=0.01, candidates=candidate_networks(seed=0), dwell=1e9)
    a = simulate(model, solo, ref, 3.0)
    b = simulate(model, ens, ref, 3.0)
    c = simulate(model, never, ref, 3.0)
    for res in (b, c):
        np.testing.assert_array_equal(res["F_x"], a["F_x"])
        np.testing.assert_array_equal(res["F_R"], a["F_R"])
    assert np.all(c["ctrl.driver"] == list(never.ensemble.names).index("dense20"))


def test_switching_controller_in_closed_loop_logs_driver_and_switches():
    ctrl = registry.build("pd+switching+antiswing", ts=0.01)
    res = simulate(CraneModel("chapter"), ctrl, Circle(R_d=0.6), 8.0)
    assert res.ok
    ens = ctrl.position.ensemble
    drv = res["ctrl.driver"]
    sw = res["ctrl.switched"]
    assert set(np.unique(drv)) <= set(range(len(ens.names)))
    # the log and the switch list agree: a switch decided at t drives from t + ts
    assert len(ens.switches) >= 1  # the run exercises the rule (it switched at 4.2 s)
    assert int(sw.sum()) == len(ens.switches) == int(res["ctrl.n_switches"][-1])
    for t, a, b in ens.switches:
        k = round(t / 0.01)
        assert ens.names[int(drv[k])] == a and ens.names[int(drv[k + 1])] == b
    # the applied estimate is the driver's
    for k in range(0, len(res) - 1, 97):
        n = ens.names[int(drv[k])]
        assert res["ctrl.f_hat_R"][k] == res[f"ctrl.fhat_{n}_R"][k]
    assert ctrl.name == "pd+switching+antiswing"


@pytest.mark.parametrize("kw, msg", [
    ({"hysteresis": 1.0}, "hysteresis must be < 1"), ({"lam": 0.0}, "lam must be > 0"),
    ({"dwell": -1.0}, "dwell must be >= 0"), ({"initial": "nope"}, "initial candidate 'nope'"),
    ({"beta": float("nan")}, "beta must be a finite number"),
])
def test_bad_switching_options_are_refused_by_name(kw, msg):
    with pytest.raises(ValueError, match=msg):
        ensemble({"a": (0, 0, 0)}, **kw)


def test_state_dict_restores_the_switching_state():
    ctrl = registry.build("pd+switching", ts=0.01)
    sd = ctrl.state_dict()
    assert {"dense10.W_x", "tiled32.c_R", "albus.W_y", "index", "switching"} <= set(sd)
    assert "switching" not in ctrl.learned_keys and "dense50.sigma_x" in ctrl.learned_keys
    bad = dict(sd, switching=np.array([7.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="'switching' must hold a candidate index"):
        ctrl.load_state_dict(bad)
