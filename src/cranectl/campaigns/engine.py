"""Running a campaign: cells over an executor, a journal as checkpoint, resumption.

A campaign is the grid sample x manoeuvre x controller (:class:`CampaignConfig`). Each
cell is a pure function of the configuration and its key: the worker draws the sample
(:func:`cranectl.campaigns.design.draw_sample`), builds the run as a
:class:`cranectl.sim.batch.RunSpec` (so it takes the compiled loop wherever the batch
runner does) and returns one row of :data:`cranectl.metrics.RUN_METRICS`. Identical
seeds therefore give identical rows on any executor.

Execution goes through any ``concurrent.futures``-style executor (``submit`` returning
futures that ``concurrent.futures.wait`` understands): by default a local process pool
whose workers die with the parent; with a Dask scheduler address, the Dask client's
executor (``distributed`` is an optional extra, imported only then).

Checkpoint: every finished cell is appended to ``journal.jsonl`` in the output folder
(one JSON line, flushed and synced before the progress bar moves). A campaign started
again on the same folder with the same configuration reads the journal, drops a torn
last line, counts a cell the journal holds twice once, and runs only the cells that are
not in it: no finished cell runs twice. A different configuration on the same folder is
refused, and so is a journal line or a ``campaign.json`` that is not what this module
wrote (one line naming the file, before anything is written). One campaign at a time
writes a folder: a second one started into it while the first runs is refused (a lock
the OS releases when the first ends, even killed). When every cell is done the
results are written (Parquet if pyarrow is installed, else CSV), with the samples'
factors, a Markdown summary and box plots.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .design import MANOEUVRES

JOURNAL = "journal.jsonl"
CONFIG = "campaign.json"
LOCK = ".campaign.lock"


class CampaignBusy(ValueError):
    """Another campaign is running into the same output folder."""


def _lock(out: Path):
    """An exclusive lock on the campaign in ``out`` (on a lock file, held by this process
    until :func:`_unlock`, released by the OS if the process dies): a second campaign
    into the same folder is refused instead of doubling the journal."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - no flock (Windows): no lock
        return None
    fh = open(out / LOCK, "a+")
    try:
        # a POSIX record lock: owned by this process alone (the pool's forked workers do
        # not inherit it), released when it ends however it ends
        fcntl.lockf(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        who = fh.read().strip()
        fh.close()
        raise CampaignBusy(f"output folder {str(out)!r} is in use by another campaign"
                           f"{f' (process {who})' if who.isdigit() else ''}; wait for it "
                           f"to end or choose another --out") from None
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    return fh


def _unlock(fh) -> None:
    if fh is not None:
        fh.close()


@dataclass(frozen=True)
class CampaignConfig:
    """What a campaign runs. ``controllers``: registry names; ``reference``: the one the
    paired differences are taken against; ``limits``: controller -> number of samples it
    runs on (the first ones; e.g. a slow model-based baseline on a stated subset; its
    paired comparisons use those samples only); ``time_scale`` scales the manoeuvres'
    durations (1 = as specified); ``gains`` is the reading of the chapter's position gains
    (:func:`cranectl.control.chapter_gains`) given to the registry's PD/PID-based
    controllers (the baselines have their own, stated in :mod:`.baselines`). ``sensor``
    False drops the sensor factor (exact measurements); either way a controller the
    compiled closed loop supports takes it (the sensor is compiled too)."""

    controllers: tuple[str, ...]
    reference: str
    samples: int = 20
    seed: int = 0
    manoeuvres: tuple[str, ...] = MANOEUVRES
    preset: str = "chapter"
    ts: float = 0.01
    h: float = 1e-3
    time_scale: float = 1.0
    limits: tuple[tuple[str, int], ...] = field(default_factory=tuple)
    gains: str = "lambda"  # reading of the chapter's position gains for the registry's PD/PID
    sensor: bool = True  # sensor noise and quantisation (False: exact measurements)
    #: realistic conditions (a preset name of :data:`cranectl.sim.conditions.PRESETS`) on
    #: top of the sampled crane: their sensing replaces the sampled sensor noise, their
    #: drive (delay, lag, slew) is added, their wind adds to the sampled push and wind;
    #: noise and gusts drawn from each sample's own stream. Empty: none.
    conditions: str = ""
    configs: tuple[tuple[str, str], ...] = field(default_factory=tuple)  # (label, TOML text)
    #: a crane file's text (:func:`cranectl.plant.loads_plant`): the nominal crane instead
    #: of the preset's (empty: the preset)
    plant: str = ""

    def __post_init__(self):
        from ..control import registry

        self.nominal()  # a clear error for an unknown preset or a bad crane file
        if self.conditions:
            from ..sim.conditions import conditions as _conditions

            object.__setattr__(self, "conditions", _conditions(self.conditions).name)
        from ..control import chapter_gains

        chapter_gains(self.gains)  # a clear error for an unknown reading
        if not self.controllers:
            raise ValueError("a campaign needs at least one controller")
        labels = [label for label, _ in self.configs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"config labels listed twice: {', '.join(labels)}")
        from ..control.config import ConfigError, loads

        for label, text in self.configs:
            if label in registry.REGISTRY:
                raise ValueError(f"config label {label!r} is a registry controller's name; "
                                 "give the config another name")
            try:
                loads(text)
            except ConfigError as e:
                raise ValueError(f"config {label!r}: {e}") from None
        for c in self.controllers:
            if c not in registry.REGISTRY and c not in labels and not self.is_policy(c):
                raise ValueError(f"unknown controller {c!r}; choose from "
                                 f"{', '.join(registry.names() + labels)}")
        unused = [label for label in labels if label not in self.controllers]
        if unused:
            raise ValueError(f"config {unused[0]!r} is given but not among the controllers")
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError(f"controllers listed twice: {', '.join(self.controllers)}")
        if self.reference not in self.controllers:
            raise ValueError(f"reference controller {self.reference!r} is not among the "
                             f"campaign's controllers ({', '.join(self.controllers)})")
        for m in self.manoeuvres:
            if m not in MANOEUVRES:
                raise ValueError(f"unknown manoeuvre {m!r}; choose from {', '.join(MANOEUVRES)}")
        if not self.manoeuvres or len(set(self.manoeuvres)) != len(self.manoeuvres):
            raise ValueError(f"manoeuvres must be distinct and at least one, got {self.manoeuvres}")
        if not (isinstance(self.samples, int) and self.samples >= 1):
            raise ValueError(f"samples must be an integer >= 1, got {self.samples!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not (math.isfinite(self.time_scale) and self.time_scale > 0):
            raise ValueError(f"time_scale must be a finite positive number, got {self.time_scale!r}")
        from ..sim import check_steps

        check_steps(self.ts, self.h)
        for name, n in self.limits:
            if name not in self.controllers:
                raise ValueError(f"limit given for {name!r}, which is not in the campaign")
            if not (isinstance(n, int) and n >= 1):
                raise ValueError(f"limit for {name!r} must be an integer >= 1, got {n!r}")

    def nominal(self):
        """The nominal crane: the crane file's (``plant``) or the preset's."""
        from ..plant import loads_plant, preset

        return loads_plant(self.plant, "campaign crane") if self.plant else preset(self.preset)

    def is_config(self, controller: str) -> bool:
        """True when ``controller`` is one of the campaign's configurations (cranectl
        controllers built by :func:`cranectl.control.config.build_controller`; a
        baseline kind among them is designed on the nominal crane)."""
        return controller in dict(self.configs)

    @staticmethod
    def is_policy(controller: str) -> bool:
        """True when ``controller`` names a policy (``policy:...``, built by
        :func:`cranectl.interop.policy.policy_controller`)."""
        return controller.startswith("policy:")

    def model_based(self, controller: str) -> bool:
        """True for a controller built on the nominal crane model (a baseline)."""
        from ..control import registry

        if self.is_config(controller):
            from ..control.config import loads

            return loads(dict(self.configs)[controller]).is_baseline
        if self.is_policy(controller):
            return False
        return registry.REGISTRY[controller].needs_model

    def samples_of(self, controller: str) -> int:
        return min(self.samples, dict(self.limits).get(controller, self.samples))

    def cells(self) -> list[tuple[int, str, str]]:
        """Every (sample, manoeuvre, controller) key, sample-major."""
        return [(i, m, c) for i in range(self.samples) for m in self.manoeuvres
                for c in self.controllers if i < self.samples_of(c)]

    def to_json(self) -> dict:
        d = asdict(self)
        d["controllers"] = list(self.controllers)
        d["manoeuvres"] = list(self.manoeuvres)
        d["limits"] = [list(x) for x in self.limits]
        d["configs"] = [list(x) for x in self.configs]
        return d

    @classmethod
    def from_json(cls, d: dict) -> CampaignConfig:
        d = dict(d)
        d["controllers"] = tuple(d["controllers"])
        d["manoeuvres"] = tuple(d["manoeuvres"])
        d["limits"] = tuple((str(a), int(b)) for a, b in d.get("limits", ()))
        d["configs"] = tuple((str(a), str(b)) for a, b in d.get("configs", ()))
        return cls(**d)


# ---------------------------------------------------------------------- the cell


def run_cell(cfg: CampaignConfig, key) -> dict:
    """The row of one (sample, manoeuvre, controller) cell: the sample's factors, the
    metrics of :func:`cranectl.metrics.run_metrics`, the run's status, and the wall time
    of the run and, for a controller that records them, its mean compute time per sample
    (the last two are measurements of this machine, not results)."""
    from ..metrics import run_metrics
    from ..sim.batch import RunSpec, build_run
    from ..sim.loop import simulate
    from .design import NoisySensor, disturbances, draw_sample, manoeuvre, sample_params

    i, m, c = int(key[0]), str(key[1]), str(key[2])
    nominal = cfg.nominal()
    s = draw_sample(cfg.seed, i, nominal)
    ref, t_stop, duration = manoeuvre(m, s.R0, cfg.time_scale)
    F, noise = disturbances(s, duration, cfg.ts)
    from ..control import chapter_gains

    if cfg.is_config(c):  # a configuration: its own gains and limits, no model
        from ..control.config import loads

        controller, options = loads(dict(cfg.configs)[c]), {}
        if controller.is_baseline:  # a baseline's config: designed on the nominal crane too
            options = {"nominal": nominal}
    elif cfg.is_policy(c):  # a policy: its own gains, no model
        from functools import partial

        from ..interop.policy import policy_controller

        controller, options = partial(policy_controller, c, R=s.R0), {}
    else:
        controller = c
        options = {k: tuple(float(x) for x in v) for k, v in chapter_gains(cfg.gains).items()}
        options["nominal"] = nominal  # a model-based one: designed on it, never the sample
    params = sample_params(nominal, s)
    sensor, drive = (NoisySensor(noise) if cfg.sensor else None), None
    if cfg.conditions:  # the named conditions on top of the sample (see CampaignConfig)
        from ..sim.checks import plan_run
        from ..sim.conditions import conditions as _conditions

        n = plan_run(duration, cfg.ts, cfg.h).n_samples
        c_sensor, drive, Fw = _conditions(cfg.conditions).for_run(params, n, cfg.ts,
                                                                   seed=s.stream)
        sensor = c_sensor if c_sensor is not None else sensor
        if Fw is not None:
            F = F.copy()
            k = min(len(F), len(Fw))
            F[:k] += Fw[:k]
    spec = RunSpec(controller=controller, options=options, params=params,
                   reference=ref, R_d=s.R0, duration=duration, ts=cfg.ts, h=cfg.h, seed=0,
                   sensor=sensor, payload_force=F, meta={"sample": i, "manoeuvre": m})
    model, ctrl, ref = build_run(spec)
    from ..sim.loop import compiled_engine_for

    compiled = compiled_engine_for(model, ctrl, spec.sensor) is not None
    t0 = time.perf_counter()
    res = simulate(model, ctrl, ref, spec.duration, ts=spec.ts, h=spec.h, sensor=spec.sensor,
                   payload_force=spec.payload_force, drive=drive, engine=spec.engine,
                   meta=dict(spec.meta))
    wall = time.perf_counter() - t0
    st = getattr(ctrl, "solve_times", None)
    row = {"sample": i, "manoeuvre": m, "controller": c, **run_metrics(res, t_stop),
           "status": res.status, "wall_s": wall, "compiled": float(compiled),
           "ctrl_ms_per_sample": 1e3 * float(sum(st) / len(st)) if st else math.nan}
    return row


def run_cells(cfg: CampaignConfig, keys) -> list[dict]:
    return [run_cell(cfg, k) for k in keys]


# ---------------------------------------------------------------------- journal


def _key(row) -> tuple[int, str, str]:
    return int(row["sample"]), str(row["manoeuvre"]), str(row["controller"])


def _entry(line: str) -> dict:
    """One journal line as a row; ValueError if it is not one (a cell key and every
    metric)."""
    from ..metrics import RUN_METRICS

    r = json.loads(line)
    if not isinstance(r, dict):
        raise ValueError(f"a JSON {type(r).__name__}, not an object")
    for k, kind in (("sample", int), ("manoeuvre", str), ("controller", str)):
        if not isinstance(r.get(k), kind) or isinstance(r.get(k), bool):
            raise ValueError(f"no {kind.__name__} {k}")
    missing = [m for m in RUN_METRICS if not isinstance(r.get(m), (int, float))]
    if missing:
        raise ValueError(f"no number {missing[0]}")
    return r


def read_journal(out: Path, repair: bool = False) -> list[dict]:
    """The finished rows in the journal, each cell once. A torn last line (a write cut
    short by a kill) is dropped, and so is a cell's second line (two runs of one cell:
    the first counts); with ``repair`` the file is rewritten without them. Any other
    line that is not a row is a ValueError naming the file and the line."""
    path = Path(out) / JOURNAL
    if not path.exists():
        return []
    rows, good, seen = [], [], set()
    with open(path, encoding="utf-8") as fh:
        lines = fh.readlines()
    for n, line in enumerate(lines):
        try:
            if not line.endswith("\n"):
                raise ValueError("torn line")
            r = _entry(line)
        except (ValueError, RecursionError) as e:
            if n != len(lines) - 1 or line.endswith("\n"):
                raise ValueError(f"{path}: line {n + 1} is not a journal entry "
                                 f"({str(e).splitlines()[0][:60]}); the folder holds "
                                 f"something else than a campaign") from None
            continue
        if _key(r) in seen:
            continue
        seen.add(_key(r))
        rows.append(r)
        good.append(line)
    if repair and len(good) != len(lines):
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.writelines(good)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    return rows


class _Journal:
    def __init__(self, out: Path):
        self.fh = open(Path(out) / JOURNAL, "a", encoding="utf-8")

    def append(self, rows):
        for r in rows:
            self.fh.write(json.dumps(r, allow_nan=True) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self):
        self.fh.close()


# ---------------------------------------------------------------------- executors


def dask_executor(address: str):
    """A ``concurrent.futures`` executor on the Dask cluster at ``address``
    (``tcp://HOST:PORT``) and the client behind it (close it when done)."""
    try:
        from distributed import Client
    except ImportError:
        raise ImportError("a Dask scheduler needs dask and distributed: "
                          "pip install 'cranectl[campaign]'") from None
    try:
        client = Client(address, timeout="10s")
    except OSError as e:
        raise ValueError(f"cannot reach the Dask scheduler at {address!r}: {e}") from None
    return client.get_executor(pure=False), client


def local_executor(workers: int | None = None):
    """A process pool whose workers die with this process."""
    from concurrent.futures import ProcessPoolExecutor

    from .._pool import _context, _worker_init

    workers = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(max_workers=workers, mp_context=_context(),
                               initializer=_worker_init, initargs=(os.getpid(),))


# ---------------------------------------------------------------------- the campaign


def prepare(cfg: CampaignConfig, out) -> tuple[Path, list[dict]]:
    """Create or reopen the output folder for ``cfg``; return it and the finished rows.
    A folder holding another campaign is refused (one line, naming what differs)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output folder {str(out)!r} is a file")
    out.mkdir(parents=True, exist_ok=True)
    return out, _prepare_locked(cfg, out)


def _prepare_locked(cfg: CampaignConfig, out: Path) -> list[dict]:
    cpath = out / CONFIG
    if cpath.exists():
        try:
            old = json.loads(cpath.read_text())
        except (ValueError, RecursionError):
            raise ValueError(f"{cpath} is not a campaign configuration") from None
        if not isinstance(old, dict):
            raise ValueError(f"{cpath} is not a campaign configuration (a JSON "
                             f"{type(old).__name__}, not an object)")
        new = cfg.to_json()
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        if diff:
            k = diff[0]
            raise ValueError(f"output folder {str(out)!r} holds another campaign ({k}: "
                             f"{old.get(k)!r} there, {new.get(k)!r} asked); choose another --out")
    else:
        if (out / JOURNAL).exists() or any(p.name != LOCK for p in out.iterdir()):
            raise ValueError(f"output folder {str(out)!r} is not empty and holds no campaign; "
                             "choose another --out")
        from .._io import atomic_write

        atomic_write(cpath, lambda fh: json.dump(cfg.to_json(), fh, indent=2))
    rows = read_journal(out, repair=True)
    wanted = set(cfg.cells())
    for r in rows:
        if _key(r) not in wanted:
            raise ValueError(f"journal in {str(out)!r} holds a cell {_key(r)} outside the campaign")
    return rows


def run_campaign(cfg: CampaignConfig, out, *, executor=None, workers: int | None = None,
                 chunk: int | None = None, progress: bool = True, fmt: str = "auto",
                 plots: bool = True, stop_after: int | None = None) -> dict:
    """Run (or resume) the campaign into ``out``; return a dict with the number of cells
    run now, the number found done, the wall time and, when complete, the paths
    written. ``executor`` is any concurrent.futures-style executor (not shut down
    here); by default a local process pool of ``workers``. ``stop_after`` stops after
    that many chunks have been submitted and finished (an orderly interruption)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output folder {str(out)!r} is a file")
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    new_lock = not (out / LOCK).exists()
    lock = _lock(out)
    try:
        try:
            done_rows = _prepare_locked(cfg, out)
        except BaseException:  # refused (another campaign, a corrupt journal): leave nothing
            if new_lock:
                (out / LOCK).unlink(missing_ok=True)
            if made and not any(out.iterdir()):
                out.rmdir()
            raise
        return _run_locked(cfg, out, done_rows, executor, workers, chunk, progress, fmt, plots,
                           stop_after)
    finally:
        _unlock(lock)


def _run_locked(cfg, out, done_rows, executor, workers, chunk, progress, fmt, plots,
                stop_after):
    done = {_key(r) for r in done_rows}
    todo = [k for k in cfg.cells() if k not in done]
    t_start = time.perf_counter()
    own = executor is None
    n_workers = workers or os.cpu_count() or 1
    if chunk is None:
        chunk = max(1, min(8, math.ceil(len(todo) / (n_workers * 8)))) if todo else 1
    chunks = [todo[a:a + chunk] for a in range(0, len(todo), chunk)]
    n_run = 0
    from tqdm.auto import tqdm

    total = len(cfg.cells())
    bar = tqdm(total=total, initial=len(done), desc="campaign", unit="run",
               disable=not progress, file=sys.stderr)
    journal = _Journal(out)
    try:
        if chunks:
            if own:
                executor = local_executor(n_workers) if n_workers > 1 else _InProcess()
            window = max(2, 2 * n_workers)
            pending = {}
            nxt = 0
            finished_chunks = 0
            try:
                while nxt < len(chunks) or pending:
                    while nxt < len(chunks) and len(pending) < window and (
                            stop_after is None or nxt < stop_after):
                        pending[executor.submit(run_cells, cfg, chunks[nxt])] = nxt
                        nxt += 1
                    if not pending:
                        break
                    ready, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                    for f in ready:
                        pending.pop(f)
                        rows = f.result()
                        journal.append(rows)
                        n_run += len(rows)
                        bar.update(len(rows))
                        finished_chunks += 1
            except BaseException:
                for f in pending:
                    f.cancel()
                raise
            finally:
                if own:
                    executor.shutdown(wait=True, cancel_futures=True)
    finally:
        journal.close()
        bar.close()
    info = {"run_now": n_run, "found_done": len(done), "total": total,
            "wall_s": time.perf_counter() - t_start, "complete": len(done) + n_run == total}
    if info["complete"]:
        from .report import write_outputs

        info["paths"] = write_outputs(cfg, out, results(out), fmt=fmt, plots=plots)
    return info


class _InProcess:
    """The executor interface, in this process (one worker: no pickling, easy to debug)."""

    def submit(self, fn, *args):
        from concurrent.futures import Future

        f = Future()
        try:
            f.set_result(fn(*args))
        except BaseException as e:  # noqa: BLE001 (handed to the caller through the future)
            f.set_exception(e)
        return f

    def shutdown(self, wait=True, cancel_futures=False):
        pass


def results(out) -> list[dict]:
    """The finished rows of the campaign in ``out``, in cell order."""
    out = Path(out)
    cfg = CampaignConfig.from_json(json.loads((out / CONFIG).read_text()))
    order = {k: n for n, k in enumerate(cfg.cells())}
    rows = read_journal(out)
    return sorted(rows, key=lambda r: order[_key(r)])


def load_config(out) -> CampaignConfig:
    return CampaignConfig.from_json(json.loads((Path(out) / CONFIG).read_text()))


__all__ = ["CampaignConfig", "dask_executor", "load_config", "local_executor", "read_journal",
           "results", "run_campaign", "run_cell", "run_cells"]

