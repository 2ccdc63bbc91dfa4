"""References: the circle's period, the point-to-point move's timing, and their checks."""

import numpy as np
import pytest

from cranectl.reference import Circle, PointToPoint, Then, Waypoints, tabulate


@pytest.mark.parametrize("omega", [0.2, 0.7])
def test_circle_repeats_after_its_period(omega):
    c = Circle(radius=0.4, omega=omega, R_d=0.6)
    for t in (0.0, 1.3, 7.7):
        a, b = c(t), c(t + c.period)
        np.testing.assert_allclose(b.q, a.q, atol=1e-12)
        np.testing.assert_allclose(b.qd, a.qd, atol=1e-12)
    # and not before: half a period later it is across the circle
    d = np.hypot(*(c(c.period / 2).q[:2] - c(0.0).q[:2]))
    assert d == pytest.approx(0.8, rel=1e-9)  # the diameter


def test_point_to_point_waits_for_t0_and_arrives_after_its_duration():
    m = PointToPoint(start=(0.0, 0.0, 0.6), goal=(0.4, -0.2, 0.5), duration=3.0, t0=2.0)
    np.testing.assert_allclose(m(1.9).q[[0, 1, 4]], [0.0, 0.0, 0.6])
    assert np.all(m(1.9).qd == 0)
    np.testing.assert_allclose(m(3.5).q[[0, 1, 4]], [0.2, -0.1, 0.55], atol=1e-12)  # halfway
    np.testing.assert_allclose(m(5.0).q[[0, 1, 4]], [0.4, -0.2, 0.5], atol=1e-12)
    assert np.all(m(5.1).qd == 0) and np.all(m(5.1).qdd == 0)
    assert m(3.5).qd[0] > 0 > m(3.5).qd[1]


@pytest.mark.parametrize("kw", [{"goal": (0.0, 0.0, 0.0)}, {"start": (0.0, 0.0, 0.0)},
                                {"goal": (0.0, 0.0, -0.1)}])
def test_point_to_point_needs_a_positive_line_length(kw):
    with pytest.raises(ValueError, match="line length R must be > 0"):
        PointToPoint(**kw)


CASES = {
    "circle": Circle(radius=0.4, omega=0.7, R_d=0.6, center=(0.1, -0.2)),
    "circle-ramps": Circle(radius=0.3, omega=0.5, R_d=0.7, center=(-0.1, 0.05), ramp_in=4.0,
                           laps=1.5, ramp_out=6.0),
    "circle-step-stop": Circle(radius=0.3, omega=0.5, R_d=0.7, laps=0.5, ramp_out=0.0),
    "p2p": PointToPoint(start=(0.1, -0.2, 0.9), goal=(-0.3, 0.25, 0.5), duration=3.0, t0=1.5),
}


def _times(ref):
    t_end = (ref.t_stop or 20.0) + 3.0
    return np.linspace(0.013, t_end, 701)


@pytest.mark.parametrize("name", list(CASES))
def test_velocity_and_acceleration_are_the_derivatives_of_the_position(name):
    """Central differences of q give qd, of qd give qdd (away from a step in velocity)."""
    ref = CASES[name]
    dt = 1e-5
    for t in _times(ref):
        lo, mid, hi = ref(t - dt), ref(t), ref(t + dt)
        if np.abs(hi.qd - lo.qd).max() > 1e-2:  # a velocity step (the printed start/stop)
            continue
        np.testing.assert_allclose((hi.q - lo.q) / (2 * dt), mid.qd, atol=1e-6)
        np.testing.assert_allclose((hi.qd - lo.qd) / (2 * dt), mid.qdd, atol=1e-4)
        assert np.all(mid.q[2:4] == 0) and np.all(mid.qd[2:4] == 0) and np.all(mid.qdd[2:4] == 0)


@pytest.mark.parametrize("name", list(CASES))
def test_the_table_is_the_samples(name):
    ref = CASES[name]
    ts = 0.05
    N = int(((ref.t_stop or 20.0) + 3.0) / ts)
    Q, QD, QDD = ref.table(N, ts)
    assert Q.shape == QD.shape == QDD.shape == (N + 1, 5)
    for k in [*range(0, N + 1, 7), N]:  # the last row too
        s = ref(k * ts)
        np.testing.assert_array_equal(Q[k], s.q)
        np.testing.assert_array_equal(QD[k], s.qd)
        np.testing.assert_array_equal(QDD[k], s.qdd)


def test_circle_stays_on_its_circle_and_at_full_speed_between_the_ramps():
    c = CASES["circle-ramps"]
    for t in _times(c):
        s = c(t)
        assert np.hypot(s.q[0] - c.center[0], s.q[1] - c.center[1]) == pytest.approx(c.radius)
        assert s.q[4] == c.R_d and s.qd[4] == 0
        speed = np.hypot(s.qd[0], s.qd[1])
        assert speed <= c.radius * c.omega * (1 + 1e-12)
        if c.ramp_in <= t <= c.t_stop - c.ramp_out:
            assert speed == pytest.approx(c.radius * c.omega)
    s0 = c(0.0)  # starts at rest at the top of the circle
    assert np.all(s0.qd == 0) and s0.q[1] == pytest.approx(c.center[1] + c.radius)
    # at rest from t_stop on, where the phase says: laps turns plus what the ramps lose
    end = c(c.t_stop)
    assert np.all(end.qd == 0) and np.all(end.qdd == 0)
    np.testing.assert_array_equal(c(c.t_stop + 5.0).q, end.q)
    phase = c.laps * 2 * np.pi
    np.testing.assert_allclose(end.q[:2], [c.center[0] + c.radius * np.sin(phase),
                                           c.center[1] + c.radius * np.cos(phase)], atol=1e-9)
    just_before = c(c.t_stop - 1e-3)
    assert np.hypot(*just_before.qd[:2]) < 1e-6  # the ramp-out ends at rest


def test_printed_circle_is_the_chapters_formula():
    """ramp_in = 0, laps = None: x_d = A sin(omega t), y_d = A cos(omega t) from t = 0."""
    c = Circle(radius=0.5, omega=0.2, R_d=0.8)
    assert c.t_stop is None
    for t in (0.0, 3.0, 40.0):
        s = c(t)
        np.testing.assert_allclose(s.q[[0, 1, 4]], [0.5 * np.sin(0.2 * t), 0.5 * np.cos(0.2 * t),
                                                    0.8], atol=1e-12)
        np.testing.assert_allclose(s.qd[:2], [0.1 * np.cos(0.2 * t), -0.1 * np.sin(0.2 * t)],
                                   atol=1e-12)
        np.testing.assert_allclose(s.qdd[:2], [-0.02 * np.sin(0.2 * t), -0.02 * np.cos(0.2 * t)],
                                   atol=1e-12)


def test_a_stop_without_ramp_out_is_a_velocity_step_at_t_stop():
    c = CASES["circle-step-stop"]
    assert c.t_stop == pytest.approx(0.5 * c.period)
    assert np.hypot(*c(c.t_stop - 1e-6).qd[:2]) == pytest.approx(c.radius * c.omega)
    assert np.all(c(c.t_stop).qd == 0)
    np.testing.assert_allclose(c(c.t_stop).q[:2], [0.0, -c.radius], atol=1e-9)


def test_point_to_point_profile_is_symmetric_and_rests_at_both_ends():
    m = CASES["p2p"]
    d = np.array(m.goal) - np.array(m.start)
    mid = m.t0 + m.duration / 2
    for tau in (0.1, 0.7, 1.3):
        a, b = m(mid - tau), m(mid + tau)
        # the distance still to go after mid + tau is the distance gone at mid - tau
        np.testing.assert_allclose(np.array(m.goal) - b.q[[0, 1, 4]],
                                   a.q[[0, 1, 4]] - np.array(m.start), atol=1e-12)
        np.testing.assert_allclose(b.qd, a.qd, atol=1e-12)
        np.testing.assert_allclose(b.qdd, -a.qdd, atol=1e-12)
    # peak speed of the quintic: 15/8 of the mean speed, at the middle
    np.testing.assert_allclose(m(mid).qd[[0, 1, 4]], 15 / 8 * d / m.duration, rtol=1e-12)
    for t in (m.t0, m.t0 + m.duration):
        assert np.all(m(t).qd == 0) and np.all(m(t).qdd == 0)
    assert m.t_stop == m.t0 + m.duration


@pytest.mark.parametrize("make, word", [
    (lambda: Circle(radius=-0.1), "Circle.radius"), (lambda: Circle(omega=0.0), "Circle.omega"),
    (lambda: Circle(R_d=0.0), "Circle.R_d"), (lambda: Circle(ramp_in=-1.0), "Circle.ramp_in"),
    (lambda: Circle(ramp_out=float("nan")), "Circle.ramp_out"),
    (lambda: Circle(laps=0.0), "Circle.laps"),
    (lambda: PointToPoint(duration=0.0), "PointToPoint.duration"),
    (lambda: PointToPoint(t0=-1.0), "PointToPoint.t0"),
    (lambda: PointToPoint(goal=(0.0, float("inf"), 0.5)), "PointToPoint.goal"),
    (lambda: PointToPoint(start=(0.0, 0.5)), "PointToPoint.start"),
])
def test_bad_reference_parameters_are_named(make, word):
    with pytest.raises(ValueError, match=word):
        make()


def test_zero_radius_and_zero_ramps_are_allowed():
    c = Circle(radius=0.0, ramp_in=0.0, ramp_out=0.0, laps=1.0)
    assert np.all(c(3.0).q[:2] == 0) and c.t_stop == pytest.approx(c.period)
    Circle(ramp_out=0.0)
    PointToPoint(t0=0.0)


@pytest.mark.parametrize("T_in, T_end, T_out", [(4.0, 30.0, 6.0), (0.0, 20.0, 5.0),
                                                 (3.0, None, 2.0), (2.0, 10.0, 0.0)])
def test_speed_profile_rises_holds_falls_and_its_integral_and_derivative_agree(T_in, T_end, T_out):
    from cranectl.reference import _smooth_speed

    ts = np.linspace(0.01, (T_end or 40.0) + 2.0, 997)
    dt = 1e-6
    for t in ts:
        s, S, ds = _smooth_speed(t, T_in, T_end, T_out)
        assert -1e-12 <= s <= 1 + 1e-12
        if T_in <= t <= (T_end - T_out if T_end is not None else np.inf):
            assert s == pytest.approx(1.0)
        lo, hi = _smooth_speed(t - dt, T_in, T_end, T_out), _smooth_speed(t + dt, T_in, T_end, T_out)
        if abs(hi[0] - lo[0]) < 1e-3:  # not at a step of the speed
            assert (hi[1] - lo[1]) / (2 * dt) == pytest.approx(s, abs=1e-6)
            assert (hi[0] - lo[0]) / (2 * dt) == pytest.approx(ds, abs=1e-4)
    if T_end is not None:
        assert _smooth_speed(T_end + 1e-9, T_in, T_end, T_out)[0] == pytest.approx(0.0, abs=1e-12)
        # each ramp loses half its duration of travel against full speed
        S_end = _smooth_speed(T_end, T_in, T_end, T_out)[1]
        assert S_end == pytest.approx(T_end - 0.5 * (T_in + T_out), abs=1e-9)


# ------------------------------------------------------------ compositions as tables


def _leg_by_definition(w, t):
    """The Waypoints sample by its definition: the leg whose move and dwell hold t (the
    last one for ever after), as a PointToPoint of its own."""
    start = w.t0
    for k, (T, d) in enumerate(zip(w.moves, w.dwells)):
        if t < start + T + d or k == len(w.moves) - 1:
            return PointToPoint(w.points[k], w.points[k + 1], T, start)(t)
        start += T + d


WAYS = Waypoints(((0.0, 0.0, 0.7), (0.4, 0.3, 0.7), (-0.3, 0.4, 0.5), (0.1, 0.1, 0.6)),
                 (1.3, 0.7, 2.1), (0.3, 0.0, 0.9), t0=0.25)


def test_waypoints_are_their_legs_also_at_the_leg_boundaries():
    start, edges = WAYS.t0, []
    for T, d in zip(WAYS.moves, WAYS.dwells):
        edges += [start + T, start + T + d, np.nextafter(start + T + d, -1.0)]
        start += T + d
    for t in [*np.linspace(-0.5, 7.0, 401), *edges]:
        a, b = WAYS(t), _leg_by_definition(WAYS, t)
        for u, v in zip(a, b):
            np.testing.assert_array_equal(u, v, err_msg=f"t={t!r}")
    with pytest.raises(ValueError, match="line length R must be > 0"):  # checked when built
        Waypoints(((0.0, 0.0, 0.7), (0.4, 0.3, 0.0)), (1.0,), (0.0,))


@pytest.mark.parametrize("scale", [1.0, 0.37])
@pytest.mark.parametrize("name", ["circle", "p2p-stop", "hoist"])
def test_a_composed_reference_tabulated_is_its_samples(name, scale):
    """The campaigns' manoeuvres (legs, then a circle after its approach) as one table:
    every row bit for bit the reference called at that time (the switch time itself
    too), and what the compiled loop takes (sim._fast.reference_table)."""
    from cranectl.campaigns.design import manoeuvre
    from cranectl.sim._fast import reference_table

    ref, _, dur = manoeuvre(name, 0.7, scale)
    ts = 0.01
    N = int(round(dur / ts))
    times = np.concatenate([np.arange(N + 1) * ts, [2.0 * scale, np.nextafter(2.0 * scale, 0)]])
    tab = tabulate(ref, times)
    RQ, RQD, RQDD, n, bad = reference_table(ref, N, ts)
    assert n == N + 1 and bad is None
    for k, t in enumerate(times):
        s = ref(t)
        for table, want in zip(tab, s):
            np.testing.assert_array_equal(table[k], want, err_msg=f"t={t!r}")
        if k <= N:
            for table, want in zip((RQ, RQD, RQDD), s):
                np.testing.assert_array_equal(table[k], want)


def test_a_composition_with_a_users_callable_is_sampled_per_sample():
    from cranectl.sim._fast import reference_table

    c = Circle(R_d=0.6)
    own = Then(WAYS, lambda t: c(t), 3.0)
    assert tabulate(own, np.arange(5) * 0.5) is None
    assert tabulate(lambda t: c(t), np.zeros(2)) is None
    RQ, RQD, RQDD, n, bad = reference_table(own, 600, 0.01)
    assert n == 601 and bad is None
    for k in (0, 299, 300, 301, 600):
        np.testing.assert_array_equal(RQ[k], own(k * 0.01).q)
        np.testing.assert_array_equal(RQDD[k], own(k * 0.01).qdd)
