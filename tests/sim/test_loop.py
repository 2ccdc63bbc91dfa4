"""The sampled-data loop: step convergence with Coulomb friction, references,
saturation, divergence, persistence."""

import numpy as np
import pytest

from cranectl.control import PD, PID, AntiSwingPID, Composite
from cranectl.metrics import summary
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle, PointToPoint
from cranectl.sim import SimResult, check_steps, simulate
from tests.sim.doubles import BreakingPD

STRONG = dict(kp=(200.0, 200.0, 300.0), kd=(120.0, 60.0, 60.0), ki=(20.0, 20.0, 40.0))


def _run(h, duration=20.0, params="chapter", ctrl=None, ref=None):
    ctrl = ctrl or Composite(PID(ts=0.01, u_max=(40.0,) * 3, **STRONG), AntiSwingPID())
    ref = ref or Circle(R_d=0.8, ramp_in=3.0)
    return simulate(CraneModel(params), ctrl, ref, duration, ts=0.01, h=h)


def test_coulomb_friction_result_converges_in_the_step():
    """A closed-loop metric changes by < 0.1 % when h is halved (1 ms -> 0.5 ms),
    and the change shrinks again on the next halving (the result has a limit)."""
    metric = []
    for h in (1e-3, 5e-4, 2.5e-4):
        r = _run(h)
        assert r.ok, r.status
        s = summary(r)
        metric.append(np.array([s["rms_e_x_w"], s["rms_e_y_w"], s["rms_e_R"],
                                s["rms_alpha_deg"], s["rms_beta_deg"]]))
    d1 = np.abs(metric[1] - metric[0]) / np.abs(metric[1])
    d2 = np.abs(metric[2] - metric[1]) / np.abs(metric[2])
    assert d1.max() < 1e-3, d1
    assert d2.max() <= d1.max() * 1.01


def test_friction_matters_in_the_metric():
    """The convergence test above is not vacuous: friction changes the metric a lot."""
    on = summary(_run(1e-3))["rms_e_x_w"]
    off = summary(_run(1e-3, params=preset("chapter").without_friction()))["rms_e_x_w"]
    assert abs(on - off) / off > 0.05


@pytest.mark.parametrize("ref", [Circle(R_d=0.7), Circle(R_d=0.7, ramp_in=4.0, laps=1.0, ramp_out=5.0),
                                 PointToPoint()])
def test_reference_derivatives_match_finite_differences(ref):
    ts = np.linspace(0.05, 45.0, 200)
    dt = 1e-5
    for t in ts:
        a, b, c = ref(t - dt), ref(t), ref(t + dt)
        np.testing.assert_allclose((c.q - a.q) / (2 * dt), b.qd, atol=1e-7)
        np.testing.assert_allclose((c.qd - a.qd) / (2 * dt), b.qdd, atol=1e-6)


def test_chapter_circle_is_the_printed_one():
    ref = Circle(radius=0.5, omega=0.2, R_d=0.8)
    for t in (0.0, 3.0, 17.0):
        s = ref(t)
        assert s.q[0] == pytest.approx(0.5 * np.sin(0.2 * t))
        assert s.q[1] == pytest.approx(0.5 * np.cos(0.2 * t))
        assert s.q[4] == 0.8


def test_circle_laps_and_rest():
    ref = Circle(ramp_in=5.0, laps=2.0, ramp_out=8.0)
    end = ref(ref.t_stop + 5.0)
    assert np.all(end.qd == 0) and np.all(end.qdd == 0)
    # the phase travelled is two laps: back at the start point
    np.testing.assert_allclose(end.q[:2], [0.0, 0.5], atol=1e-9)
    assert abs(ref(ref.t_stop - 1e-6).qd[:2]).max() < 1e-6


def test_saturation_is_applied_and_logged():
    ctrl = PD(kp=(2000.0, 2000.0, 2000.0), kd=(100.0, 100.0, 100.0))
    r = simulate(CraneModel("chapter"), ctrl, PointToPoint(start=(0, 0, 0.8), goal=(0.5, 0.4, 0.6),
                                                           duration=2.0, t0=0.0), 3.0)
    u_max = np.array(preset("chapter").limits.u_max)
    assert np.all(np.abs(r.inputs) <= u_max + 1e-12)
    assert r["sat_x"].sum() > 0
    cmd = np.column_stack([r["F_x_cmd"], r["F_y_cmd"], r["F_R_cmd"]])
    assert np.abs(cmd).max() > u_max.max()  # the cut is visible, not hidden


def test_divergence_stops_with_status_and_keeps_data():
    r = simulate(CraneModel("chapter"), PD(), Circle(R_d=0.8), 100.0)  # line runs out
    assert not r.ok and "R=" in r.status and "diverged" in r.status
    assert 1.0 < r.time[-1] < 100.0
    assert len(r["R"]) == len(r.time) and np.all(np.isfinite(r.states))


def test_steps_validation():
    assert check_steps(0.01, 1e-3) == 10
    with pytest.raises(ValueError, match="h=0.02"):
        check_steps(0.01, 0.02)
    with pytest.raises(ValueError, match="0.003"):
        check_steps(0.01, 0.003)
    with pytest.raises(ValueError, match="nan"):
        check_steps(float("nan"), 1e-3)


def test_pid_removes_constant_disturbance_and_antiwindup_limits_integral():
    # friction-free crane holding R against gravity: PID integral takes the load
    p = preset("chapter").without_friction()
    ref = Circle(radius=0.0, R_d=0.8)
    r = simulate(CraneModel(p), PID(kp=(50, 50, 50), kd=(40, 40, 40), ki=(20, 20, 20), u_max=p.limits.u_max),
                 ref, 60.0)
    assert r.ok
    assert abs(r["R"][-1] - 0.8) < 1e-3
    assert r["F_R"][-1] == pytest.approx(-p.M_c * p.g, rel=1e-2)
    # with a limit below the load the integral would wind up; clamping stops it
    tight = p.replace(limits=p.limits.__class__(u_max=(40.0, 40.0, 5.0)))
    c = PID(kp=(50, 50, 50), kd=(40, 40, 40), ki=(20, 20, 20), u_max=tight.limits.u_max)
    free = PID(kp=(50, 50, 50), kd=(40, 40, 40), ki=(20, 20, 20), u_max=None)
    r1 = simulate(CraneModel(tight), c, ref, 5.0)
    r2 = simulate(CraneModel(tight), free, ref, 5.0)
    assert abs(r1["ctrl.int_R"][-1]) < 0.5 * abs(r2["ctrl.int_R"][-1])


@pytest.mark.parametrize("ext", [".npz", ".csv"])
def test_result_roundtrip(tmp_path, ext):
    r = simulate(CraneModel("chapter"), Composite(PD(), AntiSwingPID()), Circle(), 2.0)
    p = r.save(tmp_path / ("run" + ext))
    back = SimResult.load(p)
    np.testing.assert_array_equal(back.time, r.time)
    for k, v in r.channels.items():
        np.testing.assert_array_equal(back[k], v)
    assert back.meta["controller"] == r.meta["controller"]
    assert back.status == r.status
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no temp files left
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask  # not the temp file's 0600


def test_result_mat_export(tmp_path):
    from scipy.io import loadmat

    r = simulate(CraneModel("chapter"), PD(), Circle(), 1.0)
    m = loadmat(r.save(tmp_path / "run.mat"))
    np.testing.assert_array_equal(m["x_w"].ravel(), r["x_w"])
    assert m["time"].shape == (len(r), 1)


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    r = simulate(CraneModel("chapter"), PD(), Circle(), 1.0)

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(np.lib.format, "write_array", boom)  # the archive's writer
    with pytest.raises(RuntimeError):
        r.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []


def test_a_run_starts_from_a_reset_controller():
    """simulate() resets the controller: running the same learning controller object
    twice gives the same run (a controller that kept its learned weights would not)."""
    from cranectl.control import registry

    ctrl = registry.build("pd+fcmac", ts=0.01, u_max=(40.0,) * 3, seed=3)
    a = simulate(CraneModel("chapter"), ctrl, Circle(R_d=0.8), 3.0)
    learned = float(a["ctrl.norm_W_x"][-1])
    assert learned > 0  # it did learn, so a missing reset would show
    b = simulate(CraneModel("chapter"), ctrl, Circle(R_d=0.8), 3.0)
    np.testing.assert_array_equal(a.states, b.states)
    assert b["ctrl.norm_W_x"][0] < learned


def test_hanging_state_is_at_rest_with_the_payload_straight_down():
    from cranectl.sim import hanging_state

    m = CraneModel("chapter")
    for x in (hanging_state(), hanging_state((0.2, -0.1, 0.0, 0.0, 0.5))):
        assert x.shape == (10,) and np.all(x[2:4] == 0) and np.all(x[5:] == 0)
        np.testing.assert_allclose(m.derivative(0.0, x, m.hanging_force()), 0.0, atol=1e-12)
    np.testing.assert_array_equal(hanging_state((0.2, -0.1, 0.0, 0.0, 0.5))[:5],
                                  [0.2, -0.1, 0.0, 0.0, 0.5])


def test_after_a_compiled_run_the_controller_holds_what_the_per_sample_loop_leaves():
    """The compiled loop writes the controller's state and last log back: the controller
    afterwards is the one the per-sample loop leaves (same learned state, same log)."""
    from cranectl.control.pd_fcmac import PDFCMAC, make_networks

    def build():
        return Composite(PDFCMAC(networks=make_networks()), AntiSwingPID())

    m, ref = CraneModel("chapter"), Circle(R_d=0.6, ramp_in=2.0)
    a, b = build(), build()
    ra = simulate(m, a, ref, 3.0, engine="compiled")
    rb = simulate(m, b, ref, 3.0, engine="python")
    assert ra.ok and rb.ok
    assert a.log.keys() == b.log.keys() and len(a.log) > 5
    for k in a.log:
        assert a.log[k] == pytest.approx(b.log[k], rel=1e-9, abs=1e-12), k
    for k, v in a.state_dict().items():
        np.testing.assert_allclose(v, b.state_dict()[k], rtol=1e-9, atol=1e-12)


def _returning(bad):
    """A PD whose forces are replaced by ``bad`` from its 11th sample on."""
    return BreakingPD(10, lambda u: bad)


@pytest.mark.parametrize("bad", [
    np.array([0.0, np.nan, 0.0]),  # the right shape, not finite
    np.array([1.0, 2.0]),  # finite, the wrong shape
    np.zeros((3, 1)),
])
def test_a_controller_returning_bad_forces_stops_the_run_naming_them(bad):
    """Either fault alone stops the run at the sample it came, with the forces in the
    status, and keeps what was computed before."""
    r = simulate(CraneModel("chapter"), _returning(bad), Circle(R_d=0.6), 1.0,
                 engine="python")
    assert r.status.startswith("controller returned non-finite or ill-shaped forces"), r.status
    assert "at t=0.100 s" in r.status and "\n" not in r.status  # one line, whatever the shape
    assert ("an array of shape (3, 1)" if bad.ndim > 1 else " ".join(repr(bad).split())) \
        in r.status
    assert len(r) == 11 and np.all(np.isfinite(r.states)) and np.all(np.isfinite(r.inputs))


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_run_ends_at_its_duration_with_the_state_it_reached(engine):
    """N samples of ts make N + 1 rows, from 0 to the duration; the last state is the one
    the last held force leads to (the per-sample loop and the compiled one alike)."""
    m = CraneModel("chapter")
    r = simulate(m, PD(), Circle(R_d=0.6), 0.5, engine=engine)
    assert r.ok and len(r) == 51
    assert r.time[0] == 0.0 and r.time[-1] == pytest.approx(0.5)
    np.testing.assert_allclose(r.states[-1], m.step(r.states[-2], r.inputs[-2], 1e-3, 10),
                               rtol=1e-12, atol=1e-12)


def test_a_per_sample_run_that_diverges_keeps_the_reference_at_the_stop():
    """The row of the stop holds the state out of range and the reference there."""
    ref = Circle(R_d=0.8)
    r = simulate(CraneModel("chapter"), PD(), ref, 100.0, engine="python")  # line runs out
    assert r.status.startswith("diverged: R="), r.status
    t = r.time[-1]
    assert r["R_ref"][-1] == ref(t).q[4] and r["x_w_ref"][-1] == ref(t).q[0]
    assert r["x_w_dot_ref"][-1] == ref(t).qd[0]


def test_auto_says_why_a_run_takes_the_per_sample_loop():
    """The reason in the result names what stood in the way, not another cause."""
    from cranectl.plant import COMPILED
    from cranectl.plant._kernels import KERNELS

    if not COMPILED:
        pytest.skip("Numba is off: every run takes the per-sample loop for that reason")
    r = simulate(CraneModel("chapter"), _returning(np.zeros(3)), Circle(R_d=0.6), 0.05)
    assert r.meta["engine_reason"] == "controller 'BreakingPD' (BreakingPD) has no compiled form"

    class Own:  # the same kernels, as an object of their own
        def __getattr__(self, name):
            return getattr(KERNELS, name)

    r = simulate(CraneModel("chapter", kernels=Own()), PD(), Circle(R_d=0.6), 0.05)
    assert r.meta["engine_reason"] == "the plant model has kernels of its own"
    assert "engine_reason" not in simulate(CraneModel("chapter"), PD(), Circle(R_d=0.6),
                                           0.05).meta
