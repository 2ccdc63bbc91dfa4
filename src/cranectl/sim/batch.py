"""Many closed-loop runs over the cores: one result, or one metrics row, per run.

    from cranectl.sim.batch import RunSpec, run_batch
    jobs = [RunSpec("pd+fcmac+antiswing", params=CHAPTER.replace(M_c=m), seed=s)
            for m in (1.0, 1.3, 1.6) for s in range(10)]
    rows = run_batch(jobs, metrics=my_metrics)      # list of dicts, in job order

Each job is a small picklable :class:`RunSpec`; a worker process builds the crane, the
controller and the reference from it and calls :func:`cranectl.sim.simulate`. Results
come back in job order. ``workers=1`` runs in this process (no pickling; the easiest
to debug); otherwise a process pool of ``workers`` (default ``os.cpu_count()``)
processes, which die with the parent (on Linux the kernel signals them when it goes;
elsewhere they notice their parent has changed within a second). A progress bar
(tqdm) counts finished runs.

``metrics`` must be picklable (a module-level function) when ``workers > 1``, and so
must whatever a spec holds (frozen dataclasses, module-level callables).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._pool import (  # noqa: F401 (re-exported: the batch's pools)
    _context,
    _worker_init,
    can_fork,
    map_forked,
    pool_map,
    signals_held,
)
from .result import SimResult


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run, described by value.

    ``controller`` is a registry name (:mod:`cranectl.control.registry`) or a controller
    configuration, built on the spec's crane by
    :func:`cranectl.control.builder.controller_for` with the keyword ``options`` (gains
    ``kp``, ``kd``, ``ki``, ``nominal``, ``warn``...; ``seed`` and ``R_d`` default to the
    spec's for a name), or a callable ``factory(ts=..., u_max=...) -> controller``
    (module-level, to pickle).
    ``params`` is a preset name or :class:`CraneParams`; ``reference`` a name of
    :data:`cranectl.reference.TRAJECTORIES` (with line length ``R_d``) or a reference
    object. ``sensor``, ``payload_force`` and ``x0`` are passed to ``simulate``; ``meta``
    is merged into the result's meta (with the job's index as ``job``)."""

    controller: Any = "pd+fcmac+antiswing"
    options: Mapping = field(default_factory=dict)
    params: Any = "chapter"
    reference: Any = "circle"
    R_d: float = 0.6  # m, line length of a named reference
    duration: float = 100.0  # s
    ts: float = 0.01  # s
    h: float = 1e-3  # s
    seed: int = 0
    x0: Any = None
    sensor: Any = None
    payload_force: Any = None
    saturate: bool = True
    engine: str = "auto"
    meta: Mapping = field(default_factory=dict)
    #: realistic conditions (a :class:`cranectl.sim.conditions.Conditions` or preset
    #: name) drawn from ``seed``, in place of ``sensor`` and ``payload_force``
    conditions: Any = None


def build_run(spec: RunSpec):
    """(model, controller, reference) of a spec."""
    from ..plant import CraneModel, CraneParams, preset
    from ..reference import TRAJECTORIES

    if not isinstance(spec, RunSpec):
        raise TypeError(f"a batch job must be a RunSpec, got {type(spec).__name__}")
    params = preset(spec.params) if isinstance(spec.params, str) else spec.params
    if not isinstance(params, CraneParams):
        raise ValueError(f"RunSpec.params must be a preset name or CraneParams, got {spec.params!r}")
    c = spec.controller
    model = CraneModel(params)
    if callable(c) and not isinstance(c, str):
        ctrl = c(ts=spec.ts, u_max=params.limits.u_max, **dict(spec.options))
    else:
        from ..control.builder import controller_for

        opts = dict(spec.options)
        if isinstance(c, str):
            opts.setdefault("seed", spec.seed)
        opts.setdefault("R_d", spec.R_d)  # a model-based one (a baseline's config too)
        ctrl = controller_for(c, params, spec.ts, **opts)
    if isinstance(spec.reference, str):
        try:
            ref = TRAJECTORIES[spec.reference](R_d=spec.R_d)
        except KeyError:
            raise ValueError(f"unknown reference {spec.reference!r}; choose one of "
                             f"{', '.join(TRAJECTORIES)} or pass a reference object") from None
    else:
        ref = spec.reference
    return model, ctrl, ref


def run_spec(spec: RunSpec, index: int = 0) -> SimResult:
    """Run one spec in this process."""
    from .loop import simulate

    model, ctrl, ref = build_run(spec)
    meta = {"job": index, "seed": spec.seed, **dict(spec.meta)}
    return simulate(model, ctrl, ref, spec.duration, ts=spec.ts, h=spec.h, x0=spec.x0,
                    sensor=spec.sensor, saturate=spec.saturate, meta=meta,
                    payload_force=spec.payload_force, engine=spec.engine,
                    conditions=spec.conditions, seed=spec.seed)


def _run_chunk(items, metrics):
    out = []
    for i, spec in items:
        try:
            res = run_spec(spec, i)
            out.append((i, metrics(res) if metrics is not None else res, None))
        except Exception as exc:  # reported in the parent with the job's index
            out.append((i, None, f"{type(exc).__name__}: {exc}"))
    return out


def run_batch(jobs: Sequence[RunSpec], *, workers: int | None = None, progress: bool = True,
              metrics: Callable[[SimResult], dict] | None = None) -> list:
    """Run every job; return, in job order, each job's :class:`SimResult` or, when
    ``metrics`` is given, ``metrics(result)``. A job that raises stops the batch with a
    RuntimeError naming its index and the error. The progress bar moves as each run
    finishes."""
    jobs = list(jobs)
    for i, j in enumerate(jobs):
        if not isinstance(j, RunSpec):
            raise TypeError(f"job {i} must be a RunSpec, got {type(j).__name__}")
    if workers is None:
        workers = os.cpu_count() or 1
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if metrics is not None and not callable(metrics):
        raise ValueError(f"metrics must be a callable result -> row, got {metrics!r}")
    from tqdm.auto import tqdm

    n = len(jobs)
    results: list = [None] * n
    bar = tqdm(total=n, desc="runs", unit="run", disable=not progress or n == 0,
               file=sys.stderr)

    def take(chunk_out):
        for i, val, err in chunk_out:
            if err is not None:
                raise RuntimeError(f"batch job {i} failed: {err}")
            results[i] = val
        bar.update(len(chunk_out))

    try:
        workers = min(workers, max(n, 1))
        if workers == 1:
            for i, spec in enumerate(jobs):
                take(_run_chunk([(i, spec)], metrics))
            return results
        # one run per task: the bar moves per finished run (a task's overhead, well under
        # a millisecond, is small against a run)
        tasks = [([(i, spec)], metrics) for i, spec in enumerate(jobs)]
        with contextlib.closing(pool_map(_run_chunk, tasks, workers)) as done:
            for _, out in done:
                take(out)
        return results
    finally:
        bar.close()


def metric_rows_to_columns(rows: Sequence[Mapping]) -> dict[str, np.ndarray]:
    """Rows of metrics (dicts) as columns (arrays), keys in first-seen order; a key
    missing from a row is NaN there."""
    keys: dict[str, None] = {}
    for r in rows:
        for k in r:
            keys.setdefault(k)
    return {k: np.array([r.get(k, np.nan) for r in rows]) for k in keys}
