"""The composition (4.7) of PD + fuzzy CMAC with the anti-swing PID runs as one
compiled call from Python; it must equal the two parts called one after the other."""

import numpy as np
import pytest

from cranectl.control import PD, PID, AntiSwingPID, Composite
from cranectl.control.pd_fcmac import PDFCMAC, make_networks
from cranectl.reference import Circle

REF = Circle(R_d=0.6)


def _states(n, seed=1):
    rng = np.random.default_rng(seed)
    xs = np.zeros((n, 10))
    xs[:, :2] = rng.uniform(-0.5, 0.5, (n, 2))
    xs[:, 2:4] = rng.uniform(-0.05, 0.05, (n, 2))
    xs[:, 4] = rng.uniform(0.5, 0.8, n)
    xs[:, 5:] = rng.normal(0.0, 0.1, (n, 5))
    return xs


POSITIONS = {
    "pd+fcmac": lambda: PDFCMAC(networks=make_networks(law="full", k_w=50.0, seed=5)),
    "pid": lambda: PID(kp=(5.0, 6.0, 2.0), kd=(40.0, 50.0, 9.0), ki=(3.0, 2.0, 1.0),
                       u_max=(4.0, 4.0, 30.0)),
    "pd": lambda: PD(kp=(5.0, 6.0, 2.0), kd=(40.0, 50.0, 9.0)),
}


def _parts(kind="pd+fcmac"):
    return POSITIONS[kind](), AntiSwingPID(kp=(3.0, 4.0), kd=(5.0, 6.0), ki=(0.7, 0.9))


def _by_hand(pos, a, t, x, ref):
    """The composition, part by part (the generic path's arithmetic)."""
    up = pos(t, x, ref)
    f = a(t, x, ref)
    log = dict(pos.log)
    log.update(A1=float(up[0]), B1=float(up[1]))
    log.update(a.log)
    return up + f, log


@pytest.mark.parametrize("kind", list(POSITIONS))
def test_one_call_equals_the_parts_one_after_the_other(kind):
    c = Composite(*_parts(kind))
    pos, a = _parts(kind)
    assert c._one_call is not None
    peak = 0.0
    for k, x in enumerate(_states(30)):
        t = 0.01 * k
        u = c(t, x, REF(t))
        peak = max(peak, abs(c.log["A1"]), abs(c.log["B1"]))
        u_ref, log_ref = _by_hand(pos, a, t, x, REF(t))
        assert np.array_equal(u, u_ref)
        if k % 4 == 0:  # logs left unread in between must not matter
            assert c.log == log_ref
            assert c.position.log == pos.log and c.antiswing.log == a.log
        assert np.array_equal(c.antiswing.integral, a.integral)
        assert all(np.array_equal(v, pos.state_dict()[k]) for k, v in c.position.state_dict().items())
    assert np.abs(a.integral).max() > 0 and list(c.log)[-4:] == ["A1", "B1", "A2", "B2"]
    if kind == "pid":  # the anti-windup clamp took part
        assert np.abs(c.position.integral).max() > 0 and peak > 4.0


@pytest.mark.parametrize("kind", list(POSITIONS))
def test_parts_called_alone_in_between(kind):
    """Calling a part on its own between the composite's calls: the composite's log stays
    that of its own latest call, and its next call starts from the parts' states."""
    c = Composite(*_parts(kind))
    pos, a = _parts(kind)
    xs = _states(12)
    for k in range(4):
        c(0.01 * k, xs[k], REF(0.01 * k))
        _, log_ref = _by_hand(pos, a, 0.01 * k, xs[k], REF(0.01 * k))
    for k in (4, 5):  # the parts alone, both ways
        c.position(0.01 * k, xs[k], REF(0.01 * k))
        c.antiswing(0.01 * k, xs[k], REF(0.01 * k))
        pos(0.01 * k, xs[k], REF(0.01 * k))
        a(0.01 * k, xs[k], REF(0.01 * k))
    assert c.log == log_ref
    if kind == "pd+fcmac":
        c.position.nets[2].reset()
        pos.nets[2].reset()
    for k in range(6, 12):
        u = c(0.01 * k, xs[k], REF(0.01 * k))
        u_ref, log_ref = _by_hand(pos, a, 0.01 * k, xs[k], REF(0.01 * k))
        assert np.array_equal(u, u_ref)
        assert c.log == log_ref


def test_a_refused_input_changes_neither_part():
    c = Composite(*_parts())
    xs = _states(3)
    c(0.0, xs[0], REF(0.0))
    c(0.01, xs[1], REF(0.01))
    log, integral, sd = dict(c.log), c.antiswing.integral.copy(), c.state_dict()
    bad = xs[2].copy()
    bad[1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        c(0.02, bad, REF(0.02))
    assert c.log == log
    assert np.array_equal(c.antiswing.integral, integral)
    assert all(np.array_equal(v, sd[k]) for k, v in c.state_dict().items())


@pytest.mark.parametrize("kind", list(POSITIONS))
def test_replaced_parts_take_the_general_path(kind):
    c = Composite(*_parts(kind))
    xs = _states(2)
    c(0.0, xs[0], REF(0.0))
    c.antiswing = None
    pos, _ = _parts(kind)
    pos(0.0, xs[0], REF(0.0))
    u = c(0.01, xs[1], REF(0.01))
    assert np.array_equal(u, pos(0.01, xs[1], REF(0.01)))
    assert "A2" not in c.log and c.log["A1"] == u[0]


def test_recording_switched_on_between_calls():
    """The position law's recorded weights and firing strengths join the composite's
    channels from the next call on."""
    c = Composite(*_parts())
    pos, a = _parts()
    xs = _states(4)
    for k in range(2):
        c(0.01 * k, xs[k], REF(0.01 * k))
        _by_hand(pos, a, 0.01 * k, xs[k], REF(0.01 * k))
    c.position.record = pos.record = True
    for k in range(2, 4):
        u = c(0.01 * k, xs[k], REF(0.01 * k))
        u_ref, log_ref = _by_hand(pos, a, 0.01 * k, xs[k], REF(0.01 * k))
        assert np.array_equal(u, u_ref)
        assert c.log == log_ref and "phi_R_19" in c.log
