"""What a run checks before it starts and how it says why it stopped: memory and work
bounds, a sample that is not a whole run, references that are not numbers, controllers
that raise, and an integrator beyond its step-size limit told from a crane that leaves
its range."""

import time

import numpy as np
import pytest

from cranectl.control import PD, PID, AntiSwingPID, Composite, registry
from cranectl.plant import CraneModel
from cranectl.reference import Circle, Reference
from cranectl.sim import simulate
from cranectl.sim.batch import RunSpec, run_spec
from cranectl.sim.checks import BYTES_PER_SAMPLE, DEFAULT_LOG_ENTRIES, check_x0, plan_run
from tests.sim.doubles import BreakingPD

STRONG = dict(kp=(200.0, 200.0, 300.0), kd=(120.0, 60.0, 60.0), ki=(20.0, 20.0, 40.0))


def _pid(ts=0.01):
    return Composite(PID(ts=ts, u_max=(40.0,) * 3, **STRONG), AntiSwingPID(ts=ts))


def test_huge_duration_refused_with_the_memory_it_needs():
    """1e9 s at 10 ms is 1e11 samples: refused before allocating, saying how much."""
    t0 = time.perf_counter()
    with pytest.raises(MemoryError, match=r"would need about [\d.]+ [kMGTPE]?B of memory"):
        simulate(CraneModel("chapter"), PD(), Circle(), 1e9)
    assert time.perf_counter() - t0 < 5.0


def test_memory_estimate_grows_with_the_run_and_is_checked_against_what_is_free():
    a = plan_run(10.0, 0.01, 1e-3, memory=10**12)
    b = plan_run(20.0, 0.01, 1e-3, memory=10**12)
    assert a.n_samples == 1000 and b.n_samples == 2000
    assert (b.bytes_needed - a.bytes_needed) == pytest.approx(a.bytes_needed, rel=1e-2)
    assert a.bytes_needed >= 1001 * BYTES_PER_SAMPLE
    # the same run refused when only a tenth of what it needs is free
    with pytest.raises(MemoryError, match="duration=10 s"):
        plan_run(10.0, 0.01, 1e-3, memory=a.bytes_needed // 10)
    plan_run(10.0, 0.01, 1e-3, memory=2 * a.bytes_needed)  # and accepted with enough


@pytest.mark.parametrize("kw, needle", [
    (dict(ts=0.01, h=1e-12), "substeps per sample"),
    (dict(ts=1e12, h=1e-3), r"1e\+15 RK4 substeps"),
])
def test_absurd_steps_refused_at_once(kw, needle):
    """A sample of 1e10 RK4 substeps, or a sample time of 1e12 s, used to hang."""
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=needle):
        simulate(CraneModel("chapter"), PD(ts=kw["ts"]), Circle(), 1.0, **kw)
    assert time.perf_counter() - t0 < 5.0


def test_work_bound_names_max_steps():
    with pytest.raises(ValueError, match="max_steps"):
        simulate(CraneModel("chapter"), PD(), Circle(), 10.0, max_steps=5000)
    r = simulate(CraneModel("chapter"), PD(), Circle(), 0.5, max_steps=5000)
    assert r.ok and len(r) == 51


def test_duration_shorter_than_a_sample_is_refused():
    with pytest.raises(ValueError, match="shorter than one sample"):
        simulate(CraneModel("chapter"), PD(), Circle(), 0.004)


class _BadAfter(Reference):
    """A circle whose samples become NaN from ``t_bad`` on."""

    def __init__(self, t_bad):
        self.c = Circle(R_d=0.8)
        self.t_bad = t_bad

    def __call__(self, t):
        s = self.c(t)
        if t >= self.t_bad:
            s.q[0] = np.nan
        return s


def test_nan_reference_is_blamed_on_the_reference_and_data_kept():
    r = simulate(CraneModel("chapter"), PD(), _BadAfter(0.5), 2.0)
    assert not r.ok
    assert r.status.startswith("reference returned non-finite q")
    assert "controller" not in r.status
    assert r.time[-1] == pytest.approx(0.5)
    assert np.all(np.isfinite(r.states))
    assert np.all(np.isfinite(r["x_w_ref"][:-1])) and np.isnan(r["x_w_ref"][-1])


def _raises(u):
    raise ZeroDivisionError("boom")


def test_controller_that_raises_keeps_the_data_so_far():
    r = simulate(CraneModel("chapter"), BreakingPD(30, _raises), Circle(), 2.0)
    st = r.status  # what raised, its message and when, on one line
    assert st.startswith("controller raised") and "\n" not in st
    assert "ZeroDivisionError" in st and "boom" in st and "t=0.300 s" in st
    assert len(r) == 31 and r.time[-1] == pytest.approx(0.3)
    assert np.all(np.isfinite(r.states))
    with pytest.raises(ZeroDivisionError):
        simulate(CraneModel("chapter"), BreakingPD(30, _raises), Circle(), 2.0, on_error="raise")
    with pytest.raises(ValueError, match="on_error"):
        simulate(CraneModel("chapter"), PD(), Circle(), 1.0, on_error="ignore")


def test_integrator_instability_is_reported_as_such():
    """The same loop sampled at 50 ms: with h = 10 ms it tracks; with h = 50 ms RK4 is
    beyond its stability limit and the state leaves the range within a second. That is
    the integrator's, and the status says so."""
    ref = Circle(R_d=0.8, ramp_in=3.0)
    fine = simulate(CraneModel("chapter"), _pid(0.05), ref, 5.0, ts=0.05, h=0.01)
    assert fine.ok, fine.status
    coarse = simulate(CraneModel("chapter"), _pid(0.05), ref, 5.0, ts=0.05, h=0.05)
    assert coarse.status.startswith("integrator unstable: the RK4 step h=0.05 s"), coarse.status
    assert "diverged" in coarse.status and "use a smaller h" in coarse.status


def test_physical_divergence_is_not_blamed_on_the_integrator():
    """PD without an integral lets the line run out (a real loss of the load): the
    status stays a divergence."""
    r = simulate(CraneModel("chapter"), PD(), Circle(R_d=0.8), 100.0)
    assert r.status.startswith("diverged: R="), r.status


@pytest.mark.parametrize("name", registry.names())
def test_every_channel_has_a_unit(name):
    """sat_* and ctrl.* included: nothing is unitless by omission."""
    r = run_spec(RunSpec(name, duration=0.05))
    missing = sorted(k for k in r.channels if r.units.get(k) in (None, "", "?"))
    assert not missing, missing
    # the memory estimate's count of log entries, before a controller says, covers it
    assert sum(k.startswith("ctrl.") for k in r.channels) <= DEFAULT_LOG_ENTRIES
    assert r.units["sat_x"] == "1"


class _Returns(Reference):
    def __init__(self, what):
        self.what = what

    def __call__(self, t):
        return self.what


@pytest.mark.parametrize("what, needle", [
    (None, "not (q, qd, qdd)"),
    ((np.zeros(5), np.zeros(5)), "not (q, qd, qdd)"),
    ((np.zeros(3), np.zeros(5), np.zeros(5)), "q has shape (3,)"),
    (("a", "b", "c"), "not (q, qd, qdd)"),
])
def test_a_reference_that_is_not_a_sample_is_refused_at_the_start(what, needle):
    """It used to fail with AttributeError: 'NoneType' object has no attribute 'q'."""
    with pytest.raises(ValueError) as e:
        simulate(CraneModel("chapter"), PD(), _Returns(what), 1.0)
    assert needle in str(e.value) and "t=0.000 s" in str(e.value)


def test_crane_model_of_something_else_is_a_type_error():
    with pytest.raises(TypeError, match="preset name or CraneParams, got 5"):
        CraneModel(5)


def test_reference_range_check_covers_the_start_of_the_run():
    from cranectl.plant import preset
    from cranectl.sim.checks import reference_out_of_range

    class EarlyExcursion(Reference):
        """In range except between 0.2 and 0.4 s, where x_w is at 2 m."""

        def __init__(self):
            self.c = Circle(R_d=0.6)

        def __call__(self, t):
            s = self.c(t)
            if 0.2 <= t <= 0.4:
                s.q[0] = 2.0
            return s

    lim = preset("chapter").limits
    msg = reference_out_of_range(EarlyExcursion(), 10.0, lim, n=1001)
    assert msg is not None and "x_w=2 m" in msg
    assert reference_out_of_range(Circle(R_d=0.6), 10.0, lim) is None


def test_a_one_sample_run_holds_its_force_at_the_end():
    x0 = np.zeros(10)
    x0[:5] = (0.1, 0.4, 0.0, 0.0, 0.5)  # off the reference: every force is non-zero
    r = simulate(CraneModel("chapter"), PD(), Circle(R_d=0.6), 0.01, x0=x0)
    assert len(r) == 2 and r.ok
    for f in ("F_x", "F_y", "F_R", "F_x_cmd", "F_R_cmd"):
        assert r[f][1] == r[f][0]
    assert np.all(r.inputs[0] != 0.0)  # not a hold of zeros


@pytest.mark.parametrize("force, ok", [
    (lambda t: np.array([0.0, 0.0, -1.0]), True),
    (lambda t: np.zeros(2), False),
    (lambda t: np.zeros((3, 1)), False),
    (lambda t: np.array([0.0, np.nan, 0.0]), False),
])
def test_payload_force_callable_is_checked_at_each_sample(force, ok):
    run = lambda: simulate(CraneModel("chapter"), PD(), Circle(R_d=0.6), 0.05,  # noqa: E731
                           payload_force=force)
    if ok:
        assert run().ok
    else:
        with pytest.raises(ValueError, match="payload_force"):
            run()


def _fine_run(model, x0, u, ts, n_sub, n, kick_at=None, kick=0.0):
    """States of ``n`` samples integrated with the 16 times finer steps that
    classify_stop compares with (so every sample's error is 0), except sample
    ``kick_at``, whose end state is moved by ``kick`` times its change of state."""
    h = ts / n_sub
    X = np.empty((n + 1, 10))
    X[0] = x0
    for j in range(n):
        X[j + 1] = model.step(X[j], u, h / 16, 16 * n_sub)
        if j == kick_at:
            change = np.max(np.abs(X[j + 1] - X[j]))
            X[j + 1, 7] += kick * change  # one component: the max-norm error is |kick| change
    return X, np.tile(u, (n + 1, 1))


@pytest.mark.parametrize("kick, says", [
    (0.3, "at worst 30 % of it"),  # beyond the 5 % limit, below the change itself
    (0.06, "at worst 6 % of it"),
    (250.0, "at worst more than 100 times it"),
])
def test_classify_stop_reports_the_first_unstable_sample_and_the_worst_error(kick, says):
    from cranectl.sim.checks import classify_stop

    m = CraneModel("chapter")
    x0 = np.zeros(10)
    x0[4], x0[2] = 0.7, 0.2  # swinging: every sample changes the state
    u = m.hanging_force()
    ts, n_sub = 0.01, 10
    X, U = _fine_run(m, x0, u, ts, n_sub, 30, kick_at=25, kick=kick)
    st = classify_stop(m, X, U, 30, ts, n_sub, "diverged: alpha=2 outside [-1.2, 1.2]")
    assert st.startswith("integrator unstable: the RK4 step h=0.001 s"), st
    assert "from t=0.250 s on" in st and says in st, st
    assert st.endswith("; diverged: alpha=2 outside [-1.2, 1.2]")


def test_classify_stop_leaves_a_physical_divergence_and_other_stops_alone():
    from cranectl.sim.checks import classify_stop

    m = CraneModel("chapter")
    x0 = np.zeros(10)
    x0[4], x0[2] = 0.7, 0.2
    u = m.hanging_force()
    X, U = _fine_run(m, x0, u, 0.01, 10, 30, kick_at=25, kick=0.04)  # below the 5 % limit
    st = "diverged: alpha=2 outside [-1.2, 1.2]"
    assert classify_stop(m, X, U, 30, 0.01, 10, st) == st
    X, U = _fine_run(m, x0, u, 0.01, 10, 30, kick_at=5, kick=0.3)  # before the window
    assert classify_stop(m, X, U, 30, 0.01, 10, st) == st
    X, U = _fine_run(m, x0, u, 0.01, 10, 30, kick_at=25, kick=0.3)
    assert classify_stop(m, X, U, 30, 0.01, 10, "controller raised") == "controller raised"


@pytest.mark.parametrize("n, text", [
    (999, "999 B"), (1000, "1.0 kB"), (999_900, "999.9 kB"), (1e6, "1.0 MB"),
    (2.5e9, "2.5 GB"), (1e18, "1.0 EB"), (3e21, "3000.0 EB"),
])
def test_byte_counts_are_printed_with_the_unit_that_keeps_them_below_1000(n, text):
    from cranectl.sim.checks import _si_bytes

    assert _si_bytes(n) == text


def _limits():
    from cranectl.plant import Limits

    return Limits(x=(-0.5, 0.7), y=(-0.4, 0.6), R=(1.0, 1.5), angle_max=0.9, margin=0.25)


@pytest.mark.parametrize("i, name, lo, hi", [
    (0, "x_w", -0.75, 0.95), (1, "y_w", -0.65, 0.85), (4, "R", 0.75, 1.75),
    (2, "alpha", -0.9, 0.9), (3, "beta", -0.9, 0.9),
])
def test_out_of_range_bounds_are_the_travel_with_its_margin(i, name, lo, hi):
    from cranectl.sim.checks import out_of_range

    lim = _limits()
    x = np.zeros(10)
    x[4] = 1.2
    for v in (lo, hi, lo + 1e-9, hi - 1e-9):  # on the bound is inside
        x[i] = v
        assert out_of_range(x, lim) is None, (name, v)
    for v in (lo - 1e-6, hi + 1e-6):
        x[i] = v
        msg = out_of_range(x, lim)
        assert msg is not None and msg.startswith(f"{name}=") and f"[{lo:.4g}, {hi:.4g}]" in msg


def test_out_of_range_line_never_below_a_millimetre():
    from cranectl.plant import Limits
    from cranectl.sim.checks import out_of_range

    lim = Limits(R=(0.05, 1.5), margin=0.5)  # R_lo - margin is negative: 1 mm is the floor
    x = np.zeros(10)
    x[4] = 0.0011
    assert out_of_range(x, lim) is None
    x[4] = 0.0009
    assert out_of_range(x, lim).startswith("R=")


def test_progress_goes_from_0_to_1_in_order():
    got = []
    r = simulate(CraneModel("chapter"), _pid(), Circle(R_d=0.6), 10.0, engine="python",
                 progress=got.append)
    assert r.ok and got[-1] == 1.0
    assert all(0.0 <= g <= 1.0 for g in got) and got == sorted(got)
    assert len(got) >= 5 and 0.15 < got[1] < 0.25  # every 200 samples of 1000


@pytest.mark.parametrize("shape", [(10, 1), (1, 10), (2, 5)])
def test_an_initial_state_of_another_shape_is_refused_in_one_line_naming_it(shape):
    """x0 is refused, not reshaped, as every array argument of the wrong shape is; the
    message is one line (not the array's rows) and names the shape."""
    x0 = np.zeros(shape)
    x0.flat[4] = 0.6  # a valid state, only in the wrong shape
    with pytest.raises(ValueError) as e:
        simulate(CraneModel("chapter"), PD(), Circle(R_d=0.6), 0.05, x0=x0)
    msg = str(e.value)
    assert "\n" not in msg and "x0" in msg and f"shape {shape}" in msg, msg


def test_an_initial_state_with_a_non_finite_entry_names_it():
    x0 = np.zeros(10)
    x0[4], x0[7] = 0.6, np.nan
    with pytest.raises(ValueError, match=r"x0 .* alpha_dot=nan \(x0\[7\]\)"):
        simulate(CraneModel("chapter"), PD(), Circle(R_d=0.6), 0.05, x0=x0)


class _Far(Reference):
    """The chapter's circle, with x_w at ``far`` from ``t_far`` on."""

    def __init__(self, far, t_far=0.0):
        self.c, self.far, self.t_far = Circle(R_d=0.6), far, t_far

    def __call__(self, t):
        s = self.c(t)
        if t >= self.t_far - 1e-12:
            s.q[0] = self.far
        return s


def test_a_reference_far_beyond_the_crane_is_refused_at_the_start_naming_it():
    with pytest.raises(ValueError, match=r"x_w=1e\+300 .*beyond the crane's range") as e:
        simulate(CraneModel("chapter"), PD(), _Far(1e300), 1.0)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("far", [1e300, -1e300, 3.0])
def test_a_reference_beyond_the_crane_mid_run_stops_it_naming_the_value(engine, far):
    """Not "ok": the run stops at the first sample asking for a position the crane cannot
    reach (beyond its travel and the margin), keeping what came before."""
    m = CraneModel("chapter")
    lim = m.params.limits
    x0 = np.zeros(10)
    x0[:5] = Circle(R_d=0.6)(0.0).q
    r = simulate(m, PD(), _Far(far, t_far=0.3), 1.0, x0=x0, engine=engine)
    assert not r.ok
    assert r.status.startswith(f"reference asks for x_w={far:.4g} outside "
                               f"[{lim.x[0] - lim.margin:.4g}, {lim.x[1] + lim.margin:.4g}] "
                               f"at t=0.300 s"), r.status
    assert len(r) == 31 and np.all(np.isfinite(r.states))
    assert np.isnan(r["x_w_ref"][-1]) and np.all(np.isfinite(r["x_w_ref"][:-1]))


@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("edge", ["near", "upper", "lower"])
def test_a_reference_at_the_edge_of_the_range_runs(engine, edge):
    """Up to the travel plus the margin is the crane's range: a run to it is not refused,
    on either bound itself included (as :func:`out_of_range` counts it)."""
    m = CraneModel("chapter")
    lim = m.params.limits
    x0 = np.zeros(10)
    x0[:5] = Circle(R_d=0.6)(0.0).q
    far = {"near": lim.x[1] + 0.99 * lim.margin, "upper": lim.x[1] + lim.margin,
           "lower": lim.x[0] - lim.margin}[edge]
    r = simulate(m, PD(), _Far(far, t_far=0.3), 0.5, x0=x0, engine=engine)
    assert not r.status.startswith("reference"), r.status


def _result_bytes(r) -> int:
    return r.time.nbytes + sum(np.asarray(v).nbytes for v in r.channels.values())


@pytest.mark.parametrize("duration", [0.01, 0.02, 2.0])
@pytest.mark.parametrize("make", [PD, _pid], ids=["pd", "pid+antiswing"])
def test_memory_estimate_is_within_a_factor_of_what_a_run_holds(make, duration):
    """Measured: the estimate for a run, with the count of what its controller logs, is
    at least the bytes of the result it returns (every channel of every sample, the
    first one included) and at most 5 times them (the loop's working arrays and the
    saved copy are the rest; about 2x for PD, which logs nothing, 4x for PID with its
    anti-swing part). One sample is a run of two rows."""
    r = simulate(CraneModel("chapter"), make(), Circle(R_d=0.6), duration)
    assert r.ok and len(r) == round(duration / 0.01) + 1
    n_log = sum(k.startswith("ctrl.") for k in r.channels)
    need = plan_run(duration, 0.01, 1e-3, n_log=n_log, memory=10**12).bytes_needed
    assert 1.0 <= need / _result_bytes(r) <= 5.0, (need, _result_bytes(r))


def test_work_bound_names_the_integration_step():
    with pytest.raises(ValueError, match=r"duration=10 s at h=0\.001 s is 1e\+04 RK4 steps"):
        plan_run(10.0, 0.01, 1e-3, max_steps=5000, memory=10**12)
    with pytest.raises(ValueError, match=r"at h=0\.0025 s is 4e\+03 RK4 steps"):
        plan_run(10.0, 0.01, 2.5e-3, max_steps=1000, memory=10**12)


def test_an_initial_state_of_the_wrong_length_is_named_by_its_values():
    """A vector is short enough to quote (on one line); an array of rows by its shape."""
    with pytest.raises(ValueError, match=r"shape \(3,\): array\(\[0\., 1\., 2\.\]\)$"):
        check_x0(np.arange(3.0))
    with pytest.raises(ValueError, match=r"shape \(2, 5\): an array of shape \(2, 5\)$"):
        check_x0(np.zeros((2, 5)))


class _EdgeThenNaN(Reference):
    """The chapter's circle with x_w at ``x`` from 0.3 s on and NaN from 0.6 s on."""

    def __init__(self, x):
        self.c, self.x = Circle(R_d=0.6), x

    def __call__(self, t):
        s = self.c(t)
        if t >= 0.3 - 1e-12:
            s.q[0] = self.x if t < 0.6 - 1e-12 else np.nan
        return s


@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("beyond", [False, True])
def test_a_reference_stops_the_run_at_its_first_bad_sample(engine, beyond):
    """On the bound of the range and then not a number: the run goes on to the NaN and
    stops there, blamed on the reference; beyond the range first, it stops there."""
    m = CraneModel("chapter")
    lim = m.params.limits
    x0 = np.zeros(10)
    x0[:5] = Circle(R_d=0.6)(0.0).q
    edge = lim.x[0] - lim.margin
    r = simulate(m, PD(), _EdgeThenNaN(edge - 0.01 if beyond else edge), 1.0, x0=x0,
                 engine=engine)
    if beyond:
        assert r.status.startswith("reference asks for x_w=") and "t=0.300 s" in r.status
        assert len(r) == 31
    else:
        assert r.status.startswith("reference returned non-finite q"), r.status
        assert "t=0.600 s" in r.status and len(r) == 61
    assert np.all(np.isfinite(r.states))
