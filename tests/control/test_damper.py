"""The redesigned anti-swing law (SwingDamper): its gain rule, lean compensation, both
compositions, and in closed loop the damping it was derived for."""

import math

import numpy as np
import pytest
from scipy.signal import find_peaks

from cranectl.control import PD, AntiSwingPID, Composite
from cranectl.control.antiswing import DampedComposite, SwingDamper, damper_rate_gain
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle, RefSample
from cranectl.sim import simulate

#: A stiff position loop (lambda reading on x, y; the line held firmly).
KP, KD = (400.0, 400.0, 2000.0), (80.0, 80.0, 200.0)


def _ref(acc=(0.0, 0.0)):
    q = np.zeros(5)
    q[4] = 0.6
    qdd = np.zeros(5)
    qdd[0], qdd[1] = acc
    return RefSample(q, np.zeros(5), qdd)


def _state(alpha=0.0, beta=0.0, R=0.6, R_dot=0.0, rates=(0.0, 0.0)):
    x = np.zeros(10)
    x[2], x[3], x[4], x[9] = alpha, beta, R, R_dot
    x[7], x[8] = rates
    return x


def test_gain_rule_is_two_zeta_sqrt_gR_less_two_R_dot():
    z = np.array([0.7, 0.3])
    for R, Rd in ((0.3, 0.0), (1.0, -0.1), (0.6, 0.2)):
        c = damper_rate_gain(z, R, Rd)
        np.testing.assert_allclose(c, np.maximum(2 * z * math.sqrt(9.81 * R) - 2 * Rd, 0))
    assert np.all(damper_rate_gain(z, 0.3, 5.0) == 0.0)  # floored, never negative


def test_shift_moves_the_rail_towards_the_payload_and_returns():
    d = SwingDamper(zeta=0.5, t_return=2.0, ts=0.01)
    ref = _ref()
    r1 = d.shift_reference(_state(alpha=0.05, beta=-0.02), ref)
    c = damper_rate_gain(np.array([0.5, 0.5]), 0.6, 0.0)
    np.testing.assert_allclose(r1.qd[:2], [c[0] * 0.05, -c[1] * 0.02])
    assert r1.q[0] == 0.0  # the shift starts at zero and integrates the rate
    r2 = d.shift_reference(_state(alpha=0.05, beta=-0.02), ref)
    assert r2.q[0] == pytest.approx(0.01 * c[0] * 0.05) and r2.q[1] < 0
    for _ in range(2000):  # no swing: the shift decays back to the reference
        r = d.shift_reference(_state(), ref)
    assert abs(r.q[0]) < 1e-4 * abs(r2.q[0]) + 1e-12
    assert r.q[4] == ref.q[4] and r.qd[4] == 0.0  # the line is not touched


def test_the_logged_shift_and_swing_are_the_ones_applied_on_each_axis():
    """shift_x, shift_y are the offsets of this sample's reference (x_w, y_w), theta_a,
    theta_b the swing it damps, c_a, c_b the rate gains: each channel its own axis."""
    d = SwingDamper(zeta=(0.5, 0.3), t_return=2.0, ts=0.01)
    ref = _ref()
    for _ in range(3):  # a shift that has grown, differently on the two axes
        r = d.shift_reference(_state(alpha=0.05, beta=-0.02), ref)
    lg = d.log
    assert lg["shift_x"] == r.q[0] - ref.q[0] > 0 > lg["shift_y"] == r.q[1] - ref.q[1]
    assert (lg["theta_a"], lg["theta_b"]) == (0.05, -0.02)
    c = damper_rate_gain(np.array([0.5, 0.3]), 0.6, 0.0)
    assert (lg["c_a"], lg["c_b"]) == pytest.approx(tuple(c), rel=1e-12)


def test_lean_from_reference_acceleration_is_not_fed_back():
    """In steady acceleration the payload leans alpha = -a/g: that is not swing."""
    a = (0.4, -0.3)
    x = _state(alpha=-a[0] / 9.81, beta=-a[1] / 9.81)
    d = SwingDamper()
    r = d.shift_reference(x, _ref(a))
    np.testing.assert_allclose(r.qd[:2], 0.0, atol=1e-15)
    f = SwingDamper(composition="force")(0.0, x, _ref(a))
    np.testing.assert_allclose(f, 0.0, atol=1e-12)
    no_lean = SwingDamper(lean=False).shift_reference(x, _ref(a))
    assert no_lean.qd[0] < 0 and no_lean.qd[1] > 0


def test_force_composition_has_positive_angle_and_negative_rate_gain():
    d = SwingDamper(zeta=0.7, composition="force", kp=(400, 400), kd=(80, 80))
    fa = d(0.0, _state(alpha=0.01), _ref())
    fr = d(0.0, _state(rates=(0.01, 0.0)), _ref())
    c = damper_rate_gain(np.array([0.7, 0.7]), 0.6, 0.0)[0]
    assert fa[0] == pytest.approx(80 * c * 0.01)
    assert fr[0] == pytest.approx(-400 * c / (9.81 / 0.6) * 0.01)
    assert fa[2] == 0.0 and fr[2] == 0.0
    fixed = SwingDamper(composition="force", p_gain=(200, 100), d_gain=(-50, -80))
    np.testing.assert_allclose(fixed(0.0, _state(0.01, 0.02, rates=(0.1, 0.2)), _ref()),
                               [2.0 - 5.0, 2.0 - 16.0, 0.0])


@pytest.mark.parametrize("R_dot", [0.3, -0.2])
def test_force_composition_gain_follows_the_line_speed(R_dot):
    """The force law's gains scale with the rate gain at this line length and speed
    (2 zeta sqrt(g R) - 2 R_dot): a line paying out damps less, one winding in more."""
    d = SwingDamper(zeta=0.7, composition="force", kp=(400, 400), kd=(80, 80))
    f = d(0.0, _state(alpha=0.01, beta=-0.02, R_dot=R_dot), _ref())
    c = damper_rate_gain(np.array([0.7, 0.7]), 0.6, R_dot)
    assert c[0] != damper_rate_gain(np.array([0.7, 0.7]), 0.6, 0.0)[0]
    np.testing.assert_allclose(f[:2], [80 * c[0] * 0.01, -80 * c[1] * 0.02], rtol=1e-12)


def test_bad_options_name_the_value():
    for kw, word in ((dict(zeta=-0.1), "zeta"), (dict(composition="sum"), "composition"),
                     (dict(t_return=0.0), "t_return"), (dict(p_gain=(1, 1)), "p_gain"),
                     (dict(p_gain=1, d_gain=1), "composition")):
        with pytest.raises(ValueError, match=word):
            SwingDamper(**kw)


def test_state_dict_round_trip_and_bad_key():
    c = DampedComposite(PD(KP, KD), SwingDamper())
    c(0.0, _state(alpha=0.1), _ref())
    c(0.0, _state(alpha=0.1), _ref())
    sd = c.state_dict()
    assert sd["damper.shift"][0] > 0
    c2 = DampedComposite(PD(KP, KD), SwingDamper())
    c2.load_state_dict(sd)
    np.testing.assert_array_equal(c2.damper.shift, sd["damper.shift"])
    np.testing.assert_array_equal(c2.damper.kernel_state, c.damper.kernel_state)
    with pytest.raises(ValueError, match="shift"):
        c2.load_state_dict({"damper.shift": np.zeros(3), "damper.entry": sd["damper.entry"],
                            "damper.lean": sd["damper.lean"]})
    with pytest.raises(ValueError, match="entry"):
        c2.load_state_dict({"damper.shift": sd["damper.shift"], "damper.lean": sd["damper.lean"]})


# ---- the entry: a smooth start onto a reference that does not start where the crane is


def test_entry_profile_meets_its_end_conditions_and_its_derivatives():
    from cranectl.control._kernels import entry_profile

    S, S1, S2, Q, Q1, Q2 = entry_profile(0.0)
    assert (S, S1, S2, Q, Q1, Q2) == (0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    end = entry_profile(1.0 - 1e-12)
    np.testing.assert_allclose(end, (1, 0, 0, 0, 0, 0), atol=1e-9)
    assert entry_profile(1.5) == (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    h = 1e-5
    for tau in np.linspace(0.05, 0.95, 19):  # derivatives against central differences
        lo, mid, hi = (np.array(entry_profile(t)) for t in (tau - h, tau, tau + h))
        for f, d in ((0, 1), (1, 2), (3, 4), (4, 5)):
            assert mid[d] == pytest.approx((hi[f] - lo[f]) / (2 * h), rel=1e-6, abs=1e-8)
    taus = np.linspace(0, 1, 2001)
    assert max(abs(entry_profile(t)[5]) for t in taus) == pytest.approx(3.94, abs=0.01)
    assert max(abs(entry_profile(t)[2]) for t in taus) == pytest.approx(5.77, abs=0.01)


def test_entry_starts_at_the_crane_and_joins_the_reference_after_entry_time():
    T, ts = 2.0, 0.01
    d = SwingDamper(zeta=0.5, entry_time=T, ts=ts, lean=False)
    ref = RefSample(np.array([0.2, 0.5, 0, 0, 0.6]), np.array([0.1, -0.05, 0, 0, 0.02]),
                    np.zeros(5))
    x = _state(R=0.55)
    x[0], x[1] = 0.25, 0.5  # 5 cm off on x_w, 5 cm short on R, at rest
    r0 = d.shift_reference(x, ref)
    np.testing.assert_allclose(r0.q[[0, 1, 4]], x[[0, 1, 4]], atol=1e-15)
    np.testing.assert_allclose(r0.qd[[0, 1, 4]], [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(r0.qdd, 0.0, atol=1e-15)
    assert d.log["entry_x"] == pytest.approx(0.05) and d.log["entry_R"] == pytest.approx(-0.05)
    mid = None
    for k in range(1, int(round(T / ts)) + 2):  # the crane moves: e0 and v0 stay as taken
        x2 = _state(R=0.7)
        r = d.shift_reference(x2, ref)
        if k == 100:
            mid = r
    assert mid is not None and abs(mid.q[0] - ref.q[0]) > 1e-3
    np.testing.assert_allclose(r.q, ref.q, atol=1e-15)  # past T: the reference itself
    np.testing.assert_allclose(r.qd, ref.qd, atol=1e-15)
    with pytest.raises(ValueError, match="entry_time"):
        SwingDamper(entry_time=-1.0)
    with pytest.raises(ValueError, match="reference"):
        SwingDamper(entry_time=1.0, composition="force")


def test_entry_takes_the_start_swing_out_and_leaves_the_tracking_after_it():
    """The chapter's circle starts with a step in reference velocity: behind a stiff loop
    that kicks up the run's largest swing. An entry over 8 s keeps the start within the
    lean bound of its derivation (3.94 |v0| / (g T)) and, once over, tracks the same."""
    p = preset("chapter")
    ref = Circle(radius=0.5, omega=0.2, R_d=0.3, laps=1.0, ramp_out=5.0)
    out = {}
    for T in (0.0, 8.0):
        c = DampedComposite(PD((3000.0, 3000.0, 2000.0), (300.0, 300.0, 200.0)),
                            SwingDamper(zeta=(0.5, 0.5), kp=(3000.0, 3000.0),
                                        kd=(300.0, 300.0), entry_time=T, t_return=5.0))
        out[T] = simulate(CraneModel(p), c, ref, 40.0, ts=0.01, h=2e-3)
    first = out[0.0].time < 8.0
    peak = {T: np.degrees(np.abs(r["alpha"][first]).max()) for T, r in out.items()}
    bound = np.degrees(3.94 * 0.1 / (9.81 * 8.0))
    assert peak[8.0] < 0.5 * peak[0.0], peak
    assert peak[8.0] < 1.3 * bound + np.degrees(0.02 / 9.81), (peak, bound)
    late = out[0.0].time > 25.0
    for a in ("x_w", "y_w"):
        e = {T: r[a][late] - r[f"{a}_ref"][late] for T, r in out.items()}
        assert np.sqrt(np.mean((e[8.0] - e[0.0]) ** 2)) < 0.05 * np.sqrt(np.mean(e[0.0] ** 2))


# ---- closed loop: the damping the derivation predicts -----------------------------------


def _measured_zeta(res, name, R):
    """Damping ratio from the decay of successive swing extrema, -slope / omega."""
    sig = res[name]
    pk, _ = find_peaks(np.abs(sig))
    pk = pk[np.abs(sig[pk]) > 0.05 * np.abs(sig).max()][:6]
    assert len(pk) >= 3, "too few swing extrema to measure the damping"
    slope = np.polyfit(res.time[pk], np.log(np.abs(sig[pk])), 1)[0]
    return -slope / math.sqrt(9.81 / R)


def _release(ctrl, R, angle):
    """A 5 deg release of one angle with the position loop holding the rail and cart."""
    x = np.zeros(10)
    x[4], x[angle] = R, math.radians(5.0)
    model = CraneModel(preset("chapter").without_friction())
    return simulate(model, ctrl, Circle(radius=0.0, R_d=R), 12.0, x0=x)


@pytest.mark.parametrize("R", [0.3, 1.0])
@pytest.mark.parametrize("zeta", [0.1, 0.2])
def test_release_damping_matches_the_target(R, zeta):
    """beta (the light cart, a stiff loop): measured zeta within 25 % of the target.
    alpha (the heavy rail, a loop only ~1.5x faster than the swing): at least the target
    and at most 2.5 times it. The chapter's (4.9) in the same loop does not damp at all."""
    mk = lambda: DampedComposite(PD(KP, KD), SwingDamper(zeta=zeta, t_return=math.inf))
    zb = _measured_zeta(_release(mk(), R, 3), "beta", R)
    assert abs(zb - zeta) <= 0.25 * zeta, zb
    za = _measured_zeta(_release(mk(), R, 2), "alpha", R)
    assert zeta <= za <= 2.5 * zeta, za
    if zeta == 0.1:
        for ang, name in ((2, "alpha"), (3, "beta")):
            printed = _release(Composite(PD(KP, KD), AntiSwingPID()), R, ang)
            assert _measured_zeta(printed, name, R) < 0.0  # the printed law undamps


def test_force_composition_damps_small_targets():
    """The additive-force form is the reference shift evaluated at the swing frequency:
    for a light target it damps the cart's swing to within 25 % of it."""
    c = DampedComposite(PD(KP, KD), SwingDamper(zeta=0.1, composition="force"))
    zb = _measured_zeta(_release(c, 0.6, 3), "beta", 0.6)
    assert abs(zb - 0.1) <= 0.025, zb
