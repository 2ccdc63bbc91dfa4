"""The structure comparison of the chapter job: the open question of Section 4.6 (which
number of rules, which resolution) asked in short runs inside the job.

Each compensator structure of :data:`cranectl.control.ensemble.DEFAULT_CANDIDATES`
(dense FCMAC with 10, 20, 50 rules; tiled FCMAC at m = 16 and 32; Albus's CMAC) alone,
and the switching ensemble of all six, each with PD (4.14) and no anti-swing law, on
the experiment's circle under the ``lambda`` gain reading (the first reading of the
setup when it has no ``lambda``): the loop in which the compensator decides the
tracking. The runs are short (one lap, or the setup's laps when fewer, then a 5 s
ramp-out and 5 s hold) so the job stays fast; the full answer over a scenario set
(payloads, line lengths, seeds) is ``benchmarks/bench_structure.py``.

Per run: RMS tracking error per axis over the last full-speed lap (the whole lap of a
one-lap run, learning included), peak swing, the estimate against the true uncertainty
f(s) (:func:`.analysis.true_uncertainty`) over the same window, the controller's wall
time per sample and its learned parameters' memory; for the ensemble which candidate
drove when. The run itself takes the compiled loop where it can (:func:`simulate`'s
default; its numbers are the per-sample loop's, bit for bit). The time per sample is
the median wall time of the controller's call from Python over the first
:data:`TIMING_WINDOW` s of the run (the median, so that the first call's loading of the
compiled kernels does not count): measured in the run when it takes the per-sample loop
anyway, else in a per-sample run of that window alone with a new controller built the
same way (the same trajectory: the loops agree bit for bit).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from .setup import ChapterSetup, gains

STRUCTURES = ("dense10", "dense20", "dense50", "tiled16", "tiled32", "albus")

#: The first part of a run over which the controller's calls are timed [s].
TIMING_WINDOW = 5.0


def structure_setup(setup: ChapterSetup) -> tuple[ChapterSetup, str]:
    """The short setup of the comparison and its gain reading."""
    rd = "lambda" if "lambda" in setup.readings else setup.readings[0]
    short = replace(setup, laps=min(1.0, setup.laps), ramp_out=min(5.0, setup.ramp_out),
                    hold=min(5.0, setup.hold))
    return short, rd


class _Timed:
    def __init__(self, inner):
        self.inner, self.name, self.ts = inner, inner.name, inner.ts
        self.learning = inner.learning
        self.walls: list[float] = []
        self.log = {}

    def reset(self):
        self.inner.reset()
        self.walls, self.log = [], {}

    def __call__(self, t, x, ref):
        t0 = time.perf_counter()
        u = self.inner(t, x, ref)
        self.walls.append(time.perf_counter() - t0)
        self.log = self.inner.log
        return u


def build(structure: str, setup: ChapterSetup, reading: str):
    """PD (4.14) with one structure, or ``"switching"`` for the ensemble of all."""
    from ..control.ensemble import DEFAULT_CANDIDATES, PDSwitching, candidate_networks
    from ..control.pd_fcmac import PDFCMAC

    g = gains(reading, setup)
    if structure == "switching":
        return PDSwitching(g["kp"], g["kd"], ts=setup.ts,
                           candidates=candidate_networks(k_w=setup.k_w, seed=setup.seed))
    nets = candidate_networks({structure: DEFAULT_CANDIDATES[structure]}, k_w=setup.k_w,
                              seed=setup.seed)[structure]
    return PDFCMAC(g["kp"], g["kd"], ts=setup.ts, networks=nets, name=f"pd+{structure}")


def run_structure(args) -> tuple[str, dict, object]:
    """One run and its row (module docstring)."""
    from ..metrics import summary
    from ..plant import CraneModel, preset
    from ..sim import simulate
    from .analysis import compare_estimate, true_uncertainty

    from ..sim.loop import compiled_engine_for

    structure, setup, reading = args
    ctrl = build(structure, setup, reading)
    learned = sum(np.asarray(v).nbytes for k, v in ctrl.state_dict().items()
                  if k in ctrl.learned_keys)
    model = CraneModel(preset(setup.preset))
    ref = setup.reference()
    meta = {"structure": structure, "reading": reading}
    n_timed = max(1, round(min(TIMING_WINDOW, setup.duration) / setup.ts))
    if compiled_engine_for(model, ctrl) is None:  # the per-sample loop anyway: timed in it
        timed = _Timed(ctrl)
        res = simulate(model, timed, ref, setup.duration, ts=setup.ts, h=setup.h, meta=meta)
        walls = timed.walls[:n_timed]
    else:
        res = simulate(model, ctrl, ref, setup.duration, ts=setup.ts, h=setup.h, meta=meta)
        timed = _Timed(build(structure, setup, reading))
        simulate(model, timed, ref, n_timed * setup.ts, ts=setup.ts, h=setup.h,
                 engine="python")
        walls = timed.walls
    t0, t1 = setup.last_lap()
    if t0 < 0:  # less than a lap: the whole full-speed part
        t0 = 0.0
    row = {"structure": structure, "status": res.status, "ok": res.ok,
           "us_per_sample": 1e6 * float(np.median(walls)) if walls else math.nan,
           "param_kB": learned / 1e3}
    lap = summary(res, t0, t1)
    for a in ("x_w", "y_w", "R"):
        row[f"rms_e_{a}"] = lap[f"rms_e_{a}"]
    row["peak_swing_deg"] = float(np.degrees(max(np.max(np.abs(res["alpha"])),
                                                 np.max(np.abs(res["beta"])))))
    w = res.window(t0, t1)
    g = gains(reading, setup)
    f = true_uncertainty(model, w, ref, g["kp"] / g["kd"])
    for a, v in compare_estimate(w, f).items():
        row[f"corr_{a}"] = v["corr"]
        row[f"gap_{a}"] = v["rms_gap"]
        row[f"rms_f_{a}"] = v["rms_f"]
    if structure == "switching":
        ens = ctrl.ensemble
        d = res["ctrl.driver"][:-1]
        row["shares"] = {n: float(np.mean(d == i)) for i, n in enumerate(ens.names)}
        row["switches"] = [list(s) for s in ens.switches]
        row["names"] = list(ens.names)
    return structure, row, res


def structure_jobs(setup: ChapterSetup) -> list[tuple]:
    """The arguments of :func:`run_structure`, one per structure and the ensemble."""
    short, rd = structure_setup(setup)
    return [(s, short, rd) for s in STRUCTURES + ("switching",)]


def collect(setup: ChapterSetup, out) -> dict:
    """The comparison from the :func:`run_structure` outputs (any order)."""
    short, rd = structure_setup(setup)
    by = {s: (row, res) for s, row, res in out}
    rows = {s: by[s][0] for s in STRUCTURES + ("switching",)}
    t0, t1 = short.last_lap()
    return {"reading": rd, "laps": short.laps, "duration": short.duration,
            "window": (max(t0, 0.0), t1), "timing_window": min(TIMING_WINDOW, short.duration),
            "rows": rows, "switching_run": by["switching"][1]}


def compare_structures(setup: ChapterSetup, workers: int | None = None) -> dict:
    """Run every structure and the ensemble (in ``setup.workers`` processes); returns
    ``{"setup": ..., "reading": ..., "rows": {structure: row}, "switching_run": SimResult,
    "window": (t0, t1)}``."""
    jobs = structure_jobs(setup)
    workers = setup.workers if workers is None else workers
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            out = list(ex.map(run_structure, jobs))
    else:
        out = [run_structure(j) for j in jobs]
    return collect(setup, out)


__all__ = ["STRUCTURES", "build", "collect", "compare_structures", "run_structure", "structure_jobs",
           "structure_setup"]
