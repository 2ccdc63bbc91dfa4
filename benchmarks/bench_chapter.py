"""Wall time of the whole chapter job (``cranectl chapter``), over the cores against one
process, each measured here in a fresh process.

    python benchmarks/bench_chapter.py              # one process, then 2 workers (~1 min)
    python benchmarks/bench_chapter.py --repeat 3   # the median of three of each
    python benchmarks/bench_chapter.py --cold       # also 2 workers with an empty Numba cache

Rows: the job with ``--workers 1`` (every simulation, figure and file in one process:
the baseline) and with the default 2 workers (the simulations in one pool, the figures,
the animation and the runs' archives drawn by forked workers), each the job
``cranectl chapter --out DIR`` runs (all three readings, the baselines, the structure
comparison, the animation). Columns: wall time of the process (what ``time`` reports),
CPU time of the process and its workers (user + system), and the job's phases as
``run_job`` measures them (simulations, judging, report). ``--cold`` adds a run with an
empty Numba cache (``NUMBA_CACHE_DIR`` a new folder): the first run after install.

The machine's load (``os.getloadavg``) is printed before and after each run: on a shared
machine every time is an upper bound of the idle machine's.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = """
import json, sys, time
t0 = time.perf_counter()
from dataclasses import replace
from pathlib import Path
from cranectl.experiments import chapter
t_import = time.perf_counter() - t0
setup = replace(chapter.ChapterSetup(), workers=int(sys.argv[2]))
s = chapter.run_job(setup, Path(sys.argv[1]))
print(json.dumps({"import": t_import, **s["phases_s"], "job": s["wall_time_s"]}))
"""


def _load() -> str:
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


def run_once(workers: int, env: dict) -> dict:
    with tempfile.TemporaryDirectory() as d:
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", CHILD, str(Path(d) / "chapter"), str(workers)],
                           capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"the job failed:\n{p.stderr}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["wall"] = wall
    out["cpu"] = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=1, help="runs of each row (median)")
    ap.add_argument("--workers", type=int, default=2, help="workers of the pooled row")
    ap.add_argument("--cold", action="store_true", help="add a run with an empty Numba cache")
    a = ap.parse_args(argv)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join(p for p in (src, os.environ.get("PYTHONPATH")) if p))
    print(f"# {platform.node()}: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}")
    print("# warming the Numba cache (one job, not measured)", flush=True)
    run_once(a.workers, env)
    cases = [("one process (--workers 1), baseline", 1, env),
             (f"{a.workers} workers (the default)", a.workers, env)]
    if a.cold:
        cold = tempfile.mkdtemp(prefix="numba-cold-")
        cases.append((f"{a.workers} workers, empty Numba cache (cold)", a.workers,
                      dict(env, NUMBA_CACHE_DIR=cold)))
    rows = []
    for name, w, e in cases:
        runs = []
        for _ in range(a.repeat if "cold" not in name else 1):
            before = _load()
            runs.append(run_once(w, e))
            print(f"  {name}: {runs[-1]['wall']:.2f} s wall, load {before} -> {_load()}",
                  flush=True)
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        rows.append((name, med))
    base = rows[0][1]["wall"]
    print()
    print(f"{'job':48s} {'wall [s]':>9s} {'x base':>7s} {'CPU [s]':>8s} {'import':>7s} "
          f"{'simul.':>7s} {'judging':>8s} {'report':>7s}")
    for name, m in rows:
        print(f"{name:48s} {m['wall']:9.2f} {base / m['wall']:6.2f}x {m['cpu']:8.2f} "
              f"{m['import']:7.2f} {m['simulations']:7.2f} {m['judging']:8.2f} {m['report']:7.2f}")
    print(f"\n# load after: {_load()}; times are medians of {a.repeat} (the cold run: one)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
