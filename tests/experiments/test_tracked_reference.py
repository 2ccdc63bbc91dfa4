"""The analysis reconstructs the reference a swing damper shifted from the run's log:
the filtered error it computes must be the one the compensator used (an independent
implementation of the same law)."""

import numpy as np

from cranectl.control.config import ControllerConfig, build_controller
from cranectl.experiments.analysis import filtered_error_5
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle
from cranectl.sim import simulate


def test_reconstructed_reference_gives_the_compensators_filtered_error():
    cfg = ControllerConfig()  # PD + FCMAC + damper through the reference
    ctrl = build_controller(cfg, ts=0.01, warn=False)
    ref = Circle(R_d=0.6)
    res = simulate(CraneModel(preset("chapter")), ctrl, ref, 4.0, ts=0.01, h=2e-3)
    assert res.ok
    lam = np.array(cfg.position.kp) / np.array(cfg.position.kd)
    r5 = filtered_error_5(res, ref, lam, t_return=cfg.antiswing.t_return)
    shift = np.abs(res["ctrl.shift_x"]).max()
    assert shift > 1e-4  # the damper did shift the reference
    for i, a in ((0, "x"), (1, "y")):  # the run's last sample holds the previous log
        np.testing.assert_allclose(r5[:-1, i], res[f"ctrl.r_{a}"][:-1], atol=1e-9)
    # against the unshifted reference the errors differ by the shift's contribution
    plain = filtered_error_5(res, ref, lam, t_return=np.inf)
    assert np.abs(plain[:, 0] - res["ctrl.r_x"]).max() > 1e-3 * shift
