"""Real-time timing of the loop, fault-to-safe-state latency, and the chapter's experiment
in real time against the rig process versus the offline simulation of the same setup.

    python benchmarks/bench_realtime.py            # 60 s timing runs (about 7 minutes)
    python benchmarks/bench_realtime.py --quick    # 10 s runs, fewer injections (~1.5 min)
    python benchmarks/bench_realtime.py --fifo --cpu 1 --json timing.json  # SCHED_FIFO, pinned

Cases:

1. the clock alone (sleep then spin to absolute deadlines, no work) at 100 Hz and 1 kHz:
   the floor every other row sits on;
2. 100 Hz against the rig process (``cranectl rig serve``, Modbus TCP on loopback), the
   chapter's controller (PD + FCMAC (4.2) + anti-swing, lambda gains) on the circle,
   files written as in ``cranectl run``; once as the machine is, once with the other core
   loaded by a busy process started here;
3. 1 kHz against the simulated crane in this process (PID + anti-swing: the FCMAC's
   ~0.3 ms per call leaves too little of a 1 ms period on this machine);
4. fault-to-safe-state latency in control periods, measured on the rig's own clock (from
   the sample that carried the fault to the write that commanded the safe state) for
   NaN and spike injections, a long sensor dropout (detected after ``max_stale`` = 3
   missing samples by design) and, in the loop's clock, the API emergency stop;
5. the chapter's experiment (one lap of the circle, ramp-out and hold; ``--quick``: a
   quarter lap) in real time against the rig process, against ``simulate()`` as the
   chapter runs it (true state) and as the rig measures (encoder quantisation, velocities
   estimated): RMS tracking error per axis and the ratio real time / offline.

Every row records ``os.getloadavg()`` before and after it: the machine may be shared, and
the numbers are only as good as the machine was quiet. Targets (issue text): 100 Hz zero
misses and p99 lateness <= 1 ms on an idle machine; 1 kHz p99 <= 200 us; safe state within
2 periods; real-time RMS error within 20 % of offline.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SRC = str(Path(__file__).resolve().parents[1] / "src")
if SRC not in sys.path:
    sys.path.insert(0, SRC)

from cranectl.control import (  # noqa: E402
    PID,
    AntiSwingPID,
    Composite,
    VelocityEstimator,
    WithVelocityEstimate,  # noqa: E402
)
from cranectl.experiments.runs import RunSpec, build_controller  # noqa: E402
from cranectl.experiments.setup import ChapterSetup, gains  # noqa: E402
from cranectl.metrics import summary  # noqa: E402
from cranectl.plant import CraneModel, preset  # noqa: E402
from cranectl.realtime import (  # noqa: E402
    Quantise,
    RealTimeLoop,
    RigWrapper,
    SimRig,
    request_realtime,
)
from cranectl.realtime.loop import restore_scheduling, scheduling_snapshot  # noqa: E402
from cranectl.reference import Circle  # noqa: E402
from cranectl.sim import Quantizer, hanging_state, simulate  # noqa: E402

P = preset("chapter")
TS = 0.01


def load() -> str:
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


# ---- processes ------------------------------------------------------------------------
SERVER_FIFO = False  # --fifo: the rig process asks for SCHED_FIFO too (one below the loop)


def _server_fifo():
    try:  # SCHED_FIFO one below the loop, on any CPU (not the loop's pinning)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(49))
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    except (AttributeError, OSError):
        pass  # the loop's own request reports what the OS permits


def start_server(*args) -> tuple[subprocess.Popen, int]:
    env = {**os.environ, "PYTHONPATH": SRC}
    p = subprocess.Popen([sys.executable, "-m", "cranectl", "rig", "serve", "--port", "0",
                          *args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                         env=env, preexec_fn=_server_fifo if SERVER_FIFO else None)
    line = p.stdout.readline()
    m = re.search(r"on 127\.0\.0\.1:(\d+) \(Modbus TCP", line)
    if not m:
        stop(p)
        raise SystemExit(f"the rig server did not start: {line!r}")
    return p, int(m.group(1))


def stop(p: subprocess.Popen) -> None:
    from cranectl.realtime.server import stop_server_process

    stop_server_process(p)


class Burner:
    """A busy process (pure-Python spin) for the duration of a ``with`` block, always
    with normal scheduling (never inheriting a real-time policy), on any CPU but
    ``avoid`` (the loop's, when it is pinned: the *other* core is loaded)."""

    def __init__(self, avoid=None):
        self.avoid = avoid

    def _normal(self):
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            cpus = set(range(os.cpu_count() or 1)) - {self.avoid}
            os.sched_setaffinity(0, cpus or {0})
        except (AttributeError, OSError):
            pass

    def __enter__(self):
        self.p = subprocess.Popen([sys.executable, "-c", "while True: pass"],
                                  preexec_fn=self._normal)
        time.sleep(0.5)
        return self

    def __exit__(self, *exc):
        self.p.kill()
        self.p.wait(5)


def modbus_rig(port, ts=TS):
    from cranectl.realtime.client import ModbusRig

    return ModbusRig("127.0.0.1", port, preset=P.name, ts=ts)


# ---- controllers ------------------------------------------------------------------------
SETUP_GAINS = ChapterSetup()


def chapter_controller(setup: ChapterSetup):
    """The chapter's main run: PD + FCMAC (Theorem 4.2) + anti-swing, lambda reading."""
    return build_controller(RunSpec("fcmac42+as", "PD + FCMAC (4.2) + AS", "pd+fcmac+antiswing",
                                    reading="lambda"), setup, P)


def pid_as(ts):
    g = gains("lambda", SETUP_GAINS)
    return Composite(PID(ts=ts, u_max=P.limits.u_max, kp=g["kp"], kd=g["kd"], ki=g["ki"]),
                     AntiSwingPID(ts=ts))


# ---- 1. the clock alone -------------------------------------------------------------------
def bare_clock(ts, duration, spin=None) -> dict:
    """Lateness of sleep-then-spin to absolute deadlines with no work in the period."""
    spin = min(1e-3, 0.25 * ts) if spin is None else spin
    n = int(round(duration / ts))
    lat = np.empty(n)
    clock = time.perf_counter
    t0 = clock() + 2 * ts
    misses = 0
    for k in range(n):
        dl = t0 + k * ts
        now = clock()
        if dl - now > spin:
            time.sleep(dl - now - spin)
        while clock() < dl:
            pass
        lat[k] = clock() - dl
        misses += lat[k] > ts
    return {"cycles": n, "misses": int(misses), "lateness": _pct(lat)}


def _pct(v) -> dict:
    v = np.asarray(v)
    v = v[np.isfinite(v)]
    return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)),
            "max": float(v.max())}


# ---- 2./3. the loop -----------------------------------------------------------------------
def loop_case(rig, ctrl, ref, ts, duration, fifo=False, cpu=None) -> dict:
    with tempfile.TemporaryDirectory() as d:
        r = RealTimeLoop(rig, ctrl, ref, ts, duration, params=P, out=d, fifo=fifo, cpu=cpu,
                         handle_signals=False).run()
    t = r.timing
    return {"cycles": t.cycles, "misses": t.misses, "skipped": t.skipped,
            "lateness": t.stats["lateness"], "compute": t.stats["compute"], "io": t.stats["io"],
            "status": r.status, "scheduling": r.scheduling, "result": r.result}


# ---- 4. fault to safe state ---------------------------------------------------------------
class StampSafe(RigWrapper):
    """Remembers the loop's clock at the first write that commands the safe state."""

    def __init__(self, rig):
        super().__init__(rig)
        self.t_safe = math.nan

    def write(self, cmd, safe=False):
        self.rig.write(cmd, safe)
        if safe and not math.isfinite(self.t_safe):
            self.t_safe = time.perf_counter()


def fault_latency(port, kind, n, fifo=False, cpu=None) -> list[float]:
    """Latency in control periods of ``n`` injections of ``kind``."""
    ref = Circle(R_d=0.6, ramp_in=0.5)
    out = []
    rig = modbus_rig(port)
    try:
        for _ in range(n):
            rig.inject(reset=1)
            stamp = StampSafe(rig)
            asked = [math.nan]

            def hook(loop, k, t, stamp=stamp, asked=asked, done=[]):  # noqa: B006
                if k < 50 or done:  # once, at period 50 or the first one run after it
                    return
                done.append(k)
                if kind == "nan":
                    rig.inject(nan_mask=0b00001, nan_count=1)
                elif kind == "spike":
                    rig.inject(spike_mask=0b00010, spike_size=-0.3, spike_count=1)
                elif kind == "dropout":
                    rig.inject(dropout_ms=500)
                elif kind == "estop":
                    asked[0] = time.perf_counter()
                    loop.supervisor.estop("benchmark")

            r = RealTimeLoop(stamp, pid_as(TS), ref, TS, 3.0, params=P, hook=hook,
                             stop_within=0.3, handle_signals=False, fifo=fifo, cpu=cpu).run()
            if not r.status.startswith("fault"):
                out.append(math.inf)  # not detected: counts against the target
                continue
            if kind == "estop":
                out.append((stamp.t_safe - asked[0]) / TS)
            else:
                t_fault, t_safe = rig.fault_times()
                out.append((t_safe - t_fault) / TS)
    finally:
        rig.close()
    return out


# ---- 5. the chapter's experiment in real time vs offline ------------------------------------
def chapter_comparison(port, setup: ChapterSetup, fifo=False, cpu=None) -> dict:
    ref = setup.reference()
    x0 = hanging_state(ref(0.0).q)
    off = simulate(CraneModel(P), chapter_controller(setup), ref, setup.duration, ts=setup.ts,
                   h=setup.h, x0=x0)
    meas = simulate(CraneModel(P), WithVelocityEstimate(chapter_controller(setup),
                                                        VelocityEstimator(setup.ts, tau=0.02)),
                    ref, setup.duration, ts=setup.ts, h=setup.h, x0=x0, sensor=Quantizer())
    rig = modbus_rig(port, setup.ts)
    rig.inject(reset=1)
    lo = load()
    try:
        rt = loop_case(rig, chapter_controller(setup), ref, setup.ts, setup.duration, fifo, cpu)
    finally:
        rig.close()
    rows = {}
    s_off, s_meas, s_rt = summary(off), summary(meas), summary(rt["result"])
    for ax in ("x_w", "y_w", "R"):
        k = f"rms_e_{ax}"
        rows[ax] = {"offline": s_off[k], "offline_measured": s_meas[k], "real_time": s_rt[k]}
    for a in ("alpha", "beta"):
        k = f"peak_{a}_deg"
        rows[k] = {"offline": s_off[k], "offline_measured": s_meas[k], "real_time": s_rt[k]}
    return {"rows": rows, "status": (off.status, meas.status, rt["status"]),
            "duration": setup.duration, "load": (lo, load()), "misses": rt["misses"],
            "lateness_p99": rt["lateness"]["p99"]}


# ---- the table ------------------------------------------------------------------------------
def us(v):
    return f"{1e6 * v:9.1f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 s timing runs, fewer injections")
    ap.add_argument("--duration", type=float, default=None, help="timing runs [s] (default 60)")
    ap.add_argument("--fifo", action="store_true", help="ask for SCHED_FIFO in the loop")
    ap.add_argument("--cpu", type=int, default=None, help="pin the loop to this CPU")
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    a = ap.parse_args(argv)
    global SERVER_FIFO
    SERVER_FIFO = a.fifo
    T = a.duration or (10.0 if a.quick else 60.0)
    n_inj = 3 if a.quick else 10
    setup = ChapterSetup(laps=0.25 if a.quick else 1.0, ramp_out=3.0, hold=6.0)
    print(f"machine: {os.cpu_count()} CPUs, load average (1/5/15 min) {load()} at the start; "
          f"python {sys.version.split()[0]}")
    def scheduled(fn):
        """Run fn under the requested scheduling (the loop rows ask for it themselves)."""
        def run():
            snap = scheduling_snapshot()
            said = request_realtime(a.fifo, cpu=a.cpu) if (a.fifo or a.cpu is not None) \
                else "normal scheduling"
            try:
                r = fn()
            finally:
                restore_scheduling(snap)
            r["scheduling"] = said
            return r
        return run
    results: dict = {"load_start": os.getloadavg(), "timing": [], "faults": {}}
    timing = results["timing"]

    def row(label, fn):
        lo = load()
        t = time.perf_counter()
        r = fn()
        r.update(label=label, load=(lo, load()), wall=time.perf_counter() - t)
        timing.append(r)
        print(f"  done: {label} ({r['wall']:.0f} s, load {r['load'][0]} -> {r['load'][1]})",
              file=sys.stderr, flush=True)
        return r

    bare_T = min(T, 10.0)
    row(f"clock alone, 100 Hz, {bare_T:.0f} s", scheduled(lambda: bare_clock(0.01, bare_T)))
    row(f"clock alone, 1 kHz, {bare_T:.0f} s", scheduled(lambda: bare_clock(0.001, bare_T)))

    proc, port = start_server("--ts", str(TS), "--faults")
    try:
        ref = Circle(R_d=0.6)  # the printed start: a step in reference velocity at t = 0

        def rig_run():
            rig = modbus_rig(port)
            rig.inject(reset=1)  # at rest at the circle's start
            try:
                return loop_case(rig, chapter_controller(setup), ref, TS, T, a.fifo, a.cpu)
            finally:
                rig.close()

        row(f"100 Hz, rig process over Modbus, chapter ctrl, {T:.0f} s", rig_run)
        with Burner(avoid=a.cpu):
            row(f"100 Hz, rig process over Modbus, other core loaded, {T:.0f} s", rig_run)
    finally:
        stop(proc)

    def sim_1k():
        ts = 0.001
        rig = Quantise(SimRig(P, ts=ts, x0=hanging_state(Circle(R_d=0.6)(0.0).q)))
        return loop_case(rig, pid_as(ts), Circle(R_d=0.6), ts, T, a.fifo, a.cpu)

    row(f"1 kHz, in-process simulated crane, PID+AS, {T:.0f} s", sim_1k)

    proc, port = start_server("--ts", str(TS), "--faults")
    try:
        for kind in ("nan", "spike", "dropout", "estop"):
            lo = load()
            lat = fault_latency(port, kind, n_inj, a.fifo, a.cpu)
            results["faults"][kind] = {"periods": lat, "load": (lo, load())}
            print(f"  done: fault latency {kind}", file=sys.stderr, flush=True)
        # the chapter's experiment: the server's home is the circle's start
        ref0 = setup.reference()(0.0).q
        stop(proc)
        proc, port = start_server("--ts", str(setup.ts), "--faults",
                                  "--home", f"{ref0[0]},{ref0[1]},{ref0[4]}")
        cmp = chapter_comparison(port, setup, a.fifo, a.cpu)
        results["chapter"] = cmp
        print("  done: chapter comparison", file=sys.stderr, flush=True)
    finally:
        stop(proc)

    # ---- print
    print()
    print("Timing [us] (lateness: wake-up after the absolute deadline; compute: supervisor, "
          "estimator, controller; io: read + write)")
    hdr = (f"{'case':58s} {'cycles':>7s} {'miss':>5s} {'skip':>5s} {'lat p50':>9s} "
           f"{'lat p99':>9s} {'lat max':>9s} {'cmp p99':>9s} {'io p99':>9s} {'status':8s} "
           f"load 1/5/15 before -> after")
    print(hdr)
    print("-" * len(hdr))
    for r in timing:
        la = r["lateness"]
        cmp_ = us(r["compute"]["p99"]) if "compute" in r else f"{'-':>9s}"
        io = us(r["io"]["p99"]) if "io" in r else f"{'-':>9s}"
        print(f"{r['label']:58s} {r['cycles']:7d} {r['misses']:5d} {r.get('skipped', 0):5d} "
              f"{us(la['p50'])} {us(la['p99'])} {us(la['max'])} {cmp_} {io} "
              f"{r.get('status', '-')[:8]:8s} {r['load'][0]} -> {r['load'][1]}")
    for r in timing:
        if r.get("status", "ok") != "ok":
            print(f"  {r['label']}: {r['status']}")
    sched = {r.get("scheduling") for r in timing if "scheduling" in r}
    print(f"scheduling of the loop: {', '.join(sorted(sched))}"
          + ("; the rig process: SCHED_FIFO 49, any CPU" if a.fifo else ""))
    print()
    print("Fault to safe state [control periods of 10 ms]: rig clock from the sample carrying the "
          "fault to the write commanding the safe state (estop: loop clock from the request)")
    print(f"{'fault':10s} {'n':>3s} {'median':>7s} {'max':>7s} {'<= 2':>6s}  load before -> after")
    for kind, d in results["faults"].items():
        v = np.asarray(d["periods"])
        note = "  (3 missing samples tolerated by design)" if kind == "dropout" else ""
        print(f"{kind:10s} {len(v):3d} {np.median(v):7.2f} {np.max(v):7.2f} "
              f"{int(np.sum(v <= 2)):3d}/{len(v):<2d}  {d['load'][0]} -> {d['load'][1]}{note}")
    print()
    c = results["chapter"]
    print(f"Chapter's experiment (PD + FCMAC (4.2) + anti-swing, lambda gains, circle, "
          f"{setup.laps:g} lap(s) + ramp-out + hold = {c['duration']:.1f} s): real time against the "
          f"rig process vs offline")
    print(f"status: offline {c['status'][0]}, offline measured {c['status'][1]}, real time "
          f"{c['status'][2]}; real time: misses {c['misses']}, lateness p99 "
          f"{1e6 * c['lateness_p99']:.0f} us, load {c['load'][0]} -> {c['load'][1]}")
    print(f"{'metric':22s} {'offline':>10s} {'off. meas.':>10s} {'real time':>10s} "
          f"{'rt/off':>7s} {'rt/meas':>8s}  within 20 %")
    for k, d in c["rows"].items():
        unit = "mm" if k in ("x_w", "y_w", "R") else "deg"
        scale = 1e3 if unit == "mm" else 1.0
        name = f"RMS error {k} [mm]" if unit == "mm" else f"{k} [deg]"
        r1 = d["real_time"] / d["offline"]
        r2 = d["real_time"] / d["offline_measured"]
        ok = "yes" if abs(r1 - 1) <= 0.2 else "NO"
        print(f"{name:22s} {scale * d['offline']:10.3f} {scale * d['offline_measured']:10.3f} "
              f"{scale * d['real_time']:10.3f} {r1:7.3f} {r2:8.3f}  {ok if unit == 'mm' else ''}")
    print(f"\nload average at the end: {load()}")
    if a.json:
        for r in timing:
            r.pop("result", None)
        Path(a.json).write_text(json.dumps(results, indent=2, default=str))
        print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
