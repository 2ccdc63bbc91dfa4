"""The sampled-data closed loop, as a digital controller closes it.

Every ``ts`` the controller reads what it measures and computes forces; the forces are
saturated per axis (``params.limits.u_max``) and held (zero-order hold) while the plant
is integrated with fixed-step RK4 at ``h = ts / n``. Divergence (a non-finite state or
one outside the travel, line or angle range) stops the run with a status that says
what and when; what was computed up to then is kept.
"""

from __future__ import annotations

import time as _time

import numpy as np

from .._layout import COORD_NAMES, DEFAULT_TS, INPUT_NAMES, NX, STATE_NAMES
from ..control._base import check_sample_time
from ..plant import CraneModel
from ..reference import Reference
from . import _fast
from .checks import (check_reference_sample, check_x0, classify_stop, out_of_range, plan_run,
                     reference_beyond_range, _one_line)
from .result import SimResult, controller_units, default_units
from .sensors import COMPILED_SENSORS, Quantizer  # noqa: F401  (Quantizer: cranectl.sim's)


def hanging_state(q0=(0.0, 0.0, 0.0, 0.0, 0.8)) -> np.ndarray:
    """The crane at rest at q0 with the payload hanging still."""
    x = np.zeros(NX)
    x[:5] = q0
    return x


ENGINES = ("auto", "python", "compiled")


def _bounds(lim) -> np.ndarray:
    """The ranges of :func:`cranectl.sim.checks.out_of_range` (travel, line, angles) as a
    (5, 2) array in the order of ``_fast.CHECKED``, for the compiled loop."""
    m = lim.margin
    return np.array([[lim.x[0] - m, lim.x[1] + m], [lim.y[0] - m, lim.y[1] + m],
                     [max(lim.R[0] - m, 1e-3), lim.R[1] + m],
                     [-lim.angle_max, lim.angle_max], [-lim.angle_max, lim.angle_max]])


def compiled_engine_for(model: CraneModel, controller, sensor=None):
    """The compiled loop's plan for this run (:mod:`cranectl.sim._fast`), or None when
    the run needs the per-sample loop: a controller the compiled loop does not know, a
    sensor other than those of :mod:`cranectl.sim.sensors`, a plant with its own
    kernels, or Numba off."""
    from ..plant._kernels import COMPILED, KERNELS

    if not COMPILED or model._k is not KERNELS:
        return None
    if sensor is not None and type(sensor) not in COMPILED_SENSORS:
        return None
    return _fast.plan(controller)


def per_sample_reason(model: CraneModel, controller, sensor=None) -> str:
    """Why :func:`compiled_engine_for` finds no compiled plan for this run (one line)."""
    from ..plant._kernels import COMPILED, KERNELS

    if not COMPILED:
        return "Numba is off (CRANECTL_NO_NUMBA) or missing"
    if model._k is not KERNELS:
        return "the plant model has kernels of its own"
    if sensor is not None and type(sensor) not in COMPILED_SENSORS:
        return f"with this sensor ({type(sensor).__name__} has no compiled form)"
    return _fast.why_not(controller) or "the controller has no compiled plan"


def payload_forces(payload_force, N: int, ts: float) -> np.ndarray | None:
    """The payload force of each control sample as an (N, 3) array [N, world X, Y, Z]:
    from a callable ``t -> (3,)`` evaluated at the sample times, or an (N, 3) array.
    None stays None. Errors name the bad value."""
    if payload_force is None:
        return None
    if callable(payload_force):
        out = np.empty((N, 3))
        for k in range(N):
            f = np.asarray(payload_force(k * ts), dtype=float)
            if f.shape != (3,) or not np.all(np.isfinite(f)):
                raise ValueError(f"payload_force({k * ts:.6g}) must return three finite forces "
                                 f"[N], got {f!r}")
            out[k] = f
        return out
    arr = np.asarray(payload_force, dtype=float)
    if arr.shape != (N, 3):
        raise ValueError(f"payload_force must be a callable t -> (3,) or an array of shape "
                         f"({N}, 3) (one row per control sample), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise ValueError(f"payload_force must be finite, got {arr[k]!r} at sample {k}")
    return arr


def simulate(model: CraneModel, controller, reference: Reference, duration: float,
             ts: float = DEFAULT_TS, h: float = 1e-3, x0=None, sensor=None, saturate: bool = True,
             progress=None, meta: dict | None = None, payload_force=None,
             engine: str = "auto", max_steps: int | None = None,
             on_error: str = "stop", drive=None, conditions=None,
             seed: int = 0, plan=None) -> SimResult:
    """Run ``controller`` against ``model`` following ``reference`` for ``duration`` s.

    ``x0`` defaults to the payload hanging at rest under the reference's start point.
    ``sensor`` (e.g. :class:`Quantizer`) maps the true state to what the controller
    measures. ``progress`` is an optional callable taking the fraction done.
    ``payload_force`` is a disturbance on the payload [N, world X, Y, Z]: a callable
    ``t -> (3,)`` or an ``(N_samples, 3)`` array, held over each control sample (ZOH) and
    acting as the generalised force J(q)^T F (logged as ``Fp_X``, ``Fp_Y``, ``Fp_Z``).
    The controller's declared sample time must be ``ts`` (:func:`check_sample_time`).
    ``drive`` (:class:`cranectl.sim.conditions.Drive`) stands between the saturated
    command and the crane: a delay in samples, a drive lag, a slew limit (``U`` and the
    ``F_*`` channels are what the drive applies, ``F_*_cmd`` what the controller asked).
    ``conditions`` (a :class:`cranectl.sim.conditions.Conditions` or a preset name of
    :data:`cranectl.sim.conditions.PRESETS`) gives the sensor, the drive and the wind in
    one (drawn from ``seed``), in place of ``sensor``, ``drive`` and ``payload_force``.
    A command at or beyond its force limit counts as saturated (``sat_*``).
    ``engine="python"`` runs the per-sample loop below, calling the controller object
    every sample; ``"compiled"`` runs the whole loop in compiled code
    (:mod:`cranectl.sim._fast`: the same law kernels, the same arithmetic, no return
    to the interpreter between samples) and refuses a run it cannot take; ``"auto"``
    (the default) takes the compiled loop when it can (:func:`compiled_engine_for`).

    The run is checked before anything is allocated (:func:`cranectl.sim.checks.plan_run`:
    at least one sample, at most ``max_steps`` RK4 steps, enough memory). A reference
    sample that is not finite, or a controller that raises (``on_error="stop"``, the
    default; ``"raise"`` re-raises), stops the run with a status that says so and keeps
    what was computed. A divergence that finer integration steps do not show is reported
    as the integrator's (``status`` starts with ``integrator unstable``). ``plan``: the
    run's plan when the caller made it already (the same ``duration``, ``ts`` and ``h``;
    ``cranectl simulate`` checks the run before it builds anything), else it is made here.
    """
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    if on_error not in ("stop", "raise"):
        raise ValueError(f"on_error must be 'stop' or 'raise', got {on_error!r}")
    if plan is None:
        plan = plan_run(duration, ts, h, max_steps=max_steps)
    else:
        plan.check_for(duration, ts)
    n_sub, h, N = plan.n_sub, plan.h, plan.n_samples
    check_sample_time(controller, ts)
    if conditions is not None:
        from .conditions import conditions as _conditions

        if sensor is not None or drive is not None or payload_force is not None:
            raise ValueError("give either conditions or sensor / drive / payload_force, "
                             "not both")
        cond = _conditions(conditions)
        sensor, drive, payload_force = cond.for_run(model.params, N, ts, seed)
        meta = dict(meta or {}, conditions=cond.name, conditions_summary=cond.summary(),
                    conditions_seed=int(seed))
    if drive is not None and drive.is_off:
        drive = None
    FP = payload_forces(payload_force, N, ts)
    lim = model.params.limits
    u_max = np.asarray(lim.u_max, dtype=float)

    if x0 is None:
        first = reference(0.0)
        bad = check_reference_sample(first, 0.0, lim)
        if bad:  # the start is where the reference starts: it must be a sample
            raise ValueError(bad)
        x = hanging_state(np.asarray(first[0], dtype=float))
    else:
        x = check_x0(x0)
    controller.reset()
    if hasattr(sensor, "reset"):  # a sensor run starts again: the same noise, fresh state
        sensor.reset()
    fast = None if engine == "python" else compiled_engine_for(model, controller, sensor)
    why = None  # why "auto" takes the per-sample loop: the result's meta says so
    if fast is None and engine != "python":
        why = per_sample_reason(model, controller, sensor)
    if engine == "compiled" and fast is None:
        raise ValueError(f"engine='compiled' cannot run controller "
                         f"{getattr(controller, 'name', type(controller).__name__)!r}: {why}; "
                         f"use engine='auto'")
    if why is not None:
        meta = {**(meta or {}), "engine_reason": why}
    if fast is not None:
        return _simulate_compiled(fast, model, controller, reference, duration, ts, h, n_sub, N,
                                  x, FP, saturate, progress, meta, on_error, sensor, drive)
    if drive is not None:
        from ._kernels import drive_law

        dp, ds = drive.kernel_params(ts), drive.initial_state()

    T = np.empty(N + 1)
    X = np.empty((N + 1, NX))
    REF = np.empty((N + 1, 10))
    U = np.zeros((N + 1, 3))
    UC = np.zeros((N + 1, 3))
    rows: list[dict] = []  # the controller's log of every sample
    status = "ok"
    wall0 = _time.perf_counter()
    k = 0
    for k in range(N + 1):
        t = k * ts
        ref = reference(t)
        T[k], X[k] = t, x
        bad_ref = check_reference_sample(ref, t, lim)  # a position beyond the range too
        if bad_ref:
            REF[k] = np.nan
            status = bad_ref
            break
        REF[k, :5], REF[k, 5:] = ref.q, ref.qd
        if k == N:
            break
        y = sensor(x) if sensor is not None else x
        try:
            u_cmd = np.asarray(controller(t, y, ref), dtype=float)
        except Exception as e:
            if on_error == "raise":
                raise
            status = f"controller raised {type(e).__name__}: {e} at t={t:.3f} s"
            break
        if u_cmd.shape != (3,) or not np.all(np.isfinite(u_cmd)):
            status = f"controller returned non-finite or ill-shaped forces {_one_line(u_cmd)} at t={t:.3f} s"
            break
        u = np.clip(u_cmd, -u_max, u_max) if saturate else u_cmd.copy()
        if drive is not None:
            drive_law(dp, ds, u)
        UC[k], U[k] = u_cmd, u
        rows.append(dict(controller.log))  # a copy: a controller may reuse its dict
        x = model.step(x, u, h, n_sub) if FP is None else model.step(x, u, h, n_sub, FP[k])
        if not np.all(np.isfinite(x)):
            status = f"diverged: non-finite state at t={t + ts:.3f} s"
        else:
            bad = out_of_range(x, lim)
            if bad:
                status = f"diverged: {bad} at t={t + ts:.3f} s"
        if status != "ok":
            k += 1
            T[k], X[k] = t + ts, x
            status = classify_stop(model, X, U, k, ts, n_sub, status, FP)
            ref = reference(t + ts)
            if check_reference_sample(ref, t + ts) is None:
                REF[k, :5], REF[k, 5:] = ref.q, ref.qd
            else:
                REF[k] = np.nan
            break
        if progress is not None and k % 200 == 0:
            progress(k / N)
    n = k + 1
    if progress is not None:
        progress(1.0)
    names: dict[str, None] = {}
    for row in rows:  # union of the names, in first-seen order
        for name in row:
            names.setdefault(name)
    nan = float("nan")
    LOG = np.array([[row.get(name, nan) for name in names] for row in rows[:n]],
                   dtype=float).reshape(len(rows[:n]), len(names))
    return _assemble(model, controller, T, X, REF, U, UC, n, status, tuple(names), LOG,
                     len(rows), FP, saturate, u_max, duration, ts, h, meta, wall0, "python")


def _simulate_compiled(pl, model, controller, reference, duration, ts, h, n_sub, N, x, FP,
                       saturate, progress, meta, on_error, sensor=None, drive=None):
    """:func:`simulate` on the compiled loop: the same stops, statuses and channels."""
    wall0 = _time.perf_counter()
    lim = model.params.limits
    u_max = np.asarray(lim.u_max, dtype=float)
    RQ, RQD, RQDD, n_ref, bad_ref = _fast.reference_table(reference, N, ts,
                                                          check_reference_sample)
    # a position beyond the crane's range stops the run there too, as in the per-sample loop
    B = _bounds(lim)
    Q = RQ[:n_ref, _fast.CHECKED_IDX]
    beyond = np.flatnonzero(((Q < B[:, 0]) | (Q > B[:, 1])).any(axis=1))
    if beyond.size:
        n_ref = int(beyond[0])
        bad_ref = reference_beyond_range(RQ[n_ref], n_ref * ts, lim)
    # a reference sample that is not finite stops the run at that sample
    N_run = N if bad_ref is None else n_ref
    X, U, UC, LOG, k, code, phis, TT, ss = _fast.run(pl, model, RQ, RQD, RQDD, x, N_run, n_sub,
                                                     h, FP, saturate, _bounds(lim), progress,
                                                     sensor=sensor, ts=ts, drive=drive)
    T = np.arange(N + 1) * ts
    REF = np.concatenate([RQ, RQD], axis=1)
    status = "ok"
    if code == _fast.OK:
        n, n_rows = N_run + 1, N_run
        if bad_ref is not None:
            status = bad_ref
            REF[N_run] = np.nan
    elif code < 0 or code == _fast.CTRL_FAILED:
        n, n_rows = k + 1, k
        if code < 0:
            msg = (f"controller {controller.name!r}: the law's kernel refused its input "
                   f"(error code {-code})")
            if on_error == "raise":
                raise ValueError(msg)
            status = f"controller raised ValueError: {msg} at t={k * ts:.3f} s"
        else:
            status = (f"controller returned non-finite or ill-shaped forces {_one_line(UC[k])} "
                      f"at t={k * ts:.3f} s")
        UC[k] = U[k] = 0.0
    else:
        n, n_rows = k + 2, k + 1
        t = k * ts
        if code == _fast.NONFINITE:
            status = f"diverged: non-finite state at t={t + ts:.3f} s"
        else:
            j = code - 3
            name = _fast.CHECKED[j][1]
            v, (lo, hi) = X[k + 1, _fast.CHECKED[j][0]], _bounds(lim)[j]
            status = f"diverged: {name}={v:.4g} outside [{lo:.4g}, {hi:.4g}] at t={t + ts:.3f} s"
        T[k + 1] = t + ts
        status = classify_stop(model, X, U, k + 1, ts, n_sub, status, FP)
        ref = reference(t + ts)
        if check_reference_sample(ref, t + ts) is None:
            REF[k + 1, :5], REF[k + 1, 5:] = ref.q, ref.qd
        else:
            REF[k + 1] = np.nan
    n_calls = k + 1 if code != _fast.OK else N_run  # samples the controller was called at
    if sensor is not None:  # the per-sample loop reads the sensor once a controller sample
        sensor.advance(n_calls, ss)
    pl.write_back(phis, LOG[n_rows - 1] if n_rows >= 1 else None, n_calls, (TT, RQ, RQD, RQDD),
                  LOG[:n_rows])
    if progress is not None:
        progress(1.0)
    names = pl.names if n_rows else ()  # channels exist once the controller has run
    return _assemble(model, controller, T, X, REF, U, UC, n, status, names, LOG[:n_rows],
                     n_rows, FP, saturate, u_max, duration, ts, h, meta, wall0, "compiled")


def _assemble(model, controller, T, X, REF, U, UC, n, status, names, LOG, n_rows, FP, saturate,
              u_max, duration, ts, h, meta, wall0, engine):
    """The result of a run from its arrays: ``n`` samples, the controller's channels
    ``names`` logged in the first ``n_rows`` rows of ``LOG`` (one row per sample the
    controller ran)."""
    if n >= 2 and status == "ok":  # the last sample holds the force it was reached with
        U[n - 1], UC[n - 1] = U[n - 2], UC[n - 2]
    ch = {name: X[:n, i] for i, name in enumerate(STATE_NAMES)}
    for i, name in enumerate(COORD_NAMES):
        ch[name + "_ref"] = REF[:n, i]
        ch[name + "_dot_ref"] = REF[:n, 5 + i]
    for i, name in enumerate(INPUT_NAMES):
        ch[name] = U[:n, i]
        ch[name + "_cmd"] = UC[:n, i]
        ch["sat_" + name[2:]] = (np.abs(UC[:n, i]) >= u_max[i]).astype(float) if saturate \
            else np.zeros(n)
    if FP is not None:
        m = min(n - 1, len(FP))  # samples whose force was applied; the last one holds it
        for i, axis in enumerate("XYZ"):
            arr = np.zeros(n)
            arr[:m] = FP[:m, i]
            if m >= 1:
                arr[m:] = FP[m - 1, i]
            ch["Fp_" + axis] = arr
    m = min(n_rows, n)
    for j, name in enumerate(names):  # a channel missing at a sample is NaN there
        arr = np.full(n, np.nan)
        arr[:m] = LOG[:m, j]
        if m == n - 1 and m >= 1:  # the last sample holds the last computed value
            arr[m] = arr[m - 1]
        ch["ctrl." + name] = arr
    info = dict(meta or {})
    info.update(preset=model.params.name, params=model.params.as_dict(), ts=ts, h=h,
                controller=getattr(controller, "name", type(controller).__name__),
                duration=duration, wall_time_s=_time.perf_counter() - wall0, engine=engine)
    units = default_units()
    if FP is not None:
        units.update({"Fp_X": "N", "Fp_Y": "N", "Fp_Z": "N"})
    units.update(controller_units(controller, names))
    return SimResult(T[:n].copy(), ch, units, info, status)
