"""The LQR baseline: the linearisation it is designed on, and the design itself."""

import numpy as np
import pytest

from cranectl.control.lqr import LQI, augmented, lqi_gains, lqi_model
from cranectl.experiments.chapter import ChapterSetup, lqi_baseline
from cranectl.metrics import summary
from cranectl.plant import CraneModel, Friction, preset
from cranectl.reference import Circle, PointToPoint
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


@pytest.mark.parametrize("R,ts", [(0.6, 0.01), (1.2, 0.005), (0.3, 0.05)])
def test_the_sampled_design_model_is_the_exact_zero_order_hold(R, ts):
    """python-control's ZOH of the augmented crane: its poles are exp(s ts) of the
    continuous ones, its A_d is expm(A ts), and its B_d that of the block exponential
    (the exact hold, as the design discretised it before), to rounding."""
    from scipy.linalg import expm

    p = preset("chapter")
    m = CraneModel(p.viscous_only())
    x0 = np.zeros(10)
    x0[4] = R
    A, B = m.linearize(x0, m.hanging_force())
    Ad, Bd = lqi_model(A, B, ts)
    Aa, Ba = augmented(A, B)
    assert Ad.shape == (13, 13) and Bd.shape == (13, 3)
    z = np.sort_complex(np.linalg.eigvals(Ad))
    want = np.sort_complex(np.exp(np.linalg.eigvals(Aa) * ts))
    np.testing.assert_allclose(z, want, rtol=0, atol=1e-6)  # repeated poles at 1: ~sqrt(eps)
    np.testing.assert_allclose(Ad, expm(Aa * ts), rtol=0, atol=1e-12)
    E = expm(np.block([[Aa, Ba], [np.zeros((3, 16))]]) * ts)
    np.testing.assert_allclose(Bd, E[:13, 13:], rtol=0, atol=1e-12 * np.abs(Bd).max())
    assert Ad[10, 10] == Ad[11, 11] == Ad[12, 12] == 1.0  # the integrals hold their value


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


def test_bryson_weights_reproduce_the_chapter_constants_exactly():
    """The crane-scaled rule gives the chapter preset the weights it always had, so the
    chapter's baseline is unchanged."""
    from cranectl.control.registry import LQI_TOLERANCES, lqi_tolerances

    t = lqi_tolerances(preset("chapter"))
    assert {k: tuple(v) for k, v in t.items()} == {k: tuple(v) for k, v in
                                                   LQI_TOLERANCES.items()}


def test_bryson_weights_scale_with_the_drives_and_the_travel():
    from dataclasses import replace

    from cranectl.control.registry import lqi_tolerances

    p = preset("chapter")
    big = replace(p, limits=replace(p.limits, x=(-7.5, 7.5), y=(-3.75, 11.25), R=(0.5, 15.0),
                                    u_max=(400.0, 200.0, 4000.0), v_max=(3.0, 0.6, 0.3)))
    a, b = lqi_tolerances(p), lqi_tolerances(big)
    assert np.allclose(np.divide(b["force"], a["force"]), (10, 5, 100))
    assert np.allclose(np.divide(b["state"], a["state"]), (10, 10, 1, 1, 10, 10, 2, 1, 1, 1))
    assert np.allclose(np.divide(b["integral"], a["integral"]), 10)


def test_lqi_weighted_for_the_crane_tracks_far_better_than_the_lab_weights():
    """On the 20 t crane the lab rig's 10 N force tolerance leaves the LQR nearly idle;
    weights from the crane's own limits track a hoisting transfer an order better."""
    from cranectl.control.registry import LQI_TOLERANCES, lqi_design

    m = CraneModel("industrial")
    ref = PointToPoint(start=(-5.0, -3.0, 8.0), goal=(5.0, 3.0, 6.0), duration=20.0, t0=1.0)
    ise = []
    for tol in (None, LQI_TOLERANCES):
        r = simulate(m, lqi_design(m, 8.0, 0.01, tol), ref, 30.0, h=2e-3)
        assert r.ok
        e = np.array([r[a] - r[a + "_ref"] for a in ("x_w", "y_w", "R")])
        ise.append(float(np.sum(e ** 2) * 0.01))
    assert ise[0] < 0.1 * ise[1]
