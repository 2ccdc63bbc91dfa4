"""Speed of the compiled closed loop, each case against a baseline measured in the same run.

    python benchmarks/bench_loop.py            # the full table (a few minutes on 2 cores)
    python benchmarks/bench_loop.py --quick    # shorter baselines and a smaller batch

Items (the 100 s chapter run: Ts = 10 ms, h = 1 ms, the chapter's circle, R_d = 0.6 m):

1. PD + FCMAC (4.2) + anti-swing: compiled loop, against the per-sample Python loop
   (``simulate(engine="python")``, the same law kernels called from Python every
   sample) and against ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8) integrating each
   sample's zero-order-hold interval of the same closed loop.
2. The same for PD + FCMAC (4.1) + anti-swing, PID + anti-swing, LQR + integral and
   PD + Albus CMAC + anti-swing (the Albus CMAC has no compiled form: per-sample loop).
3. One FCMAC control step (three subsystems of 20 rules: forward pass, Theorem 4.2
   update, PD law): from Python (the controller object's call), per sample inside
   compiled code, and the per-network Python path (``FCMAC.__call__`` + ``learn``).
4. A batch of runs of item 1 with randomised payload mass (0.8-1.6 kg), line length
   (0.4-0.9 m) and friction (x0.5-1.5)
   over all cores (``run_batch``), against the per-sample loop (a few runs, scaled).
5. Cold start (a fresh process: import, build, first 100 s run) with an empty Numba
   cache and with the warm cache (Python's bytecode cache on in both, as installed).
6. Peak memory (resident set) of a process doing item 1 and of the batch of item 4.

Times are medians of repeats (``--repeat``); compile time is excluded from items 1-3
(a warm-up call each). Baselines measured on shorter runs are scaled per simulated
second and marked so. The machine's load (``os.getloadavg``) is printed before and
after: on a shared machine every time is an upper bound of the idle machine's.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
sys.path.insert(0, str(SRC))

from _timing import median_time  # noqa: E402  (benchmarks/_timing.py, beside this script)


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def build(name, model, seed=0):
    from cranectl.control import registry

    return registry.build(name, ts=0.01, u_max=model.params.limits.u_max, model=model, R_d=0.6,
                          seed=seed)


def ivp_closed_loop(model, ctrl, ref, duration, ts=0.01, rtol=1e-8):
    """The same closed loop with each ZOH interval integrated by solve_ivp (RK45)."""
    from scipy.integrate import solve_ivp

    from cranectl.sim import hanging_state

    ctrl.reset()
    x = hanging_state(ref(0.0).q)
    u_max = np.asarray(model.params.limits.u_max)
    for k in range(round(duration / ts)):
        t = k * ts
        u = np.clip(ctrl(t, x, ref(t)), -u_max, u_max)
        sol = solve_ivp(lambda _t, y, u=u: model.derivative(_t, y, u), (t, t + ts), x, method="RK45",
                        rtol=rtol, atol=1e-10)
        x = sol.y[:, -1]
    return x


# ------------------------------------------------------------------ batch (picklable)


def batch_metrics(res):
    return {"ok": float(res.ok), "rms_x": float(np.sqrt(np.mean((res["x_w"] - res["x_w_ref"]) ** 2)))}


def batch_specs(n, engine="auto", seed=0):
    from cranectl.plant import CHAPTER
    from cranectl.sim.batch import RunSpec

    rng = np.random.default_rng(seed)
    specs = []
    for i in range(n):
        f = CHAPTER.friction
        s = rng.uniform(0.5, 1.5)
        fr = type(f)(f.fc_x * s, f.fv_x * s, f.fc_y * s, f.fv_y * s, f.fc_R * s, f.fv_R * s, f.v_eps)
        # payloads above about 1.65 kg lose the line with the registry's default gains
        # (the lift axis' PD is soft, K_p = 1 N/m): the batch stays inside that range
        params = CHAPTER.replace(M_c=float(rng.uniform(0.8, 1.6)), friction=fr)
        specs.append(RunSpec("pd+fcmac+antiswing", params=params, R_d=float(rng.uniform(0.4, 0.9)),
                             seed=i, engine=engine))
    return specs


# ------------------------------------------------------------------ subprocess items

# A child's own peak resident set [kB]: VmHWM where Linux has it. (ru_maxrss is no use
# here: across fork + exec Linux carries the parent's peak into the child's ru_maxrss,
# so every child of this benchmark reported at least the benchmark's own size.)
PEAK = textwrap.dedent("""
    import resource
    def peak_kb():
        try:
            for line in open("/proc/self/status"):
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
        except OSError:
            pass
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
""")

COLD = PEAK + textwrap.dedent("""
    import time, sys
    t0 = time.perf_counter()
    sys.path.insert(0, {src!r})
    from cranectl.control import registry
    from cranectl.plant import CraneModel
    from cranectl.reference import Circle
    from cranectl.sim import simulate
    m = CraneModel("chapter")
    rss0 = peak_kb()
    c = registry.build("pd+fcmac+antiswing", ts=0.01, u_max=m.params.limits.u_max)
    r = simulate(m, c, Circle(R_d=0.6), 100.0)
    assert r.ok and r.meta["engine"] == "compiled", (r.status, r.meta["engine"])
    print(time.perf_counter() - t0, rss0, peak_kb(), time.time())
""")

BATCH_MEM = PEAK + textwrap.dedent("""
    import sys
    sys.path.insert(0, {src!r}); sys.path.insert(0, {bench!r})
    import bench_loop
    from cranectl.sim.batch import run_batch
    rss0 = peak_kb()
    rows = run_batch(bench_loop.batch_specs({n}), progress=False, metrics=bench_loop.batch_metrics)
    assert len(rows) == {n}
    print(rss0, peak_kb(), resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
""")


def run_py(code, env=None):
    """(wall time of the whole process, its output words, ``time.time()`` at its start)."""
    t, w = time.perf_counter(), time.time()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)
    return time.perf_counter() - t, out.stdout.split(), w


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter baselines, a 100-run batch")
    ap.add_argument("--repeat", type=int, default=None, help="repeats per case (default 5, quick 3)")
    ap.add_argument("--batch", type=int, default=None, help="batch size (default 1000, quick 100)")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-start item")
    a = ap.parse_args(argv)
    repeat = a.repeat or (3 if a.quick else 5)
    n_batch = a.batch or (100 if a.quick else 1000)
    py_dur = 20.0 if a.quick else 100.0  # per-sample Python loop baseline duration
    ivp_dur = 2.0 if a.quick else 10.0  # solve_ivp baseline duration

    from cranectl._compile import njit
    from cranectl.control import _kernels as K
    from cranectl.plant import COMPILED, CraneModel
    from cranectl.reference import Circle
    from cranectl.sim import simulate
    from cranectl.sim.batch import run_batch

    if not COMPILED:
        raise SystemExit("Numba is not active (CRANECTL_NO_NUMBA set or numba missing)")
    print(f"machine: {cpu_name()}, {os.cpu_count()} logical cores, {platform.platform()}; "
          f"python {platform.python_version()}")
    print(f"start: {load()}")
    model = CraneModel("chapter")
    ref = Circle(R_d=0.6)
    D = 100.0
    rows = []  # (item, case, time [s] per 100 s simulated or per unit, x real time, ratio text)

    def row(item, case, t, base=None, rt=True, note=""):
        ratio = "" if base is None else f"{base / t:.1f}x faster" if base >= t else \
            f"{t / base:.1f}x slower"
        rows.append((item, case, t, (D / t) if rt else None, ratio, note))

    # the plant alone: 100 s of RK4 steps (h = 1 ms, 10 per 10 ms sample, forces held) in
    # a compiled loop, the value form the closed loop runs against the array form
    from cranectl.plant import _kernels as PK

    @njit(cache=False)
    def plant_alone(rk4, x0, p, fr, n_samples):
        x = x0.copy()
        u = np.array([1.0, 0.5, -9.0])
        fp = np.zeros(3)
        Kw, Mw, Jw = np.empty((7, 10)), np.empty((5, 5)), np.empty((3, 5))
        for _ in range(n_samples):
            rk4(x, u, fp, p, fr, 0.001, 10, x, Kw, Mw, Jw)
        return x

    x0 = np.zeros(10)
    x0[4] = 0.6
    times = {}
    for rk4 in (PK.rk4_ws, PK.rk4_arrays_ws):
        plant_alone(rk4, x0, model._p, model._fr, 2)
        times[rk4] = median_time(lambda rk4=rk4: plant_alone(rk4, x0, model._p, model._fr,
                                                             10000), repeat)
    row("1", "plant alone: 100 000 RK4 steps (value form) in a compiled loop",
        times[PK.rk4_ws], times[PK.rk4_arrays_ws])
    row("", "  the same, array form (rk4_arrays_ws)", times[PK.rk4_arrays_ws],
        times[PK.rk4_arrays_ws])

    # items 1 and 2: single runs
    cases = [("1", "pd+fcmac+antiswing", "PD + FCMAC (4.2) + anti-swing"),
             ("2", "pd+fcmac41+antiswing", "PD + FCMAC (4.1) + anti-swing"),
             ("2", "pid+antiswing", "PID + anti-swing"),
             ("2", "lqr+i", "LQR + integral"),
             ("2", "pd+albus+antiswing", "PD + Albus CMAC + anti-swing")]
    for item, name, label in cases:
        c = build(name, model)
        t_py = median_time(lambda c=c: simulate(model, c, ref, py_dur, engine="python"),
                           1 if a.quick else max(1, repeat // 2),
                           warm=lambda c=c: simulate(model, c, ref, 0.5, engine="python")) * D / py_dur
        scaled = "" if py_dur == D else f" (measured {py_dur:g} s, scaled)"
        t_ivp = median_time(lambda name=name: ivp_closed_loop(model, build(name, model), ref, ivp_dur), 1,
                            warm=False) * D / ivp_dur
        from cranectl.sim.loop import compiled_engine_for

        if compiled_engine_for(model, c) is not None:
            t_c = median_time(lambda c=c: simulate(model, c, ref, D), repeat)
            row(item, f"{label}: compiled loop", t_c, t_py)
            row("", f"  per-sample Python loop{scaled}", t_py, t_py)
        else:
            row(item, f"{label}: per-sample Python loop (no compiled form){scaled}", t_py, t_py)
            t_c = t_py
        row("", f"  solve_ivp RK45 rtol 1e-8 per sample (measured {ivp_dur:g} s, scaled)", t_ivp,
            t_c)

    # item 3: one FCMAC control step
    c = build("pd+fcmac", model)
    rng = np.random.default_rng(1)
    xs = np.zeros((2000, 10))
    xs[:, :2] = rng.uniform(-0.5, 0.5, (2000, 2))
    xs[:, 2:4] = rng.uniform(-0.05, 0.05, (2000, 2))
    xs[:, 4] = 0.6
    xs[:, 5:] = rng.normal(0, 0.05, (2000, 5))
    rs = [ref(k * 0.01) for k in range(2000)]
    c(0.0, xs[0], rs[0])
    ns = []
    for x, r in zip(xs, rs):
        t = time.perf_counter_ns()
        c(0.0, x, r)
        ns.append(time.perf_counter_ns() - t)
    py_med, py_p99 = np.median(ns) * 1e-9, np.percentile(ns, 99) * 1e-9
    ns_log = []  # the call and reading its log (the dict is made when read)
    for x, r in zip(xs, rs):
        t = time.perf_counter_ns()
        c(0.0, x, r)
        c.log  # noqa: B018
        ns_log.append(time.perf_counter_ns() - t)
    log_med = np.median(ns_log) * 1e-9
    calls = []  # the registry's composed controllers, called as the real-time loop calls them
    for name in ("pd+fcmac+antiswing", "pid+antiswing"):
        cc = build(name, model)
        cc(0.0, xs[0], rs[0])
        ns_c = []
        for x, r in zip(xs, rs):
            t = time.perf_counter_ns()
            cc(0.0, x, r)
            ns_c.append(time.perf_counter_ns() - t)
        calls.append((name, np.median(ns_c) * 1e-9, np.percentile(ns_c, 99) * 1e-9))
    # per-network path: FCMAC objects, forward + learn each
    from cranectl.control.pd_fcmac import subsystem_inputs

    nets = c.nets
    ns2 = []
    for x, r in zip(xs, rs):
        e = x[[0, 1, 4]] - r.q[[0, 1, 4]]
        ins = subsystem_inputs(x, e)
        t = time.perf_counter_ns()
        for net, s in zip(nets, ins):
            net(s)
            net.learn(s, e[:1], 0.01)
        ns2.append(time.perf_counter_ns() - t)
    net_med = np.median(ns2) * 1e-9
    # inside compiled code: the law kernel in a compiled loop over the same samples
    @njit(cache=False)
    def many(L, sel, p, s, s2, xs, q, qd, u, log, phis, w, n):
        for k in range(n):
            K.pdfcmac_law(L, sel, p, s, s2, xs[k % xs.shape[0]], q[k % q.shape[0]], qd[k % q.shape[0]],
                          True, False, u, log, phis, w)
            s[:] = s2
        return u[0]

    L, sel, p = c._fused
    s = c.kernel_state()
    args = (L, sel, p, s, np.empty_like(s), xs, np.array([r.q for r in rs]),
            np.array([r.qd for r in rs]), np.empty(3), np.empty(15), np.empty(60),
            np.empty(K.FCMAC_WORK))
    many(*args, 10)
    t_in = median_time(lambda: many(*args, 20000), repeat, warm=False) / 20000
    rows.append(("3", "FCMAC step (3 x 20 rules, law 4.2 + PD): from Python, median", py_med, None,
                 f"p99 {py_p99 * 1e6:.1f} us", "us"))
    rows.append(("", "  from Python, the call and reading its log (median)", log_med, None,
                 f"{log_med / py_med:.2f}x the call alone", "us"))
    rows.append(("", "  inside compiled code, per sample", t_in, None,
                 f"{py_med / t_in:.1f}x below the Python call", "us"))
    rows.append(("", "  per-network FCMAC objects, forward + learn x 3 (median)", net_med, None,
                 f"{net_med / py_med:.1f}x the fused call", "us"))
    for name, med, p99 in calls:
        rows.append(("", f"  the whole {name} controller from Python, median", med, None,
                     f"p99 {p99 * 1e6:.1f} us", "us"))

    # item 4: batch
    specs = batch_specs(n_batch)
    t0 = time.perf_counter()
    out = run_batch(specs, progress=False, metrics=batch_metrics)
    t_batch = time.perf_counter() - t0
    n_ok = sum(r["ok"] for r in out)
    nb = 2 if a.quick else 4
    t0 = time.perf_counter()
    run_batch(batch_specs(nb, engine="python"), workers=1, progress=False, metrics=batch_metrics)
    t_py_batch = (time.perf_counter() - t0) / nb * n_batch / (os.cpu_count() or 1)
    rows.append(("4", f"batch of {n_batch} randomised chapter runs, {os.cpu_count()} workers "
                 f"({n_ok} ok)", t_batch, None, f"{n_batch / t_batch:.1f} runs/s", "s"))
    rows.append(("", f"  per-sample loop ({nb} runs on one core, scaled to {n_batch} on "
                 f"{os.cpu_count()})", t_py_batch, None, f"{t_py_batch / t_batch:.1f}x the batch",
                 "s"))

    # items 5 and 6: fresh processes
    code = COLD.format(src=str(SRC))
    if not a.no_cold:
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            # as installed: Python's bytecode cache on (a pip install compiles it; with
            # PYTHONDONTWRITEBYTECODE every process compiles the package's sources again,
            # ~0.1 s), so the second process starts with both caches warm
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            t_cold, out, w = run_py(code, env)
            r_cold = float(out[3]) - w  # the first result's time stamp - the start
            t_warm, (_, rss0, rss1, stamp), w = run_py(code, env)
            r_warm = float(stamp) - w
        rows.append(("5", "cold start: import + first 100 s run, empty Numba cache", t_cold, None,
                     f"first result after {r_cold:.2f} s", "s"))
        rows.append(("", "  the same, warm cache (second process)", t_warm, None,
                     f"first result after {r_warm:.2f} s; {t_cold / t_warm:.1f}x faster than "
                     "cold", "s"))
    else:
        _, (_, rss0, rss1, _), _ = run_py(code)
    rows.append(("6", "peak RSS, one 100 s chapter run (after import)", float(rss1) / 1024, None,
                 f"import alone {float(rss0) / 1024:.0f} MB", "MB"))
    nm = min(n_batch, 200)
    _, (_, b1, bc), _ = run_py(BATCH_MEM.format(src=str(SRC), bench=str(Path(__file__).parent),
                                              n=nm))
    rows.append(("", f"peak RSS, batch of {nm} (parent / largest worker)", float(b1) / 1024, None,
                 f"worker {float(bc) / 1024:.0f} MB", "MB"))

    print(f"end: {load()}")
    w = max(len(r[1]) for r in rows)
    print(f"\n{'item':4s} {'case':{w}s} {'value':>12s} {'x real time':>11s}  vs baseline")
    for item, case, t, rt, ratio, unit in rows:
        if unit == "us":
            val = f"{t * 1e6:9.2f} us"
        elif unit == "s":
            val = f"{t:10.2f} s"
        elif unit == "MB":
            val = f"{t:9.0f} MB"
        else:
            val = f"{t * 1e3:9.1f} ms"
        rts = f"{rt:11.0f}" if rt else " " * 11
        print(f"{item:4s} {case:{w}s} {val:>12s} {rts}  {ratio}")


if __name__ == "__main__":
    main()
