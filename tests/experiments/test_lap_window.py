"""The window of the "lap" metrics: the last full-speed lap when there is one, else the
part of the run at full speed, never a window that starts before the run."""

import pytest

from cranectl.experiments.setup import ChapterSetup, quick_setup


def test_full_setup_window_is_the_last_full_speed_lap():
    s = ChapterSetup()
    ref = s.reference()
    t0, t1 = s.last_lap()
    assert t1 - t0 == pytest.approx(ref.period)
    assert t1 == pytest.approx(ref.t_stop - s.ramp_out)  # ends where the ramp-out begins
    assert s.lap_label() == "last lap"


def test_quick_window_is_the_full_speed_part_not_a_negative_time():
    """quick_setup runs a quarter of a lap: the window used to be -25.1 to 6.4 s."""
    s = quick_setup()
    ref = s.reference()
    t0, t1 = s.last_lap()
    assert 0.0 <= t0 < t1 <= ref.t_stop
    assert t1 - t0 < ref.period
    assert t0 == pytest.approx(s.ramp_in) and t1 == pytest.approx(ref.t_stop - s.ramp_out)
    assert s.lap_label().startswith("full-speed part (0.20 of a lap")


def test_window_starts_after_the_ramp_in():
    s = ChapterSetup(laps=0.5, ramp_in=4.0)
    t0, t1 = s.last_lap()
    assert t0 == pytest.approx(4.0) and t1 > t0


def test_a_run_without_a_full_speed_part_uses_the_moving_part():
    s = ChapterSetup(laps=0.05, ramp_out=10.0, ramp_in=0.0)
    ref = s.reference()
    t0, t1 = s.last_lap()
    assert (t0, t1) == (0.0, pytest.approx(ref.t_stop))
    assert s.lap_label().startswith("moving part")
