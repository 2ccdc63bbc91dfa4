"""The rig boundary: angle and force conventions, the simulated crane against the
offline simulator, the wrappers, the payload push."""

import math

import numpy as np
import pytest

from cranectl.control import PID, AntiSwingPID, Composite
from cranectl.plant import CraneModel, preset
from cranectl.realtime import (
    ForcePWM,
    HardwareRig,
    Measurement,
    Noise,
    Quantise,
    RateLimit,
    RigInfo,
    RigMismatch,
    Saturate,
    SimCrane,
    SimRig,
    TransportDelay,
    measurement_to_q,
    q_to_rig,
)
from cranectl.reference import Circle
from cranectl.sim import hanging_state, simulate

STRONG = dict(kp=(200.0, 200.0, 300.0), kd=(120.0, 60.0, 60.0), ki=(20.0, 20.0, 40.0))


class ManualClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_boundary_conversion_round_trips_and_hanging_reads_pi_over_2():
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform([-0.7, -0.7, -0.5, -0.5, 0.1], [0.7, 0.7, 0.5, 0.5, 1.4])
        qr = q_to_rig(q, np.empty(5))
        back = measurement_to_q(Measurement(0.0, qr, True), np.empty(5))
        np.testing.assert_allclose(back, q, atol=1e-15)
    rig = SimRig("chapter", x0=hanging_state((0.1, 0.2, 0.0, 0.0, 0.7)), clock=ManualClock())
    m = rig.read()
    np.testing.assert_allclose(m.q_rig, [0.1, 0.2, math.pi / 2, 0.0, 0.7], atol=1e-15)
    # a payload swung towards +Y (beta > 0) reads alpha_I < pi/2 on the rig
    x = hanging_state((0.0, 0.0, 0.0, 0.1, 0.7))
    rig = SimRig("chapter", x0=x, clock=ManualClock())
    assert rig.read().q_rig[2] == pytest.approx(math.pi / 2 - 0.1)


def test_force_pwm_sign_and_full_scale():
    got = []

    class Sink(SimRig):
        def write(self, cmd, safe=False):
            got.append(np.array(cmd))

    rig = ForcePWM(Sink("chapter", clock=ManualClock()))
    rig.write(np.array([20.0, -10.0, -12.0]))
    # full scale 40 N; F_R = -12 N (winding up) is pwm_R = +0.3 on the rig
    np.testing.assert_allclose(got[-1], [0.5, -0.25, 0.3])
    rig.write(np.array([80.0, 0.0, 0.0]))
    np.testing.assert_allclose(got[-1], [1.0, 0.0, 0.0])
    assert rig.clipped.tolist() == [1, 0, 0]


def test_sim_rig_in_real_time_reproduces_the_offline_simulator():
    """Driving SimRig (through ForcePWM) sample by sample with a stepped clock gives the
    trajectory of simulate() with the same controller: the conversions at the boundary
    (angles, F_R sign, PWM scale) and the continuous-time stepping agree."""
    p = preset("chapter")
    ref = Circle(R_d=0.6, ramp_in=2.0)
    x0 = hanging_state(ref(0.0).q)
    off = simulate(CraneModel(p), Composite(PID(ts=0.01, u_max=p.limits.u_max, **STRONG),
                                            AntiSwingPID()), ref, 3.0, ts=0.01, h=1e-3, x0=x0)
    clock = ManualClock()
    rig = ForcePWM(SimRig(p, ts=0.01, x0=x0, clock=clock))
    ctrl = Composite(PID(ts=0.01, u_max=p.limits.u_max, **STRONG), AntiSwingPID())
    model = CraneModel(p)
    q = np.empty(5)
    xs = []
    for k in range(300):
        clock.t = k * 0.01
        m = rig.read()
        measurement_to_q(m, q)
        true = rig.unwrapped.crane.x
        np.testing.assert_allclose(q, true[:5], atol=1e-12)
        xs.append(true.copy())
        rig.write(np.clip(ctrl(k * 0.01, true, ref(k * 0.01)), -39.99, 39.99))
    xs = np.array(xs)
    np.testing.assert_allclose(xs, off.states[:300], atol=1e-9)
    assert model.params.name == "chapter"


def test_push_changes_the_horizontal_momentum_by_the_impulse():
    p = preset("chapter").without_friction()
    c = SimCrane(p, x0=hanging_state((0.0, 0.0, 0.1, -0.05, 0.7)))
    model = c.model

    def momentum(x):
        _, v = model.payload(x)
        return np.array([(p.M_s + p.M_w) * x[5] + p.M_c * v[0], p.M_w * x[6] + p.M_c * v[1]])

    before = momentum(c.x)
    c.push([0.8, -0.3, 0.0])
    np.testing.assert_allclose(momentum(c.x) - before, [0.8, -0.3], atol=1e-12)
    # a vertical push on the payload moves only the payload: the rail's momentum grows by
    # nothing that the payload's X momentum does not take back
    c2 = SimCrane(p, x0=hanging_state((0.0, 0.0, 0.0, 0.0, 0.7)))
    c2.push([0.0, 0.0, 0.5])
    _, v = model.payload(c2.x)
    assert v[2] == pytest.approx(0.5 / p.M_c)
    np.testing.assert_allclose(c2.x[5:7], 0.0, atol=1e-12)


def test_payload_mass_change_keeps_the_state():
    c = SimCrane("chapter", x0=hanging_state((0.1, 0.0, 0.02, 0.0, 0.7)))
    x = c.x.copy()
    c.set_payload_mass(2.5)
    assert c.params.M_c == 2.5 and np.array_equal(c.x, x)
    with pytest.raises(ValueError, match="payload mass"):
        c.set_payload_mass(float("nan"))


def test_quantise_noise_rate_limit_delay():
    clock = ManualClock()
    base = SimRig("chapter", x0=hanging_state((0.123456, -0.2, 0.0101, -0.0033, 0.654321)),
                  clock=clock)
    m = Quantise(base, position=1e-3, angle=1e-2).read()
    np.testing.assert_allclose(m.q_rig, [0.123, -0.2, math.pi / 2 + 0.0, 0.01, 0.654], atol=1e-12)
    a = Noise(base, seed=3).read().q_rig.copy()
    b = Noise(base, seed=3).read().q_rig.copy()
    c = Noise(base, seed=4).read().q_rig.copy()
    assert np.array_equal(a, b) and not np.array_equal(a, c)

    got = []

    class Sink(SimRig):
        def write(self, cmd, safe=False):
            got.append(np.array(cmd))

    sink = Sink("chapter", clock=clock)
    r = RateLimit(sink, max_step=0.1)
    for _ in range(3):
        r.write(np.array([1.0, -1.0, 0.05]))
    np.testing.assert_allclose(got[-1], [0.3, -0.3, 0.05])
    got.clear()
    d = TransportDelay(sink, steps=2)
    for k in range(4):
        d.write(np.array([k, 0.0, 0.0]) / 10)
    np.testing.assert_allclose([g[0] for g in got], [0.0, 0.0, 0.0, 0.1])
    got.clear()
    s = Saturate(sink, limit=0.5)
    s.write(np.array([0.7, -0.2, -0.9]))
    np.testing.assert_allclose(got[-1], [0.5, -0.2, -0.5])
    assert s.clipped.tolist() == [1, 0, 1]


def test_rig_info_mismatch_is_refused():
    info = RigInfo("x", "chapter", 0.01, (40.0, 40.0, 40.0))
    info.check(preset="chapter", ts=0.01)
    with pytest.raises(RigMismatch, match="sample time 0.01 s, the loop runs at 0.02"):
        info.check(ts=0.02)
    with pytest.raises(RigMismatch, match="preset 'chapter', the loop for 'inteco'"):
        info.check(preset="inteco")
    with pytest.raises(RigMismatch, match="protocol version 1, this client speaks 2"):
        info.check(protocol=2)


def test_hardware_adapter_is_a_template_that_says_so():
    with pytest.raises(NotImplementedError, match="fill in __init__, read, write and close"):
        HardwareRig()
