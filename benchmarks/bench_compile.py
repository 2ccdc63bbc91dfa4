"""What the first simulate run of a controller costs in compiling, from an empty cache.

    python benchmarks/bench_compile.py [--cases pd+fcmac+antiswing,pid+antiswing]
                                       [--functions]

Each case runs in a fresh process whose Numba cache is an empty temporary folder: it
imports cranectl, builds the controller on the chapter's crane and simulates 0.2 s of
the circle through the compiled loop. The table gives that process's CPU time (user +
system) and wall time, then the same once more with the cache it has just written (the
warm cost: imports and loading). Their difference is the compiling. ``--functions``
adds, per case, the functions Numba compiled and the CPU each took (Numba's compile
events; a function's time includes the functions it compiled on the way).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CASES = ("pd", "pid+antiswing", "pd+fcmac+antiswing", "chapter-tuned")

_CHILD = r"""
import json, os, sys, time
t0 = time.process_time(); w0 = time.perf_counter()
events = []
if sys.argv[2] == "1":
    from numba.core import event
    class Rec(event.Listener):
        def on_start(self, ev):
            self.t = getattr(self, "t", {}); self.t[id(ev.data)] = time.process_time()
        def on_end(self, ev):
            d = ev.data.get("dispatcher")
            name = getattr(d, "__qualname__", None) or getattr(getattr(d, "py_func", None), "__qualname__", "?")
            events.append((name, time.process_time() - self.t.pop(id(ev.data), time.process_time())))
    event.register("numba:compile", Rec())
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle
from cranectl.sim import simulate
p = preset("chapter")
try:
    from cranectl.control.builder import controller_for
except ImportError:  # a version before the one builder, for a before-and-after table
    from cranectl.control import registry
    from cranectl.control.config import build_controller, packaged_config
    def controller_for(name, p, ts, warn):
        if name in registry.REGISTRY:
            return registry.build(name, ts=ts, u_max=p.limits.u_max, model=CraneModel(p), R_d=0.6)
        return build_controller(packaged_config(name), ts=ts, warn=warn)
c = controller_for(sys.argv[1], p, 0.01, warn=False)
r = simulate(CraneModel(p), c, Circle(R_d=0.6), 0.2)
assert r.meta["engine"] == "compiled", r.meta["engine"]
print(json.dumps({"cpu": time.process_time() - t0, "wall": time.perf_counter() - w0,
                  "events": sorted(events, key=lambda e: -e[1])}))
"""


def run(case: str, cache: str, functions: bool) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, "-c", _CHILD, case, "1" if functions else "0"],
                       env=env, capture_output=True, text=True, timeout=900)
    if p.returncode != 0:
        raise SystemExit(f"{case}: {p.stderr.strip().splitlines()[-1]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES),
                    help="comma-separated registry names or packaged configs")
    ap.add_argument("--functions", action="store_true",
                    help="list the functions compiled and the CPU of each")
    a = ap.parse_args(argv)
    rows = []
    for case in a.cases.split(","):
        with tempfile.TemporaryDirectory(prefix="cranectl-bench-compile-") as d:
            cold = run(case, d, a.functions)
            warm = run(case, d, False)
        rows.append((case, cold, warm))
        if a.functions:
            print(f"{case}: functions compiled (CPU s, nested ones included)")
            for name, t in cold["events"][:15]:
                print(f"    {t:7.2f}  {name}")
    print(f"\n{'case':24s} {'cold CPU':>9s} {'cold wall':>10s} {'warm CPU':>9s} "
          f"{'compiling CPU':>14s}")
    for case, cold, warm in rows:
        print(f"{case:24s} {cold['cpu']:8.1f}s {cold['wall']:9.1f}s {warm['cpu']:8.1f}s "
              f"{cold['cpu'] - warm['cpu']:13.1f}s")
    print(f"\n(load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"python {sys.version.split()[0]}, {Path(sys.executable).name})")


if __name__ == "__main__":
    main()
