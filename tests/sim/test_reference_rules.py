"""The references' smaller rules: a list of waypoints that does not fit is refused, a
waypoint reference stops when its last move ends, and a zero-length rise is a step."""

import numpy as np
import pytest

from cranectl.reference import Waypoints, _rise

P3 = ((0.0, 0.0, 0.6), (0.3, 0.1, 0.6), (0.3, 0.4, 0.5))


@pytest.mark.parametrize("points, moves, dwells", [
    (P3[:1], (), ()),  # one point
    (P3, (1.0,), (0.5, 0.5)),  # a move missing
    (P3, (1.0, 2.0), (0.5,)),  # a dwell missing
    (P3, (1.0, 2.0, 3.0), (0.5, 0.5, 0.5)),  # a move too many
])
def test_waypoints_that_do_not_fit_are_refused(points, moves, dwells):
    with pytest.raises(ValueError, match="need n >= 2 points, n - 1 moves and n - 1 dwells"):
        Waypoints(points, moves, dwells)


def test_a_waypoint_reference_stops_when_its_last_move_ends():
    w = Waypoints(P3, moves=(1.0, 2.0), dwells=(0.5, 4.0), t0=1.0)
    t = w.t_stop
    assert t == pytest.approx(1.0 + 1.0 + 0.5 + 2.0)  # the last dwell is after the stop
    np.testing.assert_allclose(w(t).q[[0, 1, 4]], P3[-1], atol=1e-12)
    assert np.all(w(t).qd == 0.0) and np.all(w(t + 1.0).qd == 0.0)
    assert np.any(np.abs(w(t - 0.05).qd) > 1e-3)  # still moving just before


def test_a_rise_of_zero_length_is_a_step():
    assert _rise(-0.1, 0.0) == (0.0, 0.0, 0.0)  # before it: nothing, nothing accumulated
    assert _rise(0.25, 0.0) == (1.0, 0.25, 0.0)  # after it: one, accumulated since
