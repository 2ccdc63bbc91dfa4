"""The Lyapunov argument of Theorem 4.1 checked along closed-loop runs, the true
uncertainty f(s) against the compensator's estimate, and the linear swing modes."""

import numpy as np
import pytest

from cranectl.control.pd_fcmac import PDFCMAC, make_networks
from cranectl.experiments import analysis
from cranectl.plant import CraneModel
from cranectl.reference import Circle
from cranectl.sim import simulate

KD = np.array([80.0, 80.0, 10.0])
KP = KD * np.array([5.0, 5.0, 1.0])  # the lambda reading: Lambda = (5, 5, 1) 1/s
MODEL = CraneModel("chapter")
REF = Circle(R_d=0.6)

# one process for the module: its tests share the two runs of the module fixture
pytestmark = pytest.mark.xdist_group("lyapunov")



class _Flipped:
    """A network whose learning law has the opposite sign (for the can-fail check)."""

    def __init__(self, net):
        self.net = net

    def __getattr__(self, k):
        return getattr(self.net, k)

    def __call__(self, x):
        return self.net(x)

    def learn(self, x, r, dt):
        self.net.learn(x, -np.asarray(r), dt)


def _run(flip=False, duration=60.0):
    nets = make_networks(law="weights", seed=0)
    if flip:
        nets = [_Flipped(n) for n in nets]
    res = simulate(MODEL, PDFCMAC(KP, KD, networks=nets, record=True), REF, duration)
    ly = analysis.lyapunov(MODEL, res, REF, KP / KD, k_w=10.0)
    return res, ly


@pytest.fixture(scope="module")
def runs():
    return {"right": _run(False), "flipped": _run(True)}


def _bounded(res, ly):
    V = ly["V"]
    return res.ok and V[-1] <= V[0] and V.max() <= 1.01 * V[0]


def _decreases_when_r_large(ly, q=0.8, need=0.9):
    V, rn = ly["V"], ly["r_norm"]
    big = rn[:-1] > np.quantile(rn, q)
    return float(np.mean(np.diff(V)[big] < 0)) >= need


def test_V_bounded_along_the_run(runs):
    res, ly = runs["right"]
    assert _bounded(res, ly), (res.status, ly["V"][0], ly["V"].max(), ly["V"][-1])
    # the flipped learning law breaks it (the check can fail)
    assert not _bounded(*runs["flipped"])


def test_V_decreases_whenever_r_is_large(runs):
    assert _decreases_when_r_large(runs["right"][1])
    assert not _decreases_when_r_large(runs["flipped"][1])


def test_f_hat_tracks_the_true_uncertainty(runs):
    res, ly = runs["right"]
    cmp = analysis.compare_estimate(res, ly["f_true"], t0=30.0)
    assert cmp["R"]["corr"] > 0.95 and cmp["R"]["rms_gap"] < 0.3 * cmp["R"]["rms_f"]
    assert cmp["x"]["corr"] > 0.3 and cmp["y"]["corr"] > 0.3


def test_true_uncertainty_satisfies_the_error_dynamics():
    """f from the closed form equals M r_dot + C r - tau_pos computed from the run by
    finite differences (an independent route to (4.11))."""
    from cranectl.control import PD

    res = simulate(MODEL, PD(KP, KD), REF, 5.0, h=1e-4)
    f = analysis.true_uncertainty(MODEL, res, REF, KP / KD)
    r5 = analysis.filtered_error_5(res, REF, KP / KD)
    dt = res.time[1] - res.time[0]
    X = res.states
    for k in range(50, 450, 37):
        # r jumps at samples (the force is held); use the one-sided slope inside a step
        rdot = (r5[k + 1] - r5[k]) / dt
        M = MODEL.mass_matrix(X[k, :5])
        C = MODEL.coriolis_matrix(X[k, :5], X[k, 5:])
        lhs = (M @ rdot + C @ r5[k])[[0, 1, 4]] - np.array([res["F_x"][k], res["F_y"][k],
                                                              res["F_R"][k]])
        np.testing.assert_allclose(lhs, f[k], atol=0.05 * (1 + np.abs(f[k]).max()))


def test_linear_swing_modes():
    """The anti-swing PID adds damping to both swing modes behind the soft (faithful)
    position loop, more in beta than in alpha; behind the stiff (lambda) loop it makes
    the alpha mode grow."""
    s1 = np.array([2.5, 15.0]), np.array([18.0, 10.0])
    soft_off = analysis.swing_modes(MODEL, (5, 5, 1), KD)
    soft_on = analysis.swing_modes(MODEL, (5, 5, 1), KD, *s1)
    stiff_off = analysis.swing_modes(MODEL, KP, KD)
    stiff_on = analysis.swing_modes(MODEL, KP, KD, *s1)
    for m in (soft_off, stiff_off):  # without anti-swing: sqrt(g/R (1 + ...)) and damped
        assert all(v.real < 0 for v in m.values())
        assert abs(m["alpha"].imag - np.sqrt(9.81 / 0.6)) < 0.1 * np.sqrt(9.81 / 0.6)
    assert soft_on["alpha"].real < soft_off["alpha"].real
    assert soft_on["beta"].real < soft_off["beta"].real
    assert soft_on["alpha"].real / soft_off["alpha"].real < soft_on["beta"].real / soft_off["beta"].real
    assert stiff_on["alpha"].real > 0 > stiff_off["alpha"].real


def test_coupling_D_enters_the_uncertainty_with_the_sign_of_4_7():
    """With the anti-swing law on, D = (A_2, B_2, 0) acts on the plant. The closed form
    of f must equal M r_dot + C r - tau_pos from the run (tau_pos = A_1, B_1, F_R: the
    position law alone) with D entering as (4.7) puts it, +D; the printed -D of (4.10)
    is off by 2 D, which this run makes large enough to see."""
    from cranectl.control import PD, AntiSwingPID, Composite

    res = simulate(MODEL, Composite(PD(KP, KD), AntiSwingPID()), REF, 5.0, h=1e-4)
    f = analysis.true_uncertainty(MODEL, res, REF, KP / KD)
    r5 = analysis.filtered_error_5(res, REF, KP / KD)
    dt = res.time[1] - res.time[0]
    X = res.states
    D = np.column_stack([res["ctrl.A2"], res["ctrl.B2"], np.zeros(len(res))])
    assert np.all(np.abs(np.column_stack([res["F_x_cmd"], res["F_y_cmd"]]))
                  <= np.array(MODEL.params.limits.u_max[:2]))  # no saturation cut in D
    checked = 0
    for k in range(50, 450, 37):
        rdot = (r5[k + 1] - r5[k]) / dt
        M = MODEL.mass_matrix(X[k, :5])
        C = MODEL.coriolis_matrix(X[k, :5], X[k, 5:])
        tau_pos = np.array([res["ctrl.A1"][k], res["ctrl.B1"][k], res["F_R"][k]])
        lhs = (M @ rdot + C @ r5[k])[[0, 1, 4]] - tau_pos
        tol = 0.05 * (1 + np.abs(f[k]).max())
        np.testing.assert_allclose(lhs, f[k], atol=tol)
        if np.abs(2 * D[k]).max() > 3 * tol:  # here the printed sign would fail
            assert np.abs(lhs - (f[k] - 2 * D[k])).max() > tol
            checked += 1
    assert checked >= 3, "D was too small in this run to tell the signs apart"
