"""The anti-swing PID (4.9) in closed loop on the nonlinear crane: the swing decays at
the rates the linear analysis predicts, faster with it than without, and slower with
its sign reversed."""

import numpy as np
import pytest

from cranectl.control import PD, AntiSwingPID, Composite
from cranectl.experiments import analysis
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle
from cranectl.sim import simulate

KD = np.array([80.0, 80.0, 10.0])
KP = np.array([5.0, 5.0, 200.0])  # the soft (faithful) loop on x_w, y_w; R held stiffly
GAINS = (np.array([2.5, 15.0]), np.array([18.0, 10.0]))  # the chapter's (4.9) gains
MODEL = CraneModel(preset("chapter").viscous_only())


class _Reversed(AntiSwingPID):
    def __call__(self, t, x, ref):
        return -super().__call__(t, x, ref)


def _decay_rate(res, channel):
    """Slope of log |peak| against time [1/s] (the real part of the swing mode)."""
    a, t = res[channel], res.time
    pk = [i for i in range(1, len(a) - 1)
          if abs(a[i]) >= abs(a[i - 1]) and abs(a[i]) >= abs(a[i + 1]) and abs(a[i]) > 1e-6]
    assert len(pk) > 10
    return np.polyfit(t[pk], np.log(np.abs(a[pk])), 1)[0]


def _swing(ctrl):
    x0 = np.zeros(10)
    x0[1], x0[4], x0[2], x0[3] = 0.5, 0.6, 0.03, 0.03  # at rest, both angles 0.03 rad
    res = simulate(MODEL, ctrl, Circle(radius=0.0, R_d=0.6), 20.0, x0=x0, engine="python")
    assert res.ok, res.status
    return _decay_rate(res, "alpha"), _decay_rate(res, "beta")


@pytest.fixture(scope="module")
def rates():
    return {"off": _swing(PD(KP, KD)), "on": _swing(Composite(PD(KP, KD), AntiSwingPID())),
            "reversed": _swing(Composite(PD(KP, KD), _Reversed()))}


def test_swing_decays_at_the_linear_rates(rates):
    lin_off = analysis.swing_modes(CraneModel("chapter"), KP, KD)
    lin_on = analysis.swing_modes(CraneModel("chapter"), KP, KD, *GAINS)
    for key, lin in (("off", lin_off), ("on", lin_on)):
        for i, mode in enumerate(("alpha", "beta")):
            assert rates[key][i] == pytest.approx(lin[mode].real, rel=0.2), (key, mode)


def test_antiswing_damps_both_modes_and_its_reverse_undamps_them(rates):
    for i in (0, 1):
        assert rates["on"][i] < 1.4 * rates["off"][i] < 0  # at least 40 % faster decay
        assert rates["reversed"][i] > rates["off"][i]  # the wrong sign makes it worse
