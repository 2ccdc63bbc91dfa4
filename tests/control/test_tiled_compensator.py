"""The tiled FCMAC as the compensator of (4.14), chosen by name."""

import numpy as np

from cranectl.control import registry
from cranectl.fcmac import TiledFCMAC
from cranectl.plant import CraneModel
from cranectl.reference import Circle
from cranectl.sim import simulate


def test_registry_builds_pd_with_tiled_compensation_and_it_learns():
    ctrl = registry.build("pd+tiled+antiswing", ts=0.01)
    nets = ctrl.position.nets
    assert len(nets) == 3 and all(isinstance(n, TiledFCMAC) for n in nets)
    assert [n.config.n_inputs for n in nets] == [5, 5, 3]
    res = simulate(CraneModel("chapter"), ctrl, Circle(R_d=0.6), 2.0)
    assert res.ok
    # the line runs out under the weak PD (faithful gains): the R subsystem learns to carry
    # the load, its estimate climbing steadily towards +M_c g (u_R = -K r_R - f_hat_R)
    f_R = res["ctrl.f_hat_R"]
    assert f_R[0] == 0 and f_R[-1] > 0.05
    assert np.all(np.diff(f_R[::50]) > 0)
    assert np.all(np.isfinite(res["ctrl.norm_W_x"]))
