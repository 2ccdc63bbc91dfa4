"""The compiled closed loop against the per-sample Python loop, and the fixed-step RK4
against an adaptive integrator at tight tolerance.

The two loops share the law kernels, so these tests check everything around the laws:
the composition of the parts, saturation, the zero-order hold of forces and payload
force, the state after the run, the logging of every channel and the handling of a
run that diverges.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranectl.control import (
    PD,
    PID,
    AntiSwingPID,
    Composite,
    DampedComposite,
    SwingDamper,
    registry,
)
from cranectl.plant import CraneModel, _kernels, preset
from cranectl.reference import Circle, PointToPoint
from cranectl.sim import simulate
from cranectl.sim.loop import compiled_engine_for

pytestmark = pytest.mark.skipif(not _kernels.COMPILED, reason="Numba not active")

MODEL = CraneModel("chapter")
REF = Circle(R_d=0.6)
#: Registry entries the compiled loop must run (every composition of PD, PID, LQR + I,
#: the fuzzy CMAC, the anti-swing PID and the swing damper; the campaign baselines but
#: the MPC).
MUST_COMPILE = ("pd", "pd+antiswing", "pid", "pid+antiswing", "pd+fcmac", "pd+fcmac+antiswing",
                "pd+fcmac41+antiswing", "pd+damper", "pd+fcmac+damper", "lqr+i", "smc", "pid+ff",
                "zv+pid+ff", "zvd+pid+ff", "ei+pid+ff", "pd+albus+antiswing", "pd+tiled",
                "pd+tiled+antiswing", "pd+tiled+damper", "pd+switching", "pd+switching+antiswing")


def _build(name, **kw):
    return registry.build(name, ts=0.01, u_max=MODEL.params.limits.u_max, model=MODEL, R_d=0.6,
                          **kw)


#: Every registry entry with a compiled form, whatever else the registry holds.
COMPILED_NAMES = [n for n in registry.names() if compiled_engine_for(MODEL, _build(n))]


def _same(a, b, tol=1e-9):
    assert a.status == b.status
    assert list(a.channels) == list(b.channels)
    np.testing.assert_array_equal(a.time, b.time)
    for k in a.channels:
        x, y = a[k], b[k]
        assert x.shape == y.shape, k
        bad = ~((np.abs(x - y) <= tol) | (np.isnan(x) & np.isnan(y)))
        assert not bad.any(), f"{k}: first difference at sample {np.argmax(bad)}, " \
                              f"{x[bad][0]!r} vs {y[bad][0]!r}"


def _pair(make, duration, model=MODEL, ref=REF, **kw):
    c1, c2 = make(), make()
    a = simulate(model, c1, ref, duration, engine="python", **kw)
    b = simulate(model, c2, ref, duration, engine="compiled", **kw)
    return a, b, c1, c2


def test_the_compiled_loop_runs_what_it_should():
    """Every registry entry but the MPC has a compiled form (a recording tiled
    compensator does not);
    ``auto`` picks it, ``compiled`` refuses what it cannot run."""
    for name in MUST_COMPILE:
        assert name in COMPILED_NAMES, name
    with pytest.raises(ValueError, match="engine='compiled' cannot run controller 'pd\\+tiled'"):
        simulate(MODEL, _build("pd+tiled", record=True), REF, 0.1, engine="compiled")
    with pytest.raises(ValueError, match="with this sensor"):
        simulate(MODEL, _build("pd"), REF, 0.1, engine="compiled", sensor=lambda x: x)
    res = simulate(MODEL, _build("pd+fcmac+antiswing"), REF, 0.2)
    assert res.ok and res.meta["engine"] == "compiled"
    res = simulate(MODEL, _build("pd+tiled", record=True), REF, 0.2)
    assert res.meta["engine"] == "python"


@pytest.mark.parametrize("name", COMPILED_NAMES)
def test_compiled_loop_equals_the_per_sample_loop(name):
    """Every state, force and logged channel of a 20 s run within 1e-9, and the
    controller's state and log after it."""
    a, b, c1, c2 = _pair(lambda: _build(name), 20.0)
    assert a.ok, a.status
    _same(a, b)
    s1, s2 = c1.state_dict(), c2.state_dict()
    assert list(s1) == list(s2)
    for k in s1:
        np.testing.assert_allclose(s2[k], s1[k], rtol=0, atol=1e-9, err_msg=k)
    assert c1.log.keys() == c2.log.keys()
    np.testing.assert_allclose(list(c2.log.values()), list(c1.log.values()), atol=1e-9)


def test_chapter_run_of_100_s_is_the_same():
    """The chapter's composition, 100 s: the per-sample path and the compiled loop."""
    a, b, _, _ = _pair(lambda: _build("pd+fcmac+antiswing"), 100.0)
    assert a.ok and len(a) == 10001
    _same(a, b)


@pytest.mark.parametrize("name", ["pd+fcmac41+antiswing", "pid+antiswing", "pd+fcmac+damper"])
def test_saturation_payload_force_and_a_point_to_point_move(name):
    """Forces saturated for a while (stiff gains), a payload force held per sample, a
    different reference: still the same run."""
    rng = np.random.default_rng(3)
    fp = rng.normal(0.0, 2.0, (400, 3))
    a, b, _, _ = _pair(lambda: _build(name, kp=(400.0, 400.0, 300.0), kd=(300.0, 300.0, 80.0)),
                       4.0, ref=PointToPoint(start=(0.0, 0.0, 0.6), goal=(0.4, 0.3, 0.4),
                                             duration=2.0, t0=0.2),
                       payload_force=fp, x0=[-0.3, 0.2, 0, 0, 0.6, 0, 0, 0, 0, 0])
    assert a.ok, a.status
    assert a["sat_x"].sum() > 5  # saturation did act
    _same(a, b)


def test_learning_off_and_record_on():
    def make():
        c = _build("pd+fcmac+antiswing", record=True)
        c.learning = False
        return c

    a, b, _, _ = _pair(make, 3.0)
    assert "ctrl.phi_R_19" in a.channels
    _same(a, b)


def test_a_diverging_run_stops_alike():
    """A rate gain too high for the sample time (unsaturated): both loops stop at the
    same sample with the same status, keeping what was computed."""
    def make():
        return DampedComposite(PD(kd=(2000.0, 2000.0, 10.0), ts=0.01),
                               SwingDamper(composition="force", ts=0.01))

    a, b, _, _ = _pair(make, 30.0, saturate=False,
                       x0=[0.0, 0.5, 0.05, 0.0, 0.6, 0, 0, 0, 0, 0])
    assert a.status.startswith("diverged"), a.status
    _same(a, b)


def test_a_controller_failing_stops_alike():
    """Forces that overflow at the first sample: the same status and channels."""
    class Bad(PID):
        pass  # a subclass: the compiled loop does not know it

    def make():
        return Composite(PID(kp=(1.5e308,) * 3, kd=(1.5e308,) * 3, ts=0.01), AntiSwingPID(ts=0.01))

    a, b, _, _ = _pair(make, 1.0, x0=[-0.7, 0.5, 0, 0, 0.6, -0.9, 0, 0, 0, 0])
    assert a.status.startswith("controller returned non-finite"), a.status
    _same(a, b)
    assert compiled_engine_for(MODEL, Bad(ts=0.01)) is None


def test_rk4_at_the_default_step_against_solve_ivp_over_100_s():
    """Free swing without friction, forces held: RK4 at h = 1 ms against DOP853 at
    rtol 1e-12 over 100 s; position error below 1e-6 m."""
    from scipy.integrate import solve_ivp

    m = CraneModel(preset("chapter").without_friction())
    x0 = np.array([0.0, 0.0, 0.15, -0.1, 0.6, 0.05, -0.03, 0.0, 0.1, 0.0])
    u = np.array([0.0, 0.0, -1.0 * m.params.M_c * m.params.g])
    T, dt = 100.0, 10.0
    ref = solve_ivp(lambda t, x: m.derivative(t, x, u), (0.0, T), x0, method="DOP853",
                    rtol=1e-12, atol=1e-13, t_eval=np.arange(dt, T + dt / 2, dt))
    x = x0.copy()
    errs = []
    for k in range(int(T / dt)):
        x = m.step(x, u, 1e-3, round(dt / 1e-3))
        pay_rk4 = m.payload(x)[0]
        pay_ivp = m.payload(ref.y[:, k])[0]
        errs.append(max(np.abs(x[[0, 1, 4]] - ref.y[[0, 1, 4], k]).max(),
                        np.abs(pay_rk4 - pay_ivp).max()))
    assert abs(x[0] - x0[0]) > 1.0  # it moved: the comparison is not of two rests
    assert max(errs) < 1e-6, errs


# ---------------------------------------------------------------- config-built controllers


def _cfg_base():
    """The chapter's tuning base (rates among the networks' inputs, the damper with an
    entry: the structure the variants below vary) with the stiff gains of its first
    exact-state tuning, so that the variants' force and rate limits act."""
    from dataclasses import replace

    from cranectl.control.config import load_config, packaged_config_path

    cfg = load_config(packaged_config_path("chapter-base"))
    return cfg.replace(position=replace(cfg.position, kp=(16783.0, 19580.0, 3014.0),
                                        kd=(422.0, 16.8, 43.6)))


def _variants():
    """Configs exercising every part of a built controller the compiled loop takes:
    configured inputs (3 to 7 per network), both laws, robust modes, the three
    anti-swing choices, PID, asymmetric force limits, rate limits and feed-forward; and
    the packaged tuned and drive configs as they are (the feed-forward with its prior,
    the lean estimate)."""
    from dataclasses import replace

    from cranectl.control.config import load_config, packaged_config_path

    base = _cfg_base()
    comp, lim, pos, aws = base.compensator, base.limits, base.position, base.antiswing
    wide = replace(comp.x, inputs=("x_w", "alpha", "x_w_dot", "alpha_dot", "e_x_w", "R", "e_R"),
                   lo=(-0.75, -0.05, -0.3, -0.2, -0.15, 0.05, -0.15),
                   hi=(0.75, 0.05, 0.3, 0.2, 0.15, 1.5, 0.15), n_rules=7, law="weights")
    yr = replace(comp.y, robust="sigma")
    Rr = replace(comp.R, robust="deadzone", n_rules=9)
    tight = replace(lim, u_min=(-6.0, -40.0, -30.0), u_max=(40.0, 5.0, 40.0),
                    rate_max=(300.0, math.inf, 2000.0))
    variants = {
        "chapter-base": {},
        "inputs+robust+rate+asym+ff": dict(
            compensator=replace(comp, x=wide, y=yr, R=Rr), limits=tight,
            position=replace(pos, feedforward=(0.5, -0.3, -2.0)),
            antiswing=replace(aws, entry_time=0.0)),  # the step start, so the limits act
        "chapter antiswing, projection": dict(
            antiswing=replace(aws, kind="chapter"),
            compensator=replace(comp, x=replace(comp.x, robust="projection"))),
        "force damper, no lean": dict(antiswing=replace(aws, composition="force", lean=False,
                                                       entry_time=0.0)),
        "no antiswing, rate limit": dict(antiswing=replace(aws, kind="none"),
                                         limits=replace(lim, rate_max=(500.0, 500.0, 500.0))),
        "pid + damper, limits": dict(position=replace(pos, kind="pid", ki=(5.0, 5.0, 5.0)),
                                     limits=tight, antiswing=replace(aws, entry_time=0.0)),
        "pd, none": dict(position=replace(pos, kind="pd"), antiswing=replace(aws, kind="none")),
        "damper with an entry": dict(antiswing=replace(aws, entry_time=4.0)),
    }
    out = {k: base.replace(**v) for k, v in variants.items()}
    for name in ("chapter-tuned", "chapter-drive"):
        out[name] = load_config(packaged_config_path(name))
    return out


VARIANTS = _variants()


@pytest.mark.parametrize("key", list(VARIANTS))
def test_config_built_controllers_run_compiled_and_equal_the_per_sample_loop(key):
    """What build_controller makes of the packaged tuned config and variations of it:
    the compiled loop takes it and gives the per-sample run; the controller's state and
    log after the run agree too."""
    from cranectl.control.config import build_controller

    cfg = VARIANTS[key]

    def make():
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return build_controller(cfg, ts=0.01)

    assert compiled_engine_for(MODEL, make()) is not None
    a, b, c1, c2 = _pair(make, 8.0, h=0.002)
    assert a.ok, a.status
    assert b.meta["engine"] == "compiled"
    _same(a, b)
    if "asym" in key or "limits" in key:  # the force limits did act in these
        assert np.nansum(a["ctrl.lim_x"]) + np.nansum(a["ctrl.lim_y"]) > 0
    if "rate" in key:
        assert sum(np.nansum(a[f"ctrl.rate_lim_{x}"]) for x in "xyR") > 0
    s1, s2 = c1.state_dict(), c2.state_dict()
    assert list(s1) == list(s2)
    for k in s1:
        np.testing.assert_array_equal(s2[k], s1[k], err_msg=k)
    assert list(c1.log) == list(c2.log)
    np.testing.assert_array_equal(list(c2.log.values()), list(c1.log.values()))
    if hasattr(c1.inner, "position"):  # the position law's own log, inside a composition
        assert c1.inner.position.log and c1.inner.position.log == c2.inner.position.log


def test_industrial_tuned_config_runs_compiled_on_its_crane():
    """The industrial tuned config on the industrial preset: a point-to-point transfer,
    compiled and per-sample, equal."""
    import warnings

    from cranectl.control.config import build_controller, load_config, packaged_config_path

    cfg = load_config(packaged_config_path("industrial-tuned"))
    m = CraneModel("industrial")

    def make():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return build_controller(cfg, ts=0.01)

    ref = PointToPoint(start=(-5.0, -3.0, 8.0), goal=(5.0, 3.0, 5.0), duration=15.0, t0=1.0)
    a, b, _, _ = _pair(make, 20.0, model=m, ref=ref, h=0.002)
    assert a.ok, a.status
    _same(a, b)
    assert abs(a["x_w"][-1] - 5.0) < 0.5  # it moved the load across


def test_record_on_a_configured_fcmac_and_learning_off():
    from cranectl.control.config import build_controller

    def make():
        c = build_controller(_cfg_base(), ts=0.01, record=True)
        c.learning = False
        return c

    a, b, _, _ = _pair(make, 2.0)
    assert "ctrl.phi_x_19" in a.channels and "ctrl.W_R_0" in a.channels
    _same(a, b)


# ---------------------------------------------------------------- sensors


def _noise(n, seed=4, pos=3e-4, ang=1.5e-3):
    rng = np.random.default_rng(seed)
    out = rng.normal(0.0, 1.0, (n, 5))
    out[:, [0, 1, 4]] *= pos
    out[:, [2, 3]] *= ang
    return out


@pytest.mark.parametrize("name", ["pd+fcmac+antiswing", "pid+antiswing", "lqr+i",
                                  "pd+fcmac+damper", "config"])
@pytest.mark.parametrize("kind", ["quantizer", "noisy"])
def test_a_run_through_a_sensor_is_the_same_compiled(name, kind):
    """Encoder quantisation, with and without noise drawn beforehand: the compiled loop
    measures what the per-sample loop measures, and the sensor has counted the same
    calls (the table shorter than the run: its last row repeats)."""
    from cranectl.control.config import build_controller
    from cranectl.sim.sensors import NoisySensor, Quantizer

    noise = _noise(700)

    def sensor():
        return Quantizer(1e-4, 3e-3) if kind == "quantizer" else NoisySensor(noise)

    def make():
        return build_controller(_cfg_base(), ts=0.01) if name == "config" else _build(name)

    s1, s2 = sensor(), sensor()
    a = simulate(MODEL, make(), REF, 8.0, engine="python", sensor=s1)
    b = simulate(MODEL, make(), REF, 8.0, engine="compiled", sensor=s2)
    assert a.ok, a.status
    _same(a, b)
    if kind == "noisy":
        assert s1.k == s2.k == 800
    exact = simulate(MODEL, make(), REF, 8.0, engine="compiled")
    assert np.abs(exact["x_w"] - a["x_w"]).max() > 1e-7  # the sensor did change the run


def test_a_sensor_and_a_diverging_run_count_the_same_calls():
    from cranectl.sim.sensors import NoisySensor

    def make():
        return DampedComposite(PD(kd=(2000.0, 2000.0, 10.0), ts=0.01),
                               SwingDamper(composition="force", ts=0.01))

    s1, s2 = NoisySensor(_noise(3000)), NoisySensor(_noise(3000))
    kw = dict(saturate=False, x0=[0.0, 0.5, 0.05, 0.0, 0.6, 0, 0, 0, 0, 0])
    a = simulate(MODEL, make(), REF, 30.0, engine="python", sensor=s1, **kw)
    b = simulate(MODEL, make(), REF, 30.0, engine="compiled", sensor=s2, **kw)
    assert "diverged" in a.status and len(a) < 3000, a.status
    _same(a, b)
    assert s1.k == s2.k == len(a) - 1


def test_rounding_of_the_sensor_kernel_is_numpys():
    """Ties to even, signed zeros, huge values, NaN and inf: as numpy.round."""
    from cranectl.sim._kernels import round_half_even

    rng = np.random.default_rng(0)
    v = np.concatenate([rng.normal(0, 10, 2000), np.arange(-6, 6.5, 0.5), [-0.4, -0.0, 0.0, 0.3,
                        2.0 ** 53 + 2, -(2.0 ** 60), np.inf, -np.inf],
                        rng.integers(-1000, 1000, 200) + 0.5])
    got = np.array([round_half_even(float(a)) for a in v])
    want = np.round(v)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
    assert np.isnan(round_half_even(float("nan")))


@pytest.mark.parametrize("name", ["zvd+pid+ff", "ei+pid+ff", "smc"])
def test_campaign_baselines_through_the_campaign_sensor_while_hoisting(name):
    """The campaigns' hoisting transfer (the shaper's delays change with the line) with
    their noisy sensor: compiled equals per-sample, the shaper's history included."""
    from cranectl.campaigns.design import manoeuvre
    from cranectl.sim.sensors import NoisySensor

    ref, _, dur = manoeuvre("hoist", 0.7)
    noise = _noise(int(dur / 0.01) + 1, seed=9)
    c1, c2 = _build(name), _build(name)
    a = simulate(MODEL, c1, ref, dur, engine="python", sensor=NoisySensor(noise))
    b = simulate(MODEL, c2, ref, dur, engine="compiled", sensor=NoisySensor(noise))
    assert a.ok, a.status
    assert np.ptp(a["R"]) > 0.2  # the line did move
    _same(a, b)
    s1, s2 = c1.state_dict(), c2.state_dict()
    assert list(s1) == list(s2)
    for k in s1:
        np.testing.assert_array_equal(s2[k], s1[k], err_msg=k)
    assert c1.log == c2.log


def test_cached_kernels_are_dropped_when_any_kernel_source_changes(tmp_path):
    """Numba re-checks only a cached function's own file: a change in a file it calls
    into must drop the cache too (else the compiled loop runs the old law)."""
    from cranectl._compile import _purge_stale_cache

    src = ("a.py", "sub/b.py")
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub/b.py").write_text("y = 1\n")
    cached = [tmp_path / "__pycache__/a.f-1.py311.nbi", tmp_path / "sub/__pycache__/b.g-2.nbc"]

    def fill():
        for f in cached:
            f.parent.mkdir(exist_ok=True)
            f.write_text("compiled")

    fill()
    assert _purge_stale_cache(tmp_path, src)  # no digest yet: dropped
    assert not any(f.exists() for f in cached)
    fill()
    assert not _purge_stale_cache(tmp_path, src)  # nothing changed: kept
    assert all(f.exists() for f in cached)
    (tmp_path / "sub/b.py").write_text("y = 2\n")  # only the callee's file changes
    assert _purge_stale_cache(tmp_path, src)
    assert not any(f.exists() for f in cached)
