"""References: the circle's period, the point-to-point move's timing, and their checks."""

import numpy as np
import pytest

from cranectl.reference import Circle, PointToPoint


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
