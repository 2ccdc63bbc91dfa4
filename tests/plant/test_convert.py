"""Conversions between our swing angles and the InTeCo manual's (alpha_I = pi/2 - beta,
beta_I = alpha), and the payload's position and velocity."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cranectl.plant import (
    from_manual_angles,
    from_manual_force,
    from_manual_state,
    to_manual_angles,
    to_manual_force,
    to_manual_state,
)

from ._support import model, random_q, random_qd, random_states

_angle = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(a=_angle, b=_angle)
def test_angle_round_trips(a, b):
    aI, bI = to_manual_angles(a, b)
    assert math.isclose(aI, math.pi / 2 - b, abs_tol=1e-15) and bI == a
    a2, b2 = from_manual_angles(aI, bI)
    assert abs(a2 - a) <= 1e-15 and abs(b2 - b) <= 1e-15
    # and the other way round, starting from the manual's angles
    aI3, bI3 = to_manual_angles(*from_manual_angles(aI, bI))
    assert abs(aI3 - aI) <= 1e-15 and abs(bI3 - bI) <= 1e-15


def test_state_and_force_round_trips():
    rng = np.random.default_rng(91)
    X = random_states(rng, 200)
    np.testing.assert_allclose(from_manual_state(to_manual_state(X)), X, rtol=0, atol=1e-15)
    XI = to_manual_state(X)
    np.testing.assert_allclose(to_manual_state(from_manual_state(XI)), XI, rtol=0, atol=1e-15)
    for x in X[:20]:  # one state at a time, as well as batched
        np.testing.assert_allclose(from_manual_state(to_manual_state(x)), x, rtol=0, atol=1e-15)
    F = rng.uniform(-40, 40, 50)
    np.testing.assert_array_equal(from_manual_force(to_manual_force(F)), F)
    assert to_manual_force(12.0) == -12.0  # the manual's F_R winds the line up


def _manual_payload(xI):
    """Payload position in the manual's convention (its alpha_I from the Y axis, beta_I
    from -Z in the X-Z plane)."""
    xw, yw, aI, bI, R = xI[:5]
    return np.array([xw + R * math.sin(aI) * math.sin(bI), yw + R * math.cos(aI),
                     -R * math.sin(aI) * math.cos(bI)])


def test_payload_position_in_the_manuals_convention():
    m = model("chapter")
    rng = np.random.default_rng(92)
    for x in random_states(rng, 300):
        pos, _ = m.payload(x)
        np.testing.assert_allclose(pos, _manual_payload(to_manual_state(x)), rtol=0, atol=1e-14)
    hanging = np.zeros(10)
    hanging[4] = 0.7
    np.testing.assert_allclose(m.payload(hanging)[0], [0, 0, -0.7], atol=1e-15)
    np.testing.assert_allclose(to_manual_state(hanging)[2:4], [math.pi / 2, 0], atol=1e-15)


def test_payload_velocity_is_the_derivative_of_position():
    """Along q(t) = q + t qd, the payload velocity equals the central difference of the
    position (ours and the manual's), and the manual's angle rates from to_manual_state
    equal the differences of the manual's angles."""
    m = model("chapter")
    rng = np.random.default_rng(93)
    h = 1e-5
    for _ in range(300):
        q, qd = random_q(rng), random_qd(rng)
        x = np.r_[q, qd]
        xp, xm = np.r_[q + h * qd, qd], np.r_[q - h * qd, qd]
        _, vel = m.payload(x)
        fd = (m.payload(xp)[0] - m.payload(xm)[0]) / (2 * h)
        np.testing.assert_allclose(vel, fd, rtol=0, atol=1e-8)
        fd_manual = (_manual_payload(to_manual_state(xp)) - _manual_payload(to_manual_state(xm)))
        np.testing.assert_allclose(vel, fd_manual / (2 * h), rtol=0, atol=1e-8)
        rates = (to_manual_state(xp)[:5] - to_manual_state(xm)[:5]) / (2 * h)
        np.testing.assert_allclose(to_manual_state(x)[5:], rates, rtol=0, atol=1e-8)
