"""Input shapers: the impulse sequences cancel the mode they are tuned to, and the ZVD
shaper in front of the position loop removes the residual swing of a transfer."""

import math

import numpy as np
import pytest

from cranectl.campaigns.baselines import build_baseline, pid_ff
from cranectl.control.shaping import InputShaper, residual_vibration, shaper_impulses
from cranectl.plant import CHAPTER, CraneModel
from cranectl.reference import PointToPoint, RefSample
from cranectl.sim import simulate


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_impulses_sum_to_one_and_cancel_their_mode(kind):
    w = 4.0
    A, t = shaper_impulses(kind, w)
    assert A.sum() == pytest.approx(1.0)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    expected = 0.05 if kind == "ei" else 0.0  # EI lets V through at omega, by design
    assert residual_vibration(A, t, w) == pytest.approx(expected, abs=1e-12)


def test_zvd_and_ei_are_robust_to_a_frequency_error_where_zv_is_not():
    w = 4.0
    errs = {k: residual_vibration(*shaper_impulses(k, w), 1.15 * w) for k in ("zv", "zvd", "ei")}
    assert errs["zvd"] < errs["zv"] / 2
    assert errs["ei"] < 0.05 < errs["zv"]


def test_shaped_step_is_the_sum_of_delayed_steps_and_retunes_with_the_line():
    """A step in x_d comes out as the staircase A_1, A_1 + A_2, ... at the impulse times of
    the line length measured at each sample."""
    class Spy:
        name = "spy"

        def reset(self):
            self.log = {}

        def __call__(self, t, x, ref):
            self.last = ref
            return np.zeros(3)

    ts = 0.001
    for R in (0.5, 1.0):
        sh = InputShaper(Spy(), "zvd", ts=ts)
        x = np.zeros(10)
        x[4] = R
        half = math.pi / math.sqrt(9.81 / R)
        out = []
        for k in range(int(2.5 * half / ts)):
            t = k * ts
            q = np.zeros(5)
            q[0] = 1.0 if t >= 0.1 else 0.0
            sh(t, x, RefSample(q, np.zeros(5), np.zeros(5)))
            out.append(sh.inner.last.q[0])
        out = np.array(out)
        tt = np.arange(len(out)) * ts
        for t_probe, level in ((0.1 + 0.5 * half, 0.25), (0.1 + 1.5 * half, 0.75),
                               (0.1 + 2.2 * half, 1.0)):
            assert out[np.searchsorted(tt, t_probe)] == pytest.approx(level, abs=1e-9)


def _residual(ctrl, R):
    model = CraneModel(CHAPTER)
    ref = PointToPoint(start=(0.0, 0.0, R), goal=(0.4, 0.3, R), duration=3.0, t0=0.5)
    res = simulate(model, ctrl, ref, 12.0)
    assert res.ok, res.status
    after = res.time > ref.t_stop + 2 * math.pi * math.sqrt(R / CHAPTER.g)
    return max(np.abs(res["alpha"][after]).max(), np.abs(res["beta"][after]).max())


@pytest.mark.parametrize("R", [0.5, 1.0])
def test_zvd_leaves_under_5_percent_of_the_unshaped_residual_swing(R):
    """The nominal crane (Coulomb friction included) at a fixed line length: a 3 s transfer
    of (0.4, 0.3) m; residual = peak swing after the move and one swing period."""
    unshaped = _residual(pid_ff(CHAPTER, 0.01), R)
    zvd = _residual(build_baseline("zvd+pid+ff", CHAPTER, line=R), R)
    assert unshaped > np.radians(0.5)  # the transfer does excite the swing
    assert zvd < 0.05 * unshaped
