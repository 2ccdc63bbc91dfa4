"""The tuner: robust cost over scenarios, CMA-ES with a checkpoint per generation, the
held-out evaluation and the report.

Cost of one run (dimensionless, lower is better)::

    J = sum_k rho_k  +  miss_weight * sum_k max(0, rho_k - 1)^2,

    rho = (rms_e_x_w / e_ref, rms_e_y_w / e_ref, rms_e_R / e_ref,
           peak_swing / peak_ref, residual / residual_ref,
           [tv / tv_ref, at_limit / sat_ref]),

with the tracking RMS over the manoeuvre's scoring window (:class:`Manoeuvre`), the
peak swing max(|alpha|, |beta|) over the whole run [deg] and the residual swing from
``residual_after`` s after the reference stops [deg]; what the drive sees, when its
references are set: ``tv``, the command's total variation (sum over the axes of
``|F_cmd,k+1 - F_cmd,k|`` per second, [N/s]: chatter), and ``at_limit``, the fraction of
samples after the first second with a command at or beyond a force limit. Each ``rho_k`` is a metric over the
value it is judged against: when the references are set to the targets' thresholds, a
run meets target k exactly when ``rho_k <= 1``. The first sum rewards margin on every
target; the second (``miss_weight`` > 0) weighs a missed target as it is judged, far more
than the same amount of margin elsewhere is worth, so the optimiser cannot buy one
axis's millimetres with another axis's miss. ``miss_weight = 0`` is the plain sum. A run that diverges costs
``1000 (2 - t_end / T)``: worse than any finished run, and less the later it failed.
The robust cost of a candidate over the training scenarios is
``mean(J) + worst_weight * max(J)``: the mean keeps the typical case good, the worst
term stops a candidate from buying it with one bad scenario.

Stability margins (when :attr:`CostWeights.margins` is set to targets ``(g, p, d)``: gain
[dB], phase [deg], delay [samples]): each candidate's small-signal loop
(:func:`cranectl.margins.margins`, at the shortest, the middle and the longest training
line, under the training conditions with their command delay taken out of the loop) adds
``margin_weight * max_lines sum_axes sum_k min(2, max(0, 1 - m_k / target_k))`` to its
robust cost (a short line's pendulum comes close to the drives' crossover and takes
phase there: a loop can meet its margins at the middle line and miss them at the shortest),
with the delay target raised to one sample over the conditions' delay: a candidate that
meets every margin pays nothing, one that misses pays for each miss in proportion to it
(a negative margin, an unstable loop, pays the cap of 2 per margin). The delay is taken out
because the delay margin is what must cover it.
"""

from __future__ import annotations

import math
import os
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..metrics import drive_metrics  # noqa: F401  (the cost's drive metrics, re-offered)
from .scenarios import Manoeuvre, Scenario
from .space import Space

DIVERGED = 1000.0
#: What a training run's controller may measure (:attr:`TuneSpec.sensor`).
SENSORS = ("ideal", "encoders")


@dataclass(frozen=True)
class CostWeights:
    e_ref: tuple[float, float, float] = (0.005, 0.005, 0.005)  # m, tracking scale per axis
    peak_ref: float = 1.0  # deg
    residual_ref: float = 0.5  # deg
    worst_weight: float = 0.5  # weight of the worst scenario in the robust cost
    miss_weight: float = 0.0  # weight of the squared excess over each reference (see above)
    tv_ref: float = math.inf  # N/s, the command's total variation's scale (inf: not scored)
    sat_ref: float = math.inf  # fraction of samples at a force limit's scale (inf: not scored)
    #: targets (gain margin [dB], phase margin [deg], delay margin [samples]) of every
    #: candidate's small-signal loop (see the module docstring); None: not scored
    margins: tuple[float, float, float] | None = None
    margin_weight: float = 100.0  # cost of missing one margin entirely

    def __post_init__(self):
        if self.margins is not None:
            m = tuple(float(v) for v in self.margins)
            if len(m) != 3 or not all(math.isfinite(v) and v > 0 for v in m):
                raise ValueError(f"CostWeights.margins must be three finite numbers > 0 (gain "
                                 f"dB, phase deg, delay samples), got {self.margins!r}")
            object.__setattr__(self, "margins", m)
        if not (math.isfinite(self.margin_weight) and self.margin_weight >= 0):
            raise ValueError(f"CostWeights.margin_weight must be a finite number >= 0, got "
                             f"{self.margin_weight!r}")


@dataclass(frozen=True)
class TuneSpec:
    """Everything a tuning run depends on (checked on resume)."""

    params: object  # CraneParams
    base: object  # ControllerConfig
    space: Space
    train: tuple[Scenario, ...]
    held_out: tuple[Scenario, ...]
    manoeuvre: Manoeuvre = field(default_factory=Manoeuvre)
    weights: CostWeights = field(default_factory=CostWeights)
    generations: int = 10
    popsize: int = 8
    sigma0: float = 0.2  # initial step in the unit cube
    seed: int = 1
    ts: float = 0.01  # s
    h: float = 2e-3  # s, integration step
    gravity_prior: bool = False  # start the R network's weights at M_c g of the scenario's nominal
    #: what the controller measures in training: "ideal" (the state) or "encoders" (the
    #: rig's encoder quantisation, :class:`cranectl.sim.loop.Quantizer`: 10 um, 1.5 mrad)
    sensor: str = "ideal"
    #: realistic conditions of the training and held-out runs (a preset name of
    #: :data:`cranectl.sim.conditions.PRESETS`; noise and gusts drawn from the scenario's
    #: seed), in place of ``sensor``; None: ``sensor`` alone
    conditions: str | None = None

    def __post_init__(self):
        if len(self.space) == 0:
            raise ValueError("TuneSpec: the parameter space is empty")
        if not self.train:
            raise ValueError("TuneSpec: no training scenarios")
        for n in ("generations", "popsize"):
            v = getattr(self, n)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"TuneSpec.{n} must be an integer >= 1, got {v!r}")
        if self.sensor not in SENSORS:
            raise ValueError(f"TuneSpec.sensor must be one of {', '.join(SENSORS)}, got "
                             f"{self.sensor!r}")
        if self.popsize < 2:
            raise ValueError(f"TuneSpec.popsize must be >= 2 for CMA-ES, got {self.popsize!r}")
        if self.conditions is not None:
            from ..sim.conditions import conditions

            conditions(self.conditions)  # a known name, or a one-line error naming it


def _with_prior(cfg, spec: TuneSpec):
    """``cfg`` with the prior the spec asks for (the line network's initial weights)."""
    from dataclasses import replace

    if not spec.gravity_prior:
        return cfg
    w = float(spec.params.M_c * spec.params.g)
    comp = cfg.compensator
    return replace(cfg, compensator=replace(comp, R=replace(comp.R, w_init=w)))


def _with_seed_and_prior(cfg, sc: Scenario, spec: TuneSpec):
    from dataclasses import replace

    comp = replace(cfg.compensator, seed=sc.seed)
    if spec.gravity_prior:  # prior knowledge: the nominal payload's weight on the line
        w = float(spec.params.M_c * spec.params.g)
        comp = replace(comp, R=replace(comp.R, w_init=w))
    return replace(cfg, compensator=comp)


def run_spec(cfg, sc: Scenario, spec: TuneSpec):
    """The batch job (:class:`cranectl.sim.batch.RunSpec`) that runs ``cfg`` on scenario
    ``sc``; its ``meta`` carries what :func:`score` needs (scoring window, residual time,
    cost weights), so a worker process can score the run alone."""
    from ..sim.batch import RunSpec

    m = spec.manoeuvre
    params = sc.crane(spec.params)
    cfg = _with_seed_and_prior(cfg, sc, spec)
    ref = m.reference(params, sc.R_d)
    T = m.length(params, sc.R_d)
    t0, t1 = m.score_window(params, sc.R_d)
    w = spec.weights
    meta = {"scenario": sc.key, "payload": sc.payload, "R_d": sc.R_d, "fcmac_seed": sc.seed,
            "t0": t0, "t1": t1, "t_residual": ref.t_stop + m.residual_after, "T": T,
            "e_ref": list(w.e_ref), "peak_ref": w.peak_ref, "residual_ref": w.residual_ref,
            "miss_weight": w.miss_weight, "tv_ref": w.tv_ref, "sat_ref": w.sat_ref}
    sensor = None
    if spec.sensor == "encoders":
        from ..sim.loop import Quantizer

        sensor = Quantizer()
    if spec.conditions is not None:
        sensor = None
    # built without the inert-compensator warnings: the tuner explores, and an inert
    # candidate simply scores badly
    return RunSpec(controller=cfg, options={"warn": False}, params=params, reference=ref,
                   R_d=sc.R_d,
                   duration=T, ts=spec.ts, h=spec.h, seed=sc.seed, meta=meta, sensor=sensor,
                   conditions=spec.conditions)


def _measures(spec) -> str:
    """What the report says the runs' controller measured and the drive did."""
    if spec.conditions is not None:
        from ..sim.conditions import conditions

        c = conditions(spec.conditions)
        return f"the runs are under the {c.name!r} conditions ({c.summary()})"
    return "the controller measures " + ("the state" if spec.sensor == "ideal" else
                                         "through encoder quantisation")


def run_cost(rho, miss_weight: float = 0.0) -> float:
    """``J`` of a finished run from its metrics over their references ``rho`` (see the
    module docstring), capped at :data:`DIVERGED`: a finished run never costs more than
    one that diverged."""
    rho = [float(r) for r in rho]
    j = sum(rho) + miss_weight * sum(max(0.0, r - 1.0) ** 2 for r in rho)
    return min(j, DIVERGED)


def score(res) -> dict:
    """One row of metrics and the cost of a finished run (see the module docstring)."""
    from ..metrics import residual_swing, summary

    mt = res.meta
    row = {"scenario": mt["scenario"], "payload": mt["payload"], "R_d": mt["R_d"],
           "seed": mt["fcmac_seed"], "status": res.status, "t_end": float(res.time[-1])}
    if res.ok:
        s = summary(res, mt["t0"], mt["t1"])
        whole = summary(res)
        row.update({f"rms_e_{a}": s[f"rms_e_{a}"] for a in ("x_w", "y_w", "R")})
        row["peak_swing_deg"] = max(whole["peak_alpha_deg"], whole["peak_beta_deg"])
        row["residual_deg"] = residual_swing(res, mt["t_residual"])
        rho = [row[f"rms_e_{a}"] / e for a, e in zip(("x_w", "y_w", "R"), mt["e_ref"])]
        rho += [row["peak_swing_deg"] / mt["peak_ref"], row["residual_deg"] / mt["residual_ref"]]
        row["tv"], row["at_limit"] = drive_metrics(res)
        for key, ref_key in (("tv", "tv_ref"), ("at_limit", "sat_ref")):
            if math.isfinite(mt.get(ref_key, math.inf)):
                rho.append(row[key] / mt[ref_key])
        row["cost"] = run_cost(rho, mt.get("miss_weight", 0.0))
    else:
        for k in ("rms_e_x_w", "rms_e_y_w", "rms_e_R", "peak_swing_deg", "residual_deg", "tv",
                  "at_limit"):
            row[k] = float("nan")
        row["cost"] = DIVERGED * (2.0 - row["t_end"] / mt["T"])
    return row


def evaluate(cfg, sc: Scenario, spec: TuneSpec) -> dict:
    """Run ``cfg`` on scenario ``sc`` in this process and return its row (:func:`score`)."""
    from ..sim.batch import run_spec as run_one

    return score(run_one(run_spec(cfg, sc, spec)))


def margin_setup(spec: TuneSpec):
    """``(lines, conditions, targets)`` of the margins term: the shortest, the middle and
    the longest training line, the training conditions without their command delay, and
    the targets with the delay target at least one sample over that delay (module
    docstring, :func:`cranectl.margins.split_delay`)."""
    from ..margins import TARGETS, split_delay
    from ..sim.conditions import conditions

    cond = conditions(spec.conditions)
    if spec.conditions is None and spec.sensor == "encoders":
        cond = conditions("lab")
    cond, targets = split_delay(cond, spec.weights.margins or TARGETS)
    Rs = [sc.R_d for sc in spec.train]
    lines = tuple(sorted({float(min(Rs)), float(np.median(Rs)), float(max(Rs))}))
    return lines, cond, targets


def margin_penalty(cfg, spec: TuneSpec) -> float:
    """The margins term of a candidate ``cfg`` (as evaluated: with its prior), 0 when
    the spec scores no margins (module docstring)."""
    if spec.weights.margins is None:
        return 0.0
    from ..margins import margins

    lines, cond, targets = margin_setup(spec)
    worst = 0.0
    for R in lines:
        short = 0.0
        for m in margins(cfg, spec.params, R, spec.ts, cond, n=1000):
            for v, t in zip((m.gain_db, m.phase_deg, m.delay_samples), targets):
                v = float(v)
                short += 2.0 if math.isnan(v) else min(2.0, max(0.0, 1.0 - v / t))
        worst = max(worst, short)
    return spec.weights.margin_weight * worst


def _candidate_cost(spec: TuneSpec, u, rows) -> float:
    """The robust cost of the candidate at ``u`` with its rows, plus its margins term."""
    c = robust_cost(rows, spec.weights)
    if spec.weights.margins is not None:
        c += margin_penalty(_with_prior(spec.space.apply(spec.base, u), spec), spec)
    return c


def robust_cost(rows, weights: CostWeights) -> float:
    c = np.array([r["cost"] for r in rows])
    return float(c.mean() + weights.worst_weight * c.max())


def _map(spec, jobs, workers, bar):
    """Rows of ``jobs`` ((spec, u, scenario) triples), in order, run by
    :func:`cranectl.sim.batch.run_batch` over ``workers`` processes."""
    from ..sim.batch import run_batch

    specs = [run_spec(sp.space.apply(sp.base, u), sc, sp) for sp, u, sc in jobs]
    rows = run_batch(specs, workers=workers, progress=False, metrics=score)
    if bar is not None:
        bar.update(len(rows))
    return rows


#: The checkpoint of a tuning run, in ``--out``; the files it writes there.
CHECKPOINT = "checkpoint.json"
TUNE_FILES = ("tuned.toml", "REPORT.md", "scenarios.csv", "history.csv", "cost_history.png",
              CHECKPOINT)
#: A checkpoint larger than this is refused unread [bytes].
CHECKPOINT_MAX_BYTES = 64 << 20
_CHECKPOINT_FORMAT = "cranectl-tune-checkpoint-1"


def _spec_key(spec: TuneSpec) -> str:
    return repr(asdict(spec))


def _rng_state() -> dict:
    name, keys, pos, has_gauss, gauss = np.random.get_state()
    return {"keys": [int(k) for k in keys], "pos": int(pos), "has_gauss": int(has_gauss),
            "gauss": float(gauss)}


def _set_rng_state(r: dict) -> None:
    np.random.set_state(("MT19937", np.array(r["keys"], dtype=np.uint32), r["pos"],
                         r["has_gauss"], r["gauss"]))


def _save_checkpoint(path: Path, state: dict) -> None:
    """The checkpoint as JSON (no pickle: nothing in it is ever executed on load): the
    optimiser's history, from which :func:`_resume` rebuilds CMA-ES by replaying it."""
    from .._io import atomic_write

    data = {"format": _CHECKPOINT_FORMAT,
            **{k: state[k] for k in ("spec_key", "generation", "history", "best_u",
                                     "best_cost", "base_cost", "asked", "np_random")}}
    atomic_write(path, lambda fh: json.dump(data, fh))


class CheckpointError(ValueError):
    """A tuning checkpoint that cannot be used; the message names the file and why."""


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_rng(r) -> bool:
    return (isinstance(r, dict) and isinstance(r.get("keys"), list) and len(r["keys"]) == 624
            and all(isinstance(k, int) and 0 <= k < 2 ** 32 for k in r["keys"])
            and isinstance(r.get("pos"), int) and 0 <= r["pos"] <= 624
            and r.get("has_gauss") in (0, 1) and _is_num(r.get("gauss")))


def _load_checkpoint(path: Path, spec: TuneSpec) -> dict:
    """The checkpoint at ``path``, every field checked (types, sizes, ranges, that it
    belongs to ``spec``); :class:`CheckpointError` in one line naming the file and what
    is wrong."""
    shown = repr(str(path))

    def bad(why):
        return CheckpointError(f"tuning checkpoint {shown} {why}; remove it or pass --fresh")

    try:
        if not path.is_file():
            raise bad("is not a regular file")
        if path.stat().st_size > CHECKPOINT_MAX_BYTES:
            raise bad(f"is larger than {CHECKPOINT_MAX_BYTES >> 20} MB")
        d = json.loads(path.read_text(encoding="utf-8"))
    except CheckpointError:  # not a regular file, too large: said as is, not as "not JSON"
        raise
    except OSError as e:
        raise bad(f"cannot be read ({e.strerror or e})") from None
    except (ValueError, RecursionError) as e:  # not JSON, not UTF-8, truncated
        raise bad(f"is not JSON ({str(e).splitlines()[0][:80]})") from None
    if not isinstance(d, dict) or d.get("format") != _CHECKPOINT_FORMAT:
        raise bad(f"is not a cranectl tune checkpoint (no format {_CHECKPOINT_FORMAT!r})")
    if d.get("spec_key") != _spec_key(spec):
        raise CheckpointError(f"{path} belongs to a different tuning setup; use another --out "
                              f"or start afresh (--fresh)")
    n, dim, pop = d.get("generation"), len(spec.space), spec.popsize
    if not (isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= spec.generations):
        raise bad(f"has generation {n!r}, not an integer in 0..{spec.generations}")
    for k in ("best_cost", "base_cost"):
        if not _is_num(d.get(k)):
            raise bad(f"has {k} {d.get(k)!r}, not a number")
    bu = d.get("best_u")
    if not (isinstance(bu, list) and len(bu) == dim and all(_is_num(v) and 0 <= v <= 1
                                                            for v in bu)):
        raise bad(f"has best_u not {dim} numbers in [0, 1]")
    hist = d.get("history")
    if not (isinstance(hist, list) and len(hist) == n and all(
            isinstance(h, dict) and set(h) == {"generation", "best", "median", "best_so_far"}
            and all(_is_num(v) for v in h.values()) for h in hist)):
        raise bad(f"has a history that is not {n} generations of best, median, best_so_far")
    asked = d.get("asked")
    if not (isinstance(asked, list) and len(asked) == n):
        raise bad(f"has no record of its {n} generations' candidates")
    for g, a in enumerate(asked, 1):
        ok = (isinstance(a, dict) and _check_rng(a.get("rng"))
              and isinstance(a.get("X"), list) and len(a["X"]) == pop
              and all(isinstance(x, list) and len(x) == dim
                      and all(_is_num(v) and 0 <= v <= 1 for v in x) for x in a["X"])
              and isinstance(a.get("costs"), list) and len(a["costs"]) == pop
              and all(_is_num(c) and not math.isnan(c) for c in a["costs"]))
        if not ok:
            raise bad(f"has a malformed record of generation {g} ({pop} candidates of "
                      f"{dim} numbers in [0, 1], their costs and the random state)")
    if not _check_rng(d.get("np_random")):
        raise bad("has a malformed random state")
    return d


def _resume(path: Path, spec: TuneSpec, cma) -> dict:
    """Rebuild the optimiser of a checkpoint: a fresh CMA-ES of the same spec told the
    recorded generations again (each asked from the recorded random state: the same
    candidates, checked)."""
    state = _load_checkpoint(path, spec)
    es = _new_es(spec, cma)
    for g, a in enumerate(state["asked"], 1):
        _set_rng_state(a["rng"])
        X = [np.clip(np.asarray(x, float), 0.0, 1.0) for x in es.ask()]
        if not np.array_equal(np.array(X), np.array(a["X"], dtype=float)):
            raise CheckpointError(f"tuning checkpoint {str(path)!r} does not replay: "
                                  f"generation {g}'s candidates differ (another version of "
                                  f"cma?); remove it or pass --fresh")
        es.tell([list(x) for x in X], a["costs"])
    _set_rng_state(state["np_random"])
    state["es"] = es
    return state


def _new_es(spec: TuneSpec, cma):
    return cma.CMAEvolutionStrategy(spec.space.encode(spec.base), spec.sigma0, {
        "bounds": [0.0, 1.0], "popsize": spec.popsize, "seed": spec.seed, "verbose": -9})


def tune(spec: TuneSpec, out_dir, workers: int | None = None, progress: bool = True,
         resume: bool = True, stop_after: int | None = None, command: str = "") -> dict:
    """Run CMA-ES for ``spec.generations`` generations, checkpointing to
    ``out_dir/checkpoint.json`` after each; with ``resume`` a matching checkpoint is
    continued (a checkpoint of a different spec, or one that fails its checks, is a
    :class:`CheckpointError`, never silently mixed).
    ``stop_after`` ends this call after that many generations (for a test of resuming).
    Returns ``{"best_u", "best_cost", "history", "config", "done"}``; when done, the
    report is written (:func:`write_report`); ``command``, the command line that ran
    the tuning, heads the written config."""
    try:
        import cma
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise ImportError("cranectl tune needs the cma package: pip install 'cranectl[tune]'") \
            from None

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ck = out / CHECKPOINT
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if resume and (ck.exists() or ck.is_symlink()):
        state = _resume(ck, spec, cma)
    else:
        x0 = spec.space.encode(spec.base)
        es = _new_es(spec, cma)
        state = {"spec_key": _spec_key(spec), "es": es, "history": [],
                 "best_u": [float(v) for v in x0], "best_cost": math.inf, "generation": 0,
                 "asked": [], "np_random": _rng_state()}
        base_rows = _map(spec, [(spec, x0, sc) for sc in spec.train], workers, None)
        state["base_cost"] = _candidate_cost(spec, x0, base_rows)
        state["best_cost"] = state["base_cost"]
    es = state["es"]
    n_train = len(spec.train)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=spec.generations * spec.popsize * n_train,
                   initial=state["generation"] * spec.popsize * n_train, desc="tune",
                   unit="run", file=sys.stderr, leave=False)
    done_now = 0
    try:
        while state["generation"] < spec.generations:
            if stop_after is not None and done_now >= stop_after:
                break
            rng = _rng_state()
            X = [np.clip(np.asarray(x, float), 0.0, 1.0) for x in es.ask()]
            jobs = [(spec, x, sc) for x in X for sc in spec.train]
            rows = _map(spec, jobs, workers, bar)
            costs = [_candidate_cost(spec, X[i], rows[i * n_train:(i + 1) * n_train])
                     for i in range(len(X))]
            es.tell([list(x) for x in X], costs)
            i_best = int(np.argmin(costs))
            if costs[i_best] < state["best_cost"]:
                state["best_cost"], state["best_u"] = costs[i_best], list(map(float, X[i_best]))
            state["generation"] += 1
            state["history"].append({"generation": state["generation"],
                                     "best": float(np.min(costs)),
                                     "median": float(np.median(costs)),
                                     "best_so_far": state["best_cost"]})
            state["asked"].append({"rng": rng, "X": [[float(v) for v in x] for x in X],
                                   "costs": [float(c) for c in costs]})
            state["np_random"] = _rng_state()
            _save_checkpoint(ck, state)
            done_now += 1
        if state["generation"] >= spec.generations:
            cfg = _with_prior(spec.space.apply(spec.base, state["best_u"]), spec)
            result = {"best_u": state["best_u"], "best_cost": state["best_cost"],
                      "base_cost": state["base_cost"], "history": state["history"],
                      "config": cfg, "done": True}
            if bar is not None:
                bar.close()
                bar = None
            write_report(spec, result, out, workers, command)
            return result
    finally:
        if bar is not None:
            bar.close()
    cfg = _with_prior(spec.space.apply(spec.base, state["best_u"]), spec)
    return {"best_u": state["best_u"], "best_cost": state["best_cost"],
            "base_cost": state["base_cost"], "history": state["history"], "config": cfg,
            "done": False}


def write_report(spec: TuneSpec, result: dict, out: Path, workers: int = 1,
                 command: str = "") -> None:
    """``tuned.toml`` (the config), ``history.csv``, ``cost_history.png``,
    ``scenarios.csv`` (every training and held-out scenario with the tuned config) and
    ``REPORT.md``."""
    import io

    from .._io import atomic_write

    # the config as it was evaluated (with the prior), at the base's seed
    cfg = result["config"]
    cfg = cfg.replace(name=f"tuned-{spec.params.name}")
    header = (f"tuned by cranectl tune: CMA-ES, {len(result['history'])} generations x "
              f"{spec.popsize} candidates x {len(spec.train)} scenarios on {spec.params.name}; "
              f"robust cost {result['base_cost']:.4g} -> {result['best_cost']:.4g}")
    if command:
        header += f"\nregenerate: {command}"
    cfg.save(out / "tuned.toml", header=header)
    hist = result["history"]
    atomic_write(out / "history.csv", lambda fh: _csv(fh, hist))
    sets = [("train", sc) for sc in spec.train] + [("held-out", sc) for sc in spec.held_out]
    rows = _map(spec, [(spec, result["best_u"], sc) for _, sc in sets], workers, None)
    for (name, _), r in zip(sets, rows):
        r["set"] = name
    atomic_write(out / "scenarios.csv", lambda fh: _csv(fh, rows))
    _plot_history(out / "cost_history.png", hist, result["base_cost"])
    buf = io.StringIO()
    buf.write(f"# Tuning report: {spec.params.name}\n\n")
    buf.write(f"CMA-ES, {len(hist)} generations x {spec.popsize} candidates x "
              f"{len(spec.train)} training scenarios; robust cost mean + "
              f"{spec.weights.worst_weight:g} x worst; {_measures(spec)} in every run. "
              f"Base cost {result['base_cost']:.3f}, "
              f"tuned {result['best_cost']:.3f}.\n\n")
    buf.write("Tuned parameters:\n\n| parameter | value |\n|---|---|\n")
    for k, v in spec.space.values(result["best_u"]).items():
        buf.write(f"| {k} | {v:.4g} |\n")
    from ..margins import margins as _margins, table as _mtable

    lines, mcond, (g, p, d) = margin_setup(spec)
    scored = "scored" if spec.weights.margins is not None else "not scored"
    buf.write(f"\nMargins of the tuned config ({scored}; {mcond.name}; targets {g:g} dB, "
              f"{p:g} deg, {d:g} samples):\n")
    for R in lines:
        ms = _margins(cfg, spec.params, R, spec.ts, mcond)
        ok = all(m.gain_db >= g and m.phase_deg >= p and m.delay_samples >= d for m in ms)
        buf.write(f"\nline {R:.3g} m: {'met' if ok else 'NOT met'}\n\n```\n{_mtable(ms)}"
                  f"\n```\n")
    buf.write("\n![cost history](cost_history.png)\n\n")
    buf.write("| set | scenario | status | RMS e x_w [mm] | RMS e y_w [mm] | RMS e R [mm] | "
              "peak swing [deg] | residual [deg] | TV [N/s] | at limit [%] | cost |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|\n")
    for r in rows:
        buf.write(f"| {r['set']} | {r['scenario']} | {r['status'][:40]} | "
                  f"{1e3 * r['rms_e_x_w']:.2f} | {1e3 * r['rms_e_y_w']:.2f} | "
                  f"{1e3 * r['rms_e_R']:.2f} | {r['peak_swing_deg']:.3f} | "
                  f"{r['residual_deg']:.3f} | {r['tv']:.0f} | {100 * r['at_limit']:.1f} | "
                  f"{r['cost']:.3f} |\n")
    for name in ("train", "held-out"):
        c = np.array([r["cost"] for r in rows if r["set"] == name])
        if c.size:
            buf.write(f"\n{name}: median cost {np.median(c):.3f}, worst {c.max():.3f}")
    buf.write("\n")
    text = buf.getvalue()
    atomic_write(out / "REPORT.md", lambda fh: fh.write(text))


def _csv(fh, rows):
    import csv

    if not rows:
        return
    keys = list(rows[0])
    w = csv.DictWriter(fh, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)


def _plot_history(path, hist, base_cost):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._io import atomic_write

    fig, ax = plt.subplots(figsize=(6, 3.5))
    g = [h["generation"] for h in hist]
    ax.semilogy(g, [h["median"] for h in hist], "o-", label="generation median")
    ax.semilogy(g, [h["best"] for h in hist], "s-", label="generation best")
    ax.semilogy(g, [h["best_so_far"] for h in hist], "k--", label="best so far")
    ax.axhline(base_cost, color="grey", lw=0.8, label="base config")
    ax.set_xlabel("generation")
    ax.set_ylabel("robust cost")
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), mode="wb")
    plt.close(fig)
