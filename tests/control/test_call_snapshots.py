"""What a user holds of a controller called from Python stays true: the parameters a
network shows are snapshots that refuse edits in place, a shallow copy's calls do not
change the original's log, and a state of the wrong shape is refused with its shape."""

import copy

import numpy as np
import pytest

from cranectl.control.antiswing import AntiSwingPID, Composite
from cranectl.control.pd_fcmac import PDFCMAC, make_networks
from cranectl.control.pid import PD, PID
from cranectl.reference import Circle

REF = Circle(R_d=0.6)
X0 = np.array([0.1, 0.05, 0.01, -0.02, 0.6, 0.1, 0.0, 0.01, 0.0, 0.0])


def test_bound_parameters_refuse_an_edit_in_place():
    c = PDFCMAC(networks=make_networks(seed=1))
    c(0.0, X0, REF(0.0))
    p = c.nets[0].params
    for a in (p.W, p.c, p.sigma):
        with pytest.raises(ValueError, match="read-only"):
            a[...] = 100.0
    # a new parameters object still takes effect, as documented
    q = p.copy()
    q.W[:] = 1.0
    c.nets[0].params = q
    c(0.01, X0, REF(0.01))
    assert c.log["f_hat_x"] == pytest.approx(1.0)


def _makers():
    return {
        "pd+fcmac": lambda: PDFCMAC(networks=make_networks(seed=1)),
        "pd+fcmac+antiswing": lambda: Composite(PDFCMAC(networks=make_networks(seed=1)),
                                                AntiSwingPID()),
        "pid+antiswing": lambda: Composite(PID(), AntiSwingPID()),
        "pd+antiswing": lambda: Composite(PD(), AntiSwingPID()),
    }


@pytest.mark.parametrize("name", list(_makers()))
def test_a_shallow_copy_does_not_change_the_originals_log(name):
    make = _makers()[name]
    c1 = make()
    c1(0.0, X0, REF(0.0))
    c2 = copy.copy(c1)
    c2(0.5, 2 * X0, REF(0.5))
    ref = make()  # the same first call, never copied
    ref(0.0, X0, REF(0.0))
    assert c1.log == ref.log
    assert c2.log != c1.log  # the copy logged its own call


@pytest.mark.parametrize("name", ["pd+fcmac+antiswing", "pid+antiswing"])
def test_a_copied_part_keeps_its_log_while_the_composite_goes_on(name):
    c = _makers()[name]()
    c(0.0, X0, REF(0.0))
    parts = {"position": copy.copy(c.position), "antiswing": copy.copy(c.antiswing)}
    first = {k: dict(getattr(c, k).log) for k in parts}
    c(0.5, 2 * X0, REF(0.5))
    for k, part in parts.items():
        assert part.log == first[k]
        assert getattr(c, k).log != first[k]


@pytest.mark.parametrize("name", list(_makers()))
@pytest.mark.parametrize("shape", [(3,), (10, 1), (11,)])
def test_a_state_of_the_wrong_shape_is_refused(name, shape):
    c = _makers()[name]()
    with pytest.raises(ValueError, match=r"shape \(10,\)"):
        c(0.0, np.zeros(shape), REF(0.0))


@pytest.mark.parametrize("name", ["chapter-tuned", "industrial-tuned"])
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_built_config_copies_mid_run_and_goes_on_alike(name, how):
    import pickle

    from cranectl.control.config import build_controller, packaged_config

    c = build_controller(packaged_config(name), 0.01)
    x = X0.copy()
    for k in range(3):
        c(0.01 * k, x, REF(0.01 * k))
    d = copy.deepcopy(c) if how == "deepcopy" else pickle.loads(pickle.dumps(c))
    for k in range(3, 6):
        t = 0.01 * k
        np.testing.assert_array_equal(d(t, x, REF(t)), c(t, x, REF(t)))
        assert d.log == c.log


def _copy_nets(nets):
    return [copy.deepcopy(n) for n in nets]


@pytest.mark.parametrize("kind", ["fcmac", "tiled"])
def test_a_network_put_in_anothers_place_is_the_one_that_runs(kind):
    """After ``ctrl.nets[0] = new`` the controller runs (and trains) ``new``: the same
    steps as a controller built with the new networks from the start."""
    old = make_networks(kind=kind, seed=1)
    new = make_networks(kind=kind, seed=5)
    c = PDFCMAC(networks=old)
    c(0.0, X0, REF(0.0))
    fresh = PDFCMAC(networks=_copy_nets(new))
    c.nets[0] = new[0]
    c.nets[1] = new[1]
    c.nets[2] = new[2]
    for k in range(1, 4):
        t, x = 0.01 * k, X0 * (1 + 0.1 * k)
        np.testing.assert_array_equal(c(t, x, REF(t)), fresh(t, x, REF(t)))
        assert c.log == fresh.log
    for k, v in fresh.state_dict().items():
        np.testing.assert_array_equal(c.state_dict()[k], v)


def test_a_network_of_another_kind_put_in_place_leaves_the_one_call_path():
    c = Composite(PDFCMAC(networks=make_networks(seed=1)), AntiSwingPID())
    c(0.0, X0, REF(0.0))
    new = make_networks(kind="tiled", seed=5)
    fresh = Composite(PDFCMAC(networks=_copy_nets(new)), AntiSwingPID())
    fresh.antiswing.integral = c.antiswing.integral.copy()
    c.position.nets[:] = new
    for k in range(1, 4):
        t, x = 0.01 * k, X0 * (1 + 0.1 * k)
        np.testing.assert_array_equal(c(t, x, REF(t)), fresh(t, x, REF(t)))
        assert c.log == fresh.log


def test_a_candidate_put_in_anothers_place_is_the_one_that_runs():
    from cranectl.control.ensemble import PDSwitching, candidate_networks

    c = PDSwitching(candidates=candidate_networks(seed=0))
    c(0.0, X0, REF(0.0))
    cands = candidate_networks(seed=0)
    name = c.ensemble.names[0]
    new = candidate_networks(seed=7)[name][0]
    cands[name][0] = copy.deepcopy(new)
    fresh = PDSwitching(candidates=cands)
    fresh(0.0, X0, REF(0.0))
    c.ensemble.candidates[name][0] = new
    fresh.ensemble.candidates[name][0] = copy.deepcopy(new)
    for k in range(1, 6):
        t, x = 0.01 * k, X0 * (1 + 0.1 * k)
        np.testing.assert_array_equal(c(t, x, REF(t)), fresh(t, x, REF(t)))
        assert c.log == fresh.log
    for k, v in fresh.state_dict().items():
        np.testing.assert_array_equal(c.state_dict()[k], v)

