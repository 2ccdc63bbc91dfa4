"""The crane and its linear controllers as python-control systems, against what they
must agree with: the model's Jacobian, CasADi's exact one, and cranectl's own
simulation of the same controller on the nonlinear crane."""

import numpy as np
import pytest

from cranectl import STATE_NAMES
from cranectl.control import registry
from cranectl.control.antiswing import DampedComposite, SwingDamper
from cranectl.control.pid import PD, PID
from cranectl.interop import control_sys as cs
from cranectl.plant import CraneModel
from cranectl.reference import RefSample
from cranectl.sim.loop import simulate

R0 = 0.8
STIFF = dict(kp=(400.0, 400.0, 200.0), kd=(80.0, 80.0, 60.0))


def test_the_crane_system_has_the_package_names_and_dt_convention():
    import control as ct

    sys = cs.crane_system("chapter")
    assert sys.state_labels == list(STATE_NAMES) == sys.output_labels
    assert sys.input_labels == ["F_x", "F_y", "F_R"]
    assert sys.dt == 0 and ct.isctime(sys, strict=True)
    d = cs.crane_system("chapter", dt=0.01)
    assert d.dt == 0.01 and ct.isdtime(d, strict=True)
    # the sampled crane is the simulator's held-input RK4 map
    model = CraneModel("chapter")
    x = np.zeros(10)
    x[4], x[2], x[5] = 0.7, 0.05, 0.1
    u = np.array([3.0, -2.0, -12.0])
    np.testing.assert_array_equal(d.dynamics(0.0, x, u), model.step(x, u, 1e-3, 10))
    np.testing.assert_array_equal(sys.dynamics(0.0, x, u), model.derivative(0.0, x, u))


@pytest.mark.parametrize("R,payload", [(0.4, None), (0.8, 2.0), (1.2, 0.6)])
def test_linearisation_equals_the_models_and_the_exact_jacobian(R, payload):
    import control as ct

    pytest.importorskip("casadi")
    import casadi as ca

    from cranectl.plant.casadi_model import casadi_dynamics

    lin = cs.linearize(R, payload)
    assert lin.state_labels == list(STATE_NAMES) and lin.input_labels == ["F_x", "F_y", "F_R"]
    p, x0, u0 = cs.operating_point(R, payload)
    A, B = CraneModel(p).linearize(x0, u0)
    np.testing.assert_allclose(lin.A, A, rtol=0, atol=1e-8 * np.abs(A).max())
    np.testing.assert_allclose(lin.B, B, rtol=0, atol=1e-8 * np.abs(B).max())
    # CasADi's automatic differentiation: an independent, exact Jacobian
    f = casadi_dynamics(p)
    x, u = ca.SX.sym("x", 10), ca.SX.sym("u", 3)
    jac = ca.Function("crane_jacobian", [x, u], [ca.jacobian(f(x, u), x), ca.jacobian(f(x, u), u)])
    Ae, Be = (np.array(m) for m in jac(x0, u0))
    np.testing.assert_allclose(lin.A, Ae, rtol=0, atol=1e-8 * np.abs(Ae).max())
    np.testing.assert_allclose(lin.B, Be, rtol=0, atol=1e-8 * np.abs(Be).max())
    # python-control's forward differences only agree to their own O(eps)
    fwd = ct.NonlinearIOSystem.linearize(cs.crane_system(p), x0, u0)
    assert np.abs(fwd.A - Ae).max() < 1e-3 * np.abs(Ae).max()
    # the payload mass enters: a heavier payload slows the swing
    assert np.isclose(B[9, 2], 1.0 / p.M_c, rtol=1e-6)


def test_bad_operating_points_are_refused_naming_the_value():
    with pytest.raises(ValueError, match="-0.5"):
        cs.linearize(-0.5)
    with pytest.raises(ValueError, match="payload.*0"):
        cs.linearize(0.8, payload=0.0)
    with pytest.raises(ValueError, match="dt"):
        cs.crane_system("chapter", dt=-1.0)


class _Step:
    def __init__(self, a):
        self.a = a

    def __call__(self, t):
        q = np.zeros(5)
        q[0], q[1], q[4] = self.a[0], self.a[1], R0 + self.a[2]
        return RefSample(q, np.zeros(5), np.zeros(5))


class _Held:
    """A controller plus the holding force (the linear forms are in deviations)."""

    def __init__(self, c, u0):
        self.c, self.u0, self.name, self.ts = c, u0, c.name, c.ts
        self.learning = False

    @property
    def log(self):
        return self.c.log

    def reset(self):
        self.c.reset()

    def __call__(self, t, x, ref):
        return np.asarray(self.c(t, x, ref)) + self.u0


def _mismatch(ctrl, a, hold, T=8.0):
    """Largest deviation of the nonlinear run from the linear loop's response, relative
    to the linear response's range, for each coordinate."""
    import control as ct

    p, x0, u0 = cs.operating_point(R0)
    cl = cs.closed_loop(cs.linearize(R0), cs.controller_system(ctrl, R=R0))
    N = int(round(T / ctrl.ts))
    t = np.arange(N + 1) * ctrl.ts
    U = np.zeros((9, N + 1))
    U[:3] = np.asarray(a)[:, None]
    lin = ct.forced_response(cl, t, U).outputs
    run = simulate(CraneModel(p), _Held(ctrl, u0) if hold else ctrl, _Step(a), T,
                   ts=ctrl.ts, x0=x0)
    assert run.status == "ok"
    return np.array([np.abs(run[n] - x0[i] - lin[i]).max() / np.abs(lin[i]).max()
                     for i, n in enumerate(STATE_NAMES[:5])])


#: The controllers of :func:`_controllers`, named at collection without building them (an
#: LQI design compiles the model's kernels).
NAMES = ("lqr+i", "pid+antiswing", "pd+damper", "pd+damper+lean")


def _controllers():
    model = CraneModel(cs.operating_point(R0)[0])
    return {
        "lqr+i": (registry.lqi_design(model, R0, 0.01), False),
        "pid+antiswing": (registry.build("pid+antiswing", ts=0.01), True),
        "pd+damper": (DampedComposite(PD(**STIFF), SwingDamper(kp=(400, 400), kd=(80, 80))),
                      True),
        "pd+damper+lean": (DampedComposite(PD(**STIFF), SwingDamper(
            kp=(400, 400), kd=(80, 80), lean_filter=5.0)), True),
    }


@pytest.mark.parametrize("name", NAMES)
def test_linear_loop_step_matches_the_nonlinear_simulation(name):
    ctrl, hold = _controllers()[name]
    a = np.array([0.01, 0.01, 0.005])
    m1 = _mismatch(ctrl, a, hold)
    assert np.all(m1 < 0.02), m1
    # and the mismatch is the crane's nonlinearity: relative to the move it halves with
    # the move (second order), where a wrong sign or gain would leave it as large
    m2 = _mismatch(ctrl, a / 2, hold)
    big = m1 > 1e-4
    assert big.any()
    np.testing.assert_allclose(m1[big] / m2[big], 2.0, rtol=0.2)


def test_interconnect_feedback_margins_and_bode_work_on_the_loop():
    import control as ct

    ctrl = _controllers()["lqr+i"][0]
    plant = ct.c2d(cs.linearize(R0), ctrl.ts, "zoh")
    K = cs.controller_system(ctrl)
    cl = cs.closed_loop(cs.linearize(R0), K)
    assert np.abs(cl.poles()).max() < 1.0  # the designed loop is stable
    # the same loop by feedback on the state: u = D_x x (+ the integrators)
    Kx = ct.ss(K.A, K.B[:, :10], K.C, K.D[:, :10], K.dt)
    fb = ct.feedback(plant, Kx, sign=+1)
    np.testing.assert_allclose(np.sort_complex(fb.poles()), np.sort_complex(cl.poles()),
                               atol=1e-9)
    # the loop broken at F_x: a positive gain margin, a Bode plot that draws
    ol = ct.interconnect([ct.ss(plant, name="plant", inputs=["F_x", "F_y", "F_R"],
                                outputs=list(STATE_NAMES)), ct.ss(Kx, name="K",
                                inputs=list(STATE_NAMES), outputs=["u_x", "F_y", "F_R"])],
                         inplist=["plant.F_x"], outlist=["K.u_x"], inputs="F_x",
                         outputs="u_x")
    gm, pm, *_ = ct.stability_margins(-ol)
    assert gm > 1.0 and pm > 10.0
    ct.bode_plot(-ol, omega_limits=(0.1, 100.0))


def test_controllers_without_a_linear_form_are_refused():
    with pytest.raises(ValueError, match="pd\\+fcmac.*no linear form"):
        cs.controller_system(registry.build("pd+fcmac", ts=0.01))
    with pytest.raises(ValueError, match="R="):
        cs.controller_system(registry.build("pd+damper", ts=0.01))
    with pytest.raises(ValueError, match="entry"):
        cs.controller_system(DampedComposite(PD(), SwingDamper(entry_time=5.0)), R=R0)


FORM_NAMES = NAMES + ("pd", "pid", "antiswing", "pd+damper-force", "damper-fixed",
                      "pid+damper-noreturn")


def _all_forms():
    out = {k: v[0] for k, v in _controllers().items()}
    out.update({
        "pd": PD(kp=(5.0, 6.0, 7.0), kd=(1.0, 2.0, 3.0), ts=0.02),
        "pid": PID(kp=(5.0, 6.0, 7.0), kd=(1.0, 2.0, 3.0), ki=(0.5, 0.6, 0.7), ts=0.02),
        "antiswing": registry.build("pd+antiswing", ts=0.01).antiswing,
        "pd+damper-force": DampedComposite(PD(**STIFF), SwingDamper(
            composition="force", kp=(400, 400), kd=(80, 80))),
        "damper-fixed": SwingDamper(composition="force", p_gain=(3.0, 4.0),
                                    d_gain=(-1.0, -2.0)),
        "pid+damper-noreturn": DampedComposite(PID(**STIFF, ki=(1.0, 2.0, 3.0)),
                                               SwingDamper(t_return=float("inf"))),
    })
    return out


def test_the_names_the_tests_take_are_the_controllers_built():
    assert tuple(_controllers()) == NAMES and tuple(_all_forms()) == FORM_NAMES


@pytest.mark.parametrize("name", FORM_NAMES)
def test_each_sample_of_the_linear_form_equals_a_call_of_the_controller(name):
    """Run the discrete form beside the controller on random inputs (the line held at
    the scheduling length R0, at rest, where the damper's gains are those of the form;
    small enough that no anti-windup acts): the forces, less LQR's design-point force,
    agree sample for sample."""
    c = _all_forms()[name]
    K = cs.controller_system(c, R=R0)
    assert K.dt == c.ts and K.output_labels == ["F_x", "F_y", "F_R"]
    rng = np.random.default_rng(3)
    s = np.zeros(K.nstates)
    c.reset()
    u0 = getattr(c, "u0", np.zeros(3))
    for k in range(40):
        x = rng.normal(size=10) * 0.005
        x[4], x[9] = R0, 0.0
        ref = RefSample(*(rng.normal(size=5) * 0.005 for _ in range(3)))
        ref.q[4] += R0
        for r in ref:  # the angles' references are zero
            r[2:4] = 0.0
        w = np.concatenate([x, ref.q[[0, 1, 4]], ref.qd[[0, 1, 4]], ref.qdd[[0, 1, 4]]])
        u = c(k * c.ts, x, ref) - u0
        np.testing.assert_allclose(K.C @ s + K.D @ w, u, rtol=1e-10, atol=1e-10)
        s = K.A @ s + K.B @ w


class _RandomSteps:
    """A reference of random steps of the actuated coordinates about (0, 0, R0), held
    for ``hold`` s each: small-signal excitation of every mode."""

    def __init__(self, seed, amp, T, hold=0.3):
        self.hold = hold
        self.v = np.random.default_rng(seed).uniform(-amp, amp, (int(T / hold) + 2, 3))

    def __call__(self, t):
        j = int(t / self.hold + 1e-9)
        q = np.zeros(5)
        q[0], q[1], q[4] = self.v[j, 0], self.v[j, 1], R0 + 0.5 * self.v[j, 2]
        return RefSample(q, np.zeros(5), np.zeros(5))


def test_closed_loop_poles_equal_those_fitted_from_a_small_signal_run():
    """Fit x[k+1] = M x[k] + N r[k] (crane state and the controller's integrals, by least
    squares) to cranectl's simulation of LQR + I on the nonlinear crane under small
    random reference steps; the fitted poles, as continuous-time rates ln(z) / ts, equal
    the python-control loop's to 1 %."""
    ctrl = _controllers()["lqr+i"][0]
    p, x0, _ = cs.operating_point(R0)
    T = 40.0
    run = simulate(CraneModel(p), ctrl, _RandomSteps(0, 0.005, T), T, ts=ctrl.ts, x0=x0)
    assert run.status == "ok"
    X = run.states - x0
    S = np.column_stack([run["ctrl." + k] for k in ("int_x", "int_y", "int_R")])
    S = np.vstack([np.zeros((1, 3)), S[:-1]])  # logged after the advance: s[k+1] at row k
    Z = np.hstack([X, S])
    r = np.column_stack([run["x_w_ref"], run["y_w_ref"], run["R_ref"] - R0])
    M, *_ = np.linalg.lstsq(np.hstack([Z[:-1], r[:-1]]), Z[1:], rcond=None)
    fitted = np.log(np.linalg.eigvals(M[:Z.shape[1]].T).astype(complex)) / ctrl.ts
    cl = cs.closed_loop(cs.linearize(R0), cs.controller_system(ctrl))
    poles = np.log(cl.poles().astype(complex)) / ctrl.ts
    assert len(poles) == len(fitted) == 13
    for s in poles:
        assert np.min(np.abs(fitted - s)) < 0.01 * abs(s), (s, fitted)
