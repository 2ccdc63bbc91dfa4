"""Controllers: the chapter's forms, model-freedom, logs, velocity estimation, seeds."""

import ast
import pathlib

import numpy as np
import pytest

import cranectl.control as control_pkg
from cranectl.control import (PD, PID, AntiSwingPID, Composite, VelocityEstimator,
                              WithVelocityEstimate)
from cranectl.control.pd_fcmac import PDFCMAC, make_networks, subsystem_inputs
from cranectl.metrics import summary
from cranectl.plant import CraneModel
from cranectl.reference import Circle
from cranectl.sim import Quantizer, simulate

LAMBDA_KP = (400.0, 400.0, 10.0)
KD = (80.0, 80.0, 10.0)


def test_controllers_never_import_the_plant_model():
    root = pathlib.Path(control_pkg.__file__).parent
    for f in root.glob("*.py"):
        if f.name == "builder.py":  # it puts a controller on its crane (the Catalogue part)
            continue
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            mods = []
            if isinstance(node, ast.ImportFrom):
                mods = [("." * node.level) + (node.module or "")]
            elif isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            for m in mods:
                assert "plant" not in m and "experiments" not in m, f"{f.name} imports {m}"


def _rand_state(rng):
    x = np.zeros(10)
    x[:5] = [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.1, 0.1),
             rng.uniform(-0.1, 0.1), rng.uniform(0.4, 1.0)]
    x[5:] = rng.normal(0, 0.2, 5)
    return x


def test_pd_is_the_chapter_form_and_fcmac_without_learning_adds_nothing():
    """-K_p e - K_d e_dot == -K r with K = K_d, r = e_dot + K_d^-1 K_p e (4.14)."""
    rng = np.random.default_rng(1)
    ref = Circle(R_d=0.7)
    pd = PD(LAMBDA_KP, KD)
    comp = PDFCMAC(LAMBDA_KP, KD, networks=make_networks(), learn=False)
    for _ in range(50):
        x, t = _rand_state(rng), rng.uniform(0, 30)
        u = pd(t, x, ref(t))
        r, e = comp.filtered_error(x, ref(t))
        np.testing.assert_allclose(u, -np.array(KD) * r, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(comp(t, x, ref(t)), u, atol=1e-12)  # W starts at zero


def test_fcmac_compensation_enters_with_minus_sign_and_learning_sign():
    """u = -K r - f_hat; after learning with r > 0 on R the compensation grows, so the
    line is pulled up harder (the sign the Lyapunov function requires)."""
    ref = Circle(radius=0.0, R_d=0.6)
    c = PDFCMAC(LAMBDA_KP, KD, networks=make_networks())
    x = np.zeros(10)
    x[4], x[9] = 0.7, 0.05  # below the reference, sinking: r_R > 0
    u0 = c(0.0, x, ref(0.0))
    for _ in range(100):
        c(0.0, x, ref(0.0))
    u1 = c(0.0, x, ref(0.0))
    assert c.log["f_hat_R"] > 0 and u1[2] < u0[2]


def test_fcmac_output_is_the_pd_law_minus_the_networks_output_computed_apart():
    """u = -K_d r - f_hat with r = e_dot + K_d^-1 K_p e from the state and reference, and
    f_hat the networks' output at the (4.12) inputs before this sample's learning step,
    evaluated by the NumPy forward pass (not the compiled law that produced u); the log
    holds the same r and f_hat."""
    from cranectl.fcmac import FCMACParams
    from cranectl.fcmac._fcmac import forward, scale

    rng = np.random.default_rng(7)
    ref = Circle(R_d=0.6)
    c = PDFCMAC(LAMBDA_KP, KD, networks=make_networks(law="full", k_w=50.0))
    assert c.fused
    for k in range(40):
        x, t = _rand_state(rng), 0.01 * k
        c(t, x, ref(t))  # learning moves the weights away from zero
    kp, kd = np.array(LAMBDA_KP), np.array(KD)
    for _ in range(5):
        x, t = _rand_state(rng), rng.uniform(0, 30)
        rs = ref(t)
        before = {k: v.copy() for k, v in c.state_dict().items()}
        u = c(t, x, rs)
        e = x[[0, 1, 4]] - rs.q[[0, 1, 4]]
        ed = x[[5, 6, 9]] - rs.qd[[0, 1, 4]]
        r = ed + kp / kd * e
        f_hat = np.empty(3)
        for a, (net, s) in enumerate(zip(c.nets, subsystem_inputs(x, e))):
            ax = "xyR"[a]
            params = FCMACParams(before[f"W_{ax}"], before[f"c_{ax}"], before[f"sigma_{ax}"])
            y, phi = forward(params, scale(net.config, s))
            f_hat[a] = y[0]
            # and each network remembers the firing strengths this output came from
            np.testing.assert_allclose(net.last_phi, phi, rtol=1e-9, atol=1e-15)
        assert np.abs(f_hat).min() > 1e-4  # the compensation is really there
        np.testing.assert_allclose(u, -kd * r - f_hat, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose([c.log[f"r_{ax}"] for ax in "xyR"], r, rtol=1e-12)
        np.testing.assert_allclose([c.log[f"f_hat_{ax}"] for ax in "xyR"], f_hat, rtol=1e-9,
                                   atol=1e-12)


def test_subsystem_inputs_follow_4_12():
    x = np.arange(10.0) + 1
    e = np.array([0.1, 0.2, 0.3])
    X, Y, R = subsystem_inputs(x, e)
    np.testing.assert_array_equal(X, [x[0], x[2], x[5], x[7], 0.1])
    np.testing.assert_array_equal(Y, [x[1], x[3], x[6], x[8], 0.2])
    np.testing.assert_array_equal(R, [x[4], x[9], 0.3])


def test_antiswing_is_the_pid_of_4_9_on_each_angle():
    """F_x = s (kp_a alpha + kd_a alpha_dot + ki_a ts sum of the earlier alphas), F_y the
    same on beta, F_R = 0: forward (positive) when the payload is ahead and swinging
    further, with its gains (not the chapter's defaults) and scale."""
    kp, kd, ki, sc, ts = np.array([3.0, 5.0]), np.array([7.0, 11.0]), np.array([2.0, 13.0]), 0.5, 0.02
    a = AntiSwingPID(kp=kp, kd=kd, ki=ki, ts=ts, scale=sc)
    rng = np.random.default_rng(3)
    total = np.zeros(2)
    for _ in range(6):
        x = np.zeros(10)
        x[4] = 0.6
        x[[2, 3, 7, 8]] = rng.normal(0, 0.05, 4)
        u = a(0.0, x, Circle()(0.0))
        ang, rate = x[[2, 3]], x[[7, 8]]
        np.testing.assert_allclose(u[:2], sc * (kp * ang + kd * rate + ki * ts * total),
                                   rtol=1e-12, atol=1e-15)
        assert u[2] == 0.0
        total += ang
    x = np.zeros(10)
    x[2], x[7] = 0.01, 0.02  # payload ahead in +X and swinging further: push forward
    assert AntiSwingPID()(0.0, x, Circle()(0.0))[0] > 0


def test_antiswing_composition():
    a = AntiSwingPID()
    x = np.zeros(10)
    x[2], x[7] = 0.01, 0.02
    u = a(0.0, x, Circle()(0.0))
    comp = Composite(PD(), AntiSwingPID())
    ref = Circle()(0.0)
    uc = comp(0.0, x, ref)
    np.testing.assert_allclose(uc, PD()(0.0, x, ref) + u)
    assert {"A1", "B1", "A2", "B2"} <= set(comp.log)


def test_pdfcmac_logs_what_a_user_needs():
    c = Composite(PDFCMAC(networks=make_networks(law="full")), AntiSwingPID())
    r = simulate(CraneModel("chapter"), c, Circle(R_d=0.6), 2.0)
    for n in ("f_hat_x", "f_hat_y", "f_hat_R", "r_x", "r_y", "r_R", "norm_W_x", "norm_c_y",
              "norm_sigma_R", "A2", "B2"):
        assert np.all(np.isfinite(r["ctrl." + n]))
    assert r["ctrl.norm_W_R"][-1] > 0


def test_same_seed_same_run_other_seed_other_run():
    def run(seed):
        c = Composite(PDFCMAC(LAMBDA_KP, KD, networks=make_networks(seed=seed)), AntiSwingPID())
        return simulate(CraneModel("chapter"), c, Circle(R_d=0.6), 10.0)

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a["ctrl.f_hat_x"], b["ctrl.f_hat_x"])
    assert np.abs(a.states - c.states).max() > 1e-6


def test_velocity_estimator_tracks_a_sinusoid():
    ts, w = 0.01, 2.0
    est = VelocityEstimator(ts=ts, tau=0.02)
    t = np.arange(0, 10, ts)
    q = np.zeros((len(t), 5))
    q[:, 0] = np.sin(w * t)
    v = np.array([est(qk)[0] for qk in q])
    # a first-order filter after a backward difference: lag ~ tau + ts/2
    lag = 0.02 + ts / 2
    true = w * np.cos(w * (t - lag))
    assert np.abs(v[200:] - true[200:]).max() < 0.01 * w


def test_estimated_and_true_velocity_paths_agree_in_closed_loop():
    """The rig-like path (quantised encoders, filtered differences) and the true-state
    path give nearly the same tracking; the estimator ignores the velocities passed."""
    ref = Circle(R_d=0.6, ramp_in=3.0)
    m = CraneModel("chapter")
    true = simulate(m, Composite(PID(LAMBDA_KP, KD, (20, 20, 1)), AntiSwingPID()), ref, 30.0)
    est = simulate(m, WithVelocityEstimate(Composite(PID(LAMBDA_KP, KD, (20, 20, 1)),
                                                     AntiSwingPID())), ref, 30.0, sensor=Quantizer())
    assert true.ok and est.ok
    st, se = summary(true), summary(est)
    for ax in ("x_w", "y_w", "R"):
        assert abs(se[f"rms_e_{ax}"] - st[f"rms_e_{ax}"]) < 0.1 * st[f"rms_e_{ax}"] + 1e-3
    # and the wrapper really ignores the velocities it is handed
    w = WithVelocityEstimate(PD())
    x = np.zeros(10)
    x[4] = 0.6
    u1 = w(0.0, x, ref(0.0))
    w.reset()
    x2 = x.copy()
    x2[5:] = 5.0
    np.testing.assert_array_equal(w(0.0, x2, ref(0.0)), u1)


def test_gain_validation_names_the_value():
    with pytest.raises(ValueError, match="nan"):
        PD(kp=(float("nan"), 1, 1))
    with pytest.raises(ValueError, match="-3"):
        PID(ki=(-3, 0, 0))
    with pytest.raises(ValueError, match="K_d"):
        PDFCMAC(kd=(0, 80, 10), networks=make_networks())


@pytest.mark.parametrize("build, word", [
    (lambda: PD(kp=(1.0, 2.0)), "kp"),
    (lambda: PID(ki=[[1.0, 2.0, 3.0]]), "ki"),
    (lambda: PD(kd="fast"), "kd"),
    (lambda: AntiSwingPID(kp=(1.0, 2.0, 3.0)), "kp"),
])
def test_gain_of_the_wrong_length_is_named(build, word):
    with pytest.raises(ValueError, match=rf"gain {word} must be"):
        build()


@pytest.mark.parametrize("learn", [True, False])
def test_fcmac_refuses_a_state_it_cannot_evaluate(learn):
    """A NaN in a network's inputs is refused, learning or not (never a NaN force)."""
    c = PDFCMAC(LAMBDA_KP, KD, networks=make_networks(), learn=learn)
    x = np.zeros(10)
    x[4] = 0.6
    x[2] = np.nan  # alpha: an input of the X subsystem
    with pytest.raises(ValueError, match="finite state"):
        c(0.0, x, Circle(R_d=0.6)(0.0))
    x[2] = 0.0
    assert np.all(np.isfinite(c(0.0, x, Circle(R_d=0.6)(0.0))))


def test_fcmac_logs_the_norms_of_the_parameters_it_holds_after_the_step():
    """norm_W/c/sigma_<axis> are the Frobenius norms of that network's parameters after
    the sample's learning step, computed here from state_dict."""
    rng = np.random.default_rng(5)
    ref = Circle(R_d=0.6)
    c = PDFCMAC(LAMBDA_KP, KD, networks=make_networks(law="full", k_w=50.0))
    for k in range(30):
        c(0.01 * k, _rand_state(rng), ref(0.01 * k))
        sd = c.state_dict()
        for ax in "xyR":
            for name, key in (("W", "W"), ("c", "c"), ("sigma", "sigma")):
                want = np.linalg.norm(sd[f"{key}_{ax}"])
                assert c.log[f"norm_{name}_{ax}"] == pytest.approx(want, rel=1e-12), (name, ax)
    assert c.log["norm_W_R"] > 0


def test_fcmac_learning_refuses_a_reference_it_cannot_learn_from():
    """A NaN reference velocity gives a NaN filtered error r: learning from it would
    poison the weights for good, so the call is refused and the weights stay."""
    from cranectl.reference import RefSample

    c = PDFCMAC(LAMBDA_KP, KD, networks=make_networks(), learn=True)
    x = np.zeros(10)
    x[4] = 0.6
    good = Circle(R_d=0.6)(0.0)
    c(0.0, x, good)
    before = {k: v.copy() for k, v in c.state_dict().items()}
    qd = good.qd.copy()
    qd[4] = np.nan
    with pytest.raises(ValueError, match="finite"):
        c(0.0, x, RefSample(good.q, qd, good.qdd))
    for k, v in c.state_dict().items():
        np.testing.assert_array_equal(v, before[k])
