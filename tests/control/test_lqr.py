"""The LQR baseline: the linearisation it is designed on, and the design itself."""

import numpy as np
import pytest

from cranectl.control.lqr import LQI, lqi_gains
from cranectl.experiments.chapter import ChapterSetup, lqi_baseline
from cranectl.metrics import summary
from cranectl.plant import CraneModel, Friction, preset
from cranectl.reference import Circle
from cranectl.sim import simulate


@pytest.mark.parametrize("name", ["chapter", "inteco"])
def test_linearisation_at_the_hanging_payload(name):
    p = preset(name).replace(friction=Friction.off())
    m = CraneModel(p)
    R = 0.6
    x0 = np.zeros(10)
    x0[4] = R
    A, B = m.linearize(x0, m.hanging_force())
    # swing with the rail / cart free: alpha_dd = -(g/R)(1 + M_c/(M_s+M_w)) alpha
    assert A[7, 2] == pytest.approx(-p.g / R * (1 + p.M_c / (p.M_s + p.M_w)), rel=1e-6)
    assert A[8, 3] == pytest.approx(-p.g / R * (1 + p.M_c / p.M_w), rel=1e-6)
    assert B[5, 0] == pytest.approx(1 / (p.M_s + p.M_w), rel=1e-6)
    assert B[6, 1] == pytest.approx(1 / p.M_w, rel=1e-6)
    assert B[9, 2] == pytest.approx(1 / p.M_c, rel=1e-6)
    np.testing.assert_allclose(A[:5, 5:], np.eye(5), atol=1e-8)


def test_lqi_design_stabilises_the_sampled_linear_loop():
    from scipy.linalg import expm

    setup = ChapterSetup()
    c = lqi_baseline(setup)
    p = preset("chapter")
    fr = p.friction
    m = CraneModel(p.replace(friction=Friction(0, fr.fv_x, 0, fr.fv_y, 0, fr.fv_R)))
    x0 = np.zeros(10)
    x0[4] = setup.R_d
    A, B = m.linearize(x0, m.hanging_force())
    na = 13
    Aa = np.zeros((na, na))
    Aa[:10, :10] = A
    Aa[10, 0] = Aa[11, 1] = Aa[12, 4] = 1.0
    Ba = np.zeros((na, 3))
    Ba[:10] = B
    E = expm(np.block([[Aa, Ba], [np.zeros((3, na + 3))]]) * setup.ts)
    Ad, Bd = E[:na, :na], E[:na, na:]
    K = np.hstack([c.Kx, c.Ki])
    rho = np.abs(np.linalg.eigvals(Ad - Bd @ K)).max()
    assert rho < 1.0
    # the gain is the LQ-optimal one for the stated weights: the Riccati solution from
    # scipy (another implementation than python-control's dlqr) gives the same K
    from scipy.linalg import solve_discrete_are

    from cranectl.control.registry import LQI_TOLERANCES

    tol = LQI_TOLERANCES
    Q = np.diag(np.concatenate([1 / np.square(np.broadcast_to(tol["state"], 10)),
                                1 / np.square(np.broadcast_to(tol["integral"], 3))]))
    Rw = np.diag(1 / np.square(np.broadcast_to(tol["force"], 3)))
    P = solve_discrete_are(Ad, Bd, Q, Rw)
    K_opt = np.linalg.solve(Rw + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    np.testing.assert_allclose(K, K_opt, rtol=1e-5, atol=1e-8 * np.abs(K_opt).max())


def test_lqi_tracks_the_circle_on_the_nonlinear_crane():
    setup = ChapterSetup()
    res = simulate(CraneModel("chapter"), lqi_baseline(setup), Circle(R_d=setup.R_d), 40.0)
    assert res.ok
    s = summary(res, 20.0)
    assert s["rms_e_x_w"] < 0.02 and s["rms_e_y_w"] < 0.02 and s["rms_e_R"] < 0.005


def test_lqi_validates_gains():
    with pytest.raises(ValueError, match="3 x 13"):
        LQI(np.zeros((3, 10)))
    with pytest.raises(ValueError):
        lqi_gains(np.zeros((10, 10)), np.zeros((10, 3)), 0.01, np.ones(10), -np.ones(3),
                  np.ones(3))
