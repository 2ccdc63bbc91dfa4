"""The real-time package's smaller rules, without a run in real time: the timing table's
percentiles, a transport delay's first commands, the travel-end braking alike at both
ends, the rig's fault-injection ranges and its home."""

import math

import numpy as np
import pytest

from cranectl.realtime import SafetyLimits, Supervisor
from cranectl.realtime.loop import TIMING, TimingStats
from cranectl.realtime.rig import Measurement, Rig
from cranectl.realtime.server import HOME, MASS, RESET, RigState, check_inject
from cranectl.realtime.wrappers import TransportDelay

TS = 0.01


def test_the_timing_table_gives_the_99th_percentile_not_the_worst_cycle():
    v = np.arange(1.0, 101.0) * 1e-6  # one cycle each of 1 .. 100 us
    st = TimingStats.from_records({n: v.copy() for n in TIMING}, misses=0, skipped=0)
    for n in TIMING:
        s = st.stats[n]
        assert s["max"] == v.max()
        assert 99e-6 <= s["p99"] < s["max"]  # 99 of the 100 cycles at or below it
        assert np.sum(v <= s["p50"]) == 50


class _Recorder(Rig):
    def __init__(self):
        self.sent = []

    def read(self):
        return Measurement()

    def write(self, cmd, safe=False):
        self.sent.append(np.array(cmd, dtype=float))


def test_a_transport_delay_sends_zero_forces_until_the_first_command_arrives():
    rig = _Recorder()
    d = TransportDelay(rig, steps=2)
    for f in ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]):
        d.write(f)
    assert [s.shape for s in rig.sent] == [(3,)] * 3  # one force per axis, as the rig takes
    np.testing.assert_array_equal(np.array(rig.sent), [[0, 0, 0], [0, 0, 0], [1, 2, 3]])


def _braked(sup, p, vel, u):
    """The x force the supervisor lets through at x_w = p moving at vel."""
    q = np.array([p, 0.0, 0.0, 0.0, 0.6])
    v = np.array([vel, 0.0, 0.0, 0.0, 0.0])
    sup.check(0.0, 0.0, q, True)
    return float(sup.command(0.0, np.array([u, 0.0, 0.0]), q, v)[0])


@pytest.mark.parametrize("vel", [0.0, 0.05, 0.3])
@pytest.mark.parametrize("p", [0.6, 0.73, 0.745])
@pytest.mark.parametrize("u", [-5.0, 5.0])
def test_the_travel_ends_brake_alike(p, vel, u):
    """Mirror the state about the middle of a symmetric travel: the force let through is
    mirrored too, at rest (vel 0) as in motion."""
    lim = SafetyLimits(travel_x=(-0.75, 0.75), force_rate=(1e9,) * 3)
    up = _braked(Supervisor(lim, TS), p, vel, u)
    down = _braked(Supervisor(lim, TS), -p, -vel, -u)
    assert down == pytest.approx(-up, abs=1e-12), (up, down)


def test_at_rest_by_a_travel_end_a_push_away_from_it_passes():
    lim = SafetyLimits(travel_x=(-0.75, 0.75), force_rate=(1e9,) * 3)
    assert _braked(Supervisor(lim, TS), -0.745, 0.0, 5.0) == 5.0
    assert _braked(Supervisor(lim, TS), 0.745, 0.0, -5.0) == -5.0


@pytest.mark.parametrize("value, ok", [
    ([0.0], True),  # 0: the mass unchanged
    ([0.05], True), ([50.0], True), ([1.3], True),
    ([0.04], False), ([50.5], False), ([-1.0], False), ([math.nan], False),
])
def test_the_payload_masses_the_rig_takes(value, ok):
    assert bool(check_inject(MASS, value)) is ok


@pytest.mark.parametrize("value, ok", [
    ((0.0, 0.0, 0.6), True), ((0.2, -0.3, 0.3), True), ((0.0, 0.0, 1.2), True),
    ((0.0, 0.0, 0.0), False), ((0.0, 0.0, -0.5), False), ((math.inf, 0.0, 0.6), False),
])
def test_the_homes_the_rig_takes(value, ok):
    assert bool(check_inject(HOME, value)) is ok


def test_a_reset_puts_the_crane_at_its_home():
    s = RigState("chapter", faults=True)
    home = (0.2, -0.3, 0.45)
    s.inject(HOME, home)
    s.inject(RESET, 1)
    s.measure()
    x, y, _, _, R = s.q_meas
    assert (x, y, R) == pytest.approx(home, abs=1.01e-5)  # to one encoder step (10 um)


@pytest.mark.parametrize("stop_within", [0.05, 0.15])
def test_a_fault_ends_the_run_stop_within_seconds_later_at_the_latest(stop_within):
    """The safe state is held, then the run ends: once the crane rests for 0.2 s, or
    ``stop_within`` after the fault, whichever comes first (here the latter)."""
    from cranectl.control import PID, AntiSwingPID, Composite
    from cranectl.plant import preset
    from cranectl.realtime import Quantise, RealTimeLoop, SimRig
    from cranectl.reference import Circle
    from cranectl.sim import hanging_state

    P = preset("chapter")
    ref = Circle(R_d=0.6, ramp_in=1.0)
    rig = Quantise(SimRig(P, ts=TS, x0=hanging_state(ref(0.0).q)))
    ctrl = Composite(PID(ts=TS, u_max=P.limits.u_max, kp=(200.0, 200.0, 300.0),
                         kd=(120.0, 60.0, 60.0), ki=(20.0, 20.0, 40.0)), AntiSwingPID(ts=TS))
    at = []

    def hook(loop, k, t):
        if k >= 30 and not at:
            at.append(t)
            loop.supervisor.fault(t, "a test's fault")

    r = RealTimeLoop(rig, ctrl, ref, TS, 2.0, params=P, hook=hook, stop_within=stop_within,
                     handle_signals=False).run()
    assert r.status.startswith("fault: a test's fault"), r.status
    end = r.result.time[-1]
    assert at[0] + stop_within - 1e-9 <= end < at[0] + stop_within + 0.1, (at, end)


def test_a_run_records_the_reference_it_followed_positions_and_velocities():
    from cranectl._layout import COORD_NAMES
    from cranectl.control import PD
    from cranectl.plant import preset
    from cranectl.realtime import RealTimeLoop, SimRig
    from cranectl.reference import Circle
    from cranectl.sim import hanging_state

    P = preset("chapter")
    ref = Circle(R_d=0.6, ramp_in=0.2)  # every coordinate's velocity differs from the others
    rig = SimRig(P, ts=TS, x0=hanging_state(ref(0.0).q))
    r = RealTimeLoop(rig, PD(ts=TS), ref, TS, 0.6, params=P, handle_signals=False).run()
    res = r.result
    q = np.array([ref(float(t)).q for t in res.time])
    qd = np.array([ref(float(t)).qd for t in res.time])
    assert np.ptp(qd[:, 0]) > 0 and np.ptp(qd[:, 1]) > 0
    for i, name in enumerate(COORD_NAMES):
        np.testing.assert_allclose(res[name + "_ref"], q[:, i], atol=1e-12, err_msg=name)
        np.testing.assert_allclose(res[name + "_dot_ref"], qd[:, i], atol=1e-12, err_msg=name)


def test_during_a_dropout_the_rig_serves_no_new_sample():
    """The encoders' registers hold the last sample (its time stamp too) until the
    dropout ends; the status says so meanwhile."""
    from cranectl.realtime.server import DROPOUT, STATUS_DROPOUT

    now = [0.0]
    s = RigState("chapter", faults=True, clock=lambda: now[0])
    s.restart()
    now[0] = 0.1
    s.measure()
    assert s.t_meas == pytest.approx(0.1)
    s.inject(DROPOUT, 50)  # ms, from now on
    for t in (0.12, 0.14):
        now[0] = t
        s.measure()
        assert s.t_meas == pytest.approx(0.1) and s.status() & STATUS_DROPOUT
    now[0] = 0.2
    s.measure()
    assert s.t_meas == pytest.approx(0.2) and not s.status() & STATUS_DROPOUT


@pytest.mark.parametrize("window", [1.0, 2.0])
def test_a_stuck_swing_encoder_is_caught_as_soon_as_its_window_is_full(window):
    """Frozen while the trolley speeds up: the fault comes at the first sample whose
    window (stuck_window s of samples) is full, not a sample later."""
    from tests.realtime.test_supervisor import _accelerate, _sup

    sup, log, _ = _sup(stuck_window=window, stuck_dv=0.1)
    t = _accelerate(sup, 0.2, 0.01)
    assert t == pytest.approx(window, abs=0.5 * TS) and "alpha encoder stuck" in log[-1].cause
