"""The controller contract: every registry controller (and the LQR baseline and the
velocity-estimate wrapper) passes the conformance checker, and the checker fails on
controllers that break each clause."""

from __future__ import annotations

import numpy as np
import pytest

from cranectl.control import (PD, PID, AntiSwingPID, Composite, WithVelocityEstimate,
                              registry)
from cranectl.control._base import check_controller, check_sample_time
from cranectl.plant import CraneModel
from cranectl.reference import Circle
from cranectl.sim import simulate


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "mpc" else n
                                  for n in registry.names()])  # the MPC: many seconds
def test_every_registry_controller_conforms(name):
    # the MPC solves a program per step: the same checks on a shorter probe (the state
    # dict still taken mid-run, after 10 steps)
    check_controller(registry.build(name, u_max=(40.0, 40.0, 40.0), model=CraneModel("chapter"),
                                    R_d=0.6), n_steps=20 if name == "mpc" else 60)


@pytest.mark.parametrize("ts", [0.005, 0.02])
def test_registry_controllers_take_the_sample_time(ts):
    for name in registry.names():
        c = registry.build(name, ts=ts, model=CraneModel("chapter"), R_d=0.6)
        check_sample_time(c, ts)


def test_estimate_wrapper_conforms():
    check_controller(WithVelocityEstimate(registry.build("pd+fcmac+antiswing")))


def test_state_dict_keys_are_namespaced_in_composites():
    c = registry.build("pd+fcmac+antiswing")
    keys = set(c.state_dict())
    assert {"position.W_x", "position.c_y", "position.sigma_R", "antiswing.integral"} <= keys
    assert set(c.learned_keys) == {k for k in keys if k.startswith("position.")}
    with pytest.raises(ValueError, match="position.W_x"):
        c.load_state_dict({**c.state_dict(), "position.W_x": np.zeros((2, 20))})
    with pytest.raises(ValueError, match="lacks key 'antiswing.integral'"):
        c.load_state_dict({k: v for k, v in c.state_dict().items() if k != "antiswing.integral"})


def test_learning_off_freezes_weights_but_integrators_integrate():
    c = registry.build("pd+fcmac+antiswing")
    c.learning = False
    x = np.zeros(10)
    x[4], x[2] = 0.7, 0.05
    ref = Circle(R_d=0.6)
    sd0 = c.state_dict()
    for k in range(20):
        c(k * 0.01, x, ref(k * 0.01))
    sd1 = c.state_dict()
    for k in c.learned_keys:
        assert np.array_equal(sd0[k], sd1[k]), k
    assert not np.array_equal(sd0["antiswing.integral"], sd1["antiswing.integral"])
    c.learning = True
    c(0.2, x, ref(0.2))
    assert not np.array_equal(c.state_dict()["position.W_R"], sd1["position.W_R"])


def test_sample_time_mismatch_is_refused_naming_both():
    ctrl = Composite(PID(ts=0.02), AntiSwingPID(ts=0.02))
    with pytest.raises(ValueError, match=r"ts=0\.02 s but the loop samples at ts=0\.01 s"):
        check_sample_time(ctrl, 0.01)
    with pytest.raises(ValueError, match="ts=0.02"):
        simulate(CraneModel("chapter"), ctrl, Circle(), 1.0, ts=0.01)
    with pytest.raises(ValueError, match="must agree"):
        Composite(PID(ts=0.02), AntiSwingPID(ts=0.01))
    check_sample_time(ctrl, 0.02)
    r = simulate(CraneModel("chapter"), ctrl, Circle(), 0.2, ts=0.02, h=0.002)
    assert r.ok


# ---- the checker itself fails on controllers that break the contract ---------------


class _NoReset(PID):
    """reset forgets to clear the integral."""

    def reset(self):
        self.log = {}
        if not hasattr(self, "integral"):
            self.integral = np.zeros(3)


class _HiddenState(PID):
    """state_dict omits the integral."""

    def state_dict(self):
        return {}

    def load_state_dict(self, d):
        pass


class _LiveView(PID):
    """state_dict hands out the live array, updated in place."""

    def state_dict(self):
        return {"integral": self.integral}

    def __call__(self, t, x, ref):
        u = super().__call__(t, x, ref)
        return u


class _IgnoresLearningSwitch:
    """A learner that keeps learning with learning=False."""

    name = "leaky"
    ts = 0.01
    learned_keys = ("w",)

    def __init__(self):
        self.learning = True
        self.reset()

    def reset(self):
        self.w = np.zeros(3)
        self.log = {}

    def state_dict(self):
        return {"w": self.w.copy()}

    def load_state_dict(self, d):
        from cranectl.control._base import check_state_dict

        check_state_dict("leaky", self.state_dict(), d)
        self.w = np.array(d["w"])

    def __call__(self, t, x, ref):
        self.w = self.w + 0.01 * x[:3]
        self.log = {"w0": float(self.w[0])}
        return -self.w


class _ArrayLog(PD):
    def __call__(self, t, x, ref):
        self.log = {"e": x[:2]}
        return super().__call__(t, x, ref)


class _BadShape(PD):
    def __call__(self, t, x, ref):
        return np.zeros(2)


class _AcceptsAnything(PID):
    def load_state_dict(self, d):
        self.integral = np.array(d.get("integral", np.zeros(3)), dtype=float).reshape(-1)[:3]


@pytest.mark.parametrize("cls, what", [
    (_NoReset, "reset"), (_HiddenState, "load_state_dict"), (_IgnoresLearningSwitch, "learning off"),
    (_ArrayLog, "not a float"), (_BadShape, "output shape"), (_AcceptsAnything, "bad state dict"),
])
def test_checker_catches_each_broken_clause(cls, what):
    with pytest.raises(AssertionError, match=what):
        check_controller(cls())


def test_checker_catches_a_live_view():
    class Inplace(_LiveView):
        def __call__(self, t, x, ref):
            u = PD.__call__(self, t, x, ref)
            self.integral += 0.01 * x[[0, 1, 4]]
            return u

    with pytest.raises(AssertionError, match="live view"):
        check_controller(Inplace())
