"""The run and drive metrics' smaller rules: they do not depend on when the run's clock
started, the reference's stop sample counts as after the stop, and a run of one
controller sample has no total variation, saturation or steps."""

import math

import numpy as np
import pytest

from cranectl.metrics import drive_metrics, run_metrics, step_fraction

CHANNELS = ("x_w", "y_w", "R", "x_w_ref", "y_w_ref", "R_ref", "alpha", "beta", "F_x", "F_y",
            "F_R", "F_x_cmd", "F_y_cmd", "F_R_cmd", "sat_x", "sat_y", "sat_R")


class _Run:
    """A result's channels as the metrics read them, at times ``t0 + k dt``."""

    def __init__(self, n, t0=0.0, dt=0.5, ok=True, seed=0, **given):
        rng = np.random.default_rng(seed)
        self.time = t0 + dt * np.arange(n)
        self.ok = ok
        self.ch = {c: rng.uniform(-1.0, 1.0, n) for c in CHANNELS}
        for c in ("sat_x", "sat_y", "sat_R"):
            self.ch[c] = (self.ch[c] > 0.3).astype(float)
        self.ch.update({k: np.asarray(v, float) for k, v in given.items()})

    def __getitem__(self, k):
        return self.ch[k]


@pytest.mark.parametrize("t0", [2.0, 7.5])
def test_the_metrics_do_not_depend_on_when_the_clock_started(t0):
    a, b = _Run(9), _Run(9, t0=t0)
    ma, mb = run_metrics(a, 2.0), run_metrics(b, 2.0 + t0)
    assert ma.keys() == mb.keys()
    for k in ma:
        assert mb[k] == pytest.approx(ma[k], rel=1e-12), k
    assert drive_metrics(b, t_from=1.0 + t0) == pytest.approx(drive_metrics(a, t_from=1.0))


def test_the_sample_at_the_reference_stop_counts_as_after_it():
    alpha = np.zeros(6)
    alpha[2] = 0.3  # the largest swing exactly at the stop, t = 1.0 s
    r = _Run(6, alpha=alpha, beta=np.zeros(6))
    assert run_metrics(r, 1.0)["residual_swing"] == pytest.approx(math.degrees(0.3))
    assert run_metrics(r, 1.25)["residual_swing"] == 0.0


def test_drive_metrics_of_a_known_command_on_every_axis():
    # commands: x steps 2, y steps -3 then 4, R steady; saturated: y at one sample, R at
    # another, x never; the last sample is the run's end (no controller call)
    n = 5
    r = _Run(n, t0=3.0, dt=0.25,
             F_x_cmd=[0.0, 2.0, 2.0, 2.0, 99.0], F_y_cmd=[0.0, 0.0, -3.0, 1.0, 99.0],
             F_R_cmd=np.full(n, -12.0), sat_x=np.zeros(n), sat_y=[0, 1.0, 0, 0, 0],
             sat_R=[0, 0, 0, 1.0, 1.0])
    tv, at = drive_metrics(r, t_from=3.0)
    assert tv == pytest.approx((2 + 3 + 4) / (3 * 0.25))  # over the 4 commanded samples
    assert at == pytest.approx(2 / 4)  # some axis at its limit at 2 of those 4
    assert drive_metrics(r, t_from=3.3)[1] == pytest.approx(1 / 2)  # of 3.5 s and 3.75 s
    assert step_fraction(r, 2.5) == pytest.approx(2 / 3)  # the 3 N and 4 N steps


def test_a_run_of_one_controller_sample_has_no_variation_saturation_or_steps():
    r = _Run(2, F_x_cmd=[40.0, 0.0], sat_x=[1.0, 1.0], sat_y=[1.0, 1.0], sat_R=[1.0, 1.0])
    assert drive_metrics(r, t_from=0.0) == (0.0, 0.0)
    assert step_fraction(r) == 0.0
