"""The fixed-rate real-time loop: one loop for the simulated crane and for rigs.

Every period ``ts`` the loop wakes at an absolute deadline ``t0 + k ts`` (it sleeps
until ``spin`` seconds before it, then spins on the clock for the last stretch, which
is what keeps wake-up lateness to tens of microseconds on an idle machine), reads the
rig, converts the measurement to the package's coordinates, lets the supervisor judge
it, estimates velocities (:class:`~cranectl.control.VelocityEstimator`), calls the
controller, lets the supervisor limit the forces (or hold the safe state), and writes.

Per cycle it records, in arrays allocated before the run, the wake-up lateness, the
compute time (supervisor + estimator + controller), the I/O time (read + write) and
whether the cycle missed its deadline (its write ended after the next deadline, or it
woke after it); a missed period is skipped, not caught up, and counted. At the end it
prints p50 / p99 / max of each and the number of misses.

Results are the simulator's :class:`~cranectl.sim.SimResult` channels (the states are
what the loop measured: coordinates from the rig, velocities estimated) plus
``t_meas`` (the rig's time stamp), ``lateness``, ``compute``, ``io``, ``miss``,
``safe`` (1 in the safe state) and ``fresh`` (0 for a stale or missing sample). With
``out`` set, ``run.csv`` is appended during the run in the slack of each period and
handed to the OS twice a second of loop time (a crash of the process loses at most the
last half second), fsynced by a background thread every second (a crash of the machine,
at most the last 1.5 s); at the end ``run.npz``, ``run.csv``, ``run.json``, ``timing.json`` are
written whole and ``faults.log`` holds every fault as it happened.

Real-time scheduling (``fifo=True``: SCHED_FIFO) and CPU pinning (``cpu=N``) are
requested where the OS permits; where it does not, the loop says so in one line and
runs with normal scheduling; both are undone when the run ends. The garbage collector is
paused during the run.
"""

from __future__ import annotations

import copy
import gc
import json
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, open_new
from .._layout import COORD_NAMES, INPUT_NAMES, IR, IX, IY, STATE_NAMES
from ..control import VelocityEstimator
from ..control._base import check_sample_time
from ..sim.result import SimResult, default_units
from .rig import RigError, measurement_to_q
from .supervisor import SafetyLimits, Supervisor
from .wrappers import ForcePWM

TIMING = ("lateness", "compute", "io")


def _why(e: BaseException) -> str:
    """A rig error in one line: its message; another exception also by its type."""
    return str(e) if isinstance(e, RigError) else f"{type(e).__name__}: {e}"


@dataclass
class TimingStats:
    """Per-cycle timing summary [s]: p50/p99/max of lateness, compute and I/O time."""

    cycles: int
    misses: int
    skipped: int
    stats: dict[str, dict[str, float]] = field(default_factory=dict)

    @classmethod
    def from_records(cls, rec: dict[str, np.ndarray], misses: int, skipped: int) -> TimingStats:
        st = {}
        for n in TIMING:
            v = rec[n]
            v = v[np.isfinite(v)]
            st[n] = ({"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)),
                      "max": float(v.max())} if v.size else
                     {"p50": float("nan"), "p99": float("nan"), "max": float("nan")})
        return cls(len(rec["lateness"]), int(misses), int(skipped), st)

    def table(self) -> str:
        lines = [f"{'[us]':10s} {'p50':>9s} {'p99':>9s} {'max':>9s}"]
        for n in TIMING:
            s = self.stats[n]
            lines.append(f"{n:10s} {1e6 * s['p50']:9.1f} {1e6 * s['p99']:9.1f} {1e6 * s['max']:9.1f}")
        lines.append(f"cycles {self.cycles}, missed deadlines {self.misses} "
                     f"(periods skipped {self.skipped})")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return {"cycles": self.cycles, "misses": self.misses, "skipped": self.skipped,
                **{n: self.stats[n] for n in TIMING}}


@dataclass
class RunResult:
    result: SimResult
    timing: TimingStats
    events: list
    scheduling: str

    @property
    def status(self) -> str:
        return self.result.status


def request_realtime(fifo: bool = False, priority: int = 50, cpu: int | None = None) -> str:
    """Ask for SCHED_FIFO and/or CPU pinning; returns one line saying what was granted."""
    said = []
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {int(cpu)})
            said.append(f"pinned to CPU {cpu}")
        except (AttributeError, OSError, ValueError) as e:
            said.append(f"CPU pinning to {cpu} not permitted ({e}); running unpinned")
    if fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            said.append(f"SCHED_FIFO priority {priority}")
        except (AttributeError, OSError) as e:
            said.append(f"SCHED_FIFO not permitted ({getattr(e, 'strerror', None) or e}; "
                        f"needs CAP_SYS_NICE or an rtprio limit, see `ulimit -r`); "
                        f"running with normal scheduling")
    return "; ".join(said) if said else "normal scheduling"


def scheduling_snapshot():
    """The calling thread's scheduling policy, priority and CPU set (None where the OS
    does not tell), for :func:`restore_scheduling`."""
    try:
        return os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return None


def restore_scheduling(snap) -> None:
    """Undo :func:`request_realtime`: back to what :func:`scheduling_snapshot` saw."""
    if snap is None:
        return
    policy, param, cpus = snap
    try:
        os.sched_setscheduler(0, policy, param)
    except OSError:
        pass
    try:
        os.sched_setaffinity(0, cpus)
    except OSError:
        pass


class _Journal:
    """Appends finished rows to run.csv in the loop's slack; fsync in a thread."""

    def __init__(self, path: Path, names: list[str], columns: list[np.ndarray]):
        self.path = path
        self.columns = columns
        self.fh = open_new(path, buffering=1 << 20)
        self.fh.write(",".join(["time"] + names) + "\n")
        self.fmt = ",".join(["%r"] * (len(names) + 1)) + "\n"
        self.done = 0
        self._stop = threading.Event()
        self._dirty = threading.Event()
        self._t = threading.Thread(target=self._sync, daemon=True)
        self._t.start()

    def _sync(self):
        while not self._stop.wait(1.0):
            if self._dirty.is_set():
                self._dirty.clear()
                try:
                    os.fsync(self.fh.fileno())
                except (OSError, ValueError):
                    return

    def write_some(self, upto: int, budget_end: float, clock) -> None:
        """Write rows [done, upto) until the clock passes budget_end."""
        cols = self.columns
        while self.done < upto and clock() < budget_end:
            i = self.done
            self.fh.write(self.fmt % tuple(float(c[i]) for c in cols))
            self.done += 1

    def flush(self):
        self.fh.flush()
        self._dirty.set()

    def close(self, upto: int):
        self.write_some(upto, float("inf"), time.perf_counter)
        self._stop.set()
        self.fh.flush()
        try:
            os.fsync(self.fh.fileno())
        except OSError:
            pass
        self.fh.close()


class RealTimeLoop:
    """Run ``controller`` against ``rig`` at ``ts`` for ``duration`` seconds.

    ``rig`` speaks PWM (a :class:`~cranectl.realtime.rig.Rig`); the loop wraps it in
    :class:`~cranectl.realtime.wrappers.ForcePWM` unless ``force_rig=True`` says it
    already takes newtons. ``limits`` (default: from ``params``) configures the
    :class:`Supervisor`. ``preset`` (default ``params.name``) and ``ts`` are checked
    against what the rig reports. ``on_fault``: ``"stop"`` ends the run once the crane
    is at rest in the safe state (at most ``stop_within`` s), ``"continue"`` keeps
    running to ``duration`` (a ``hook`` may call ``supervisor.reset``).
    ``hook(loop, k, t)`` is called once per period after the write (tests, benchmarks).
    ``status``: a callable taking one line, called twice a second (``True``: stderr).
    """

    def __init__(self, rig, controller, reference, ts: float, duration: float, *,
                 params=None, limits: SafetyLimits | None = None, preset: str | None = None,
                 force_rig: bool = False, velocity_tau: float = 0.02, spin: float | None = None,
                 out=None, fifo: bool = False, cpu: int | None = None, on_fault: str = "stop",
                 stop_within: float = 3.0, hook=None, status=None, handle_signals: bool = True,
                 clock=time.perf_counter, meta: dict | None = None):
        for name, v in (("ts", ts), ("duration", duration)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite positive number of seconds, got {v!r}")
        if on_fault not in ("stop", "continue"):
            raise ValueError(f"on_fault must be 'stop' or 'continue', got {on_fault!r}")
        check_sample_time(controller, ts)
        want_preset = preset if preset is not None else (params.name if params is not None else None)
        rig.info.check(preset=want_preset, ts=ts)
        self.ts, self.duration = float(ts), float(duration)
        self.rig = rig if force_rig else ForcePWM(rig)
        self.controller = controller
        self.reference = reference
        if limits is None:
            limits = SafetyLimits.for_params(params) if params is not None else SafetyLimits()
        elif params is not None:
            limits.check_within(params)
        self.out = Path(out) if out is not None else None
        self._faults_fh = None
        self.supervisor = Supervisor(limits, ts, controller=controller, log=self._log_event,
                                     g=params.g if params is not None else 9.81)
        self.estimator = VelocityEstimator(ts=ts, tau=velocity_tau)
        self.spin = min(1e-3, 0.25 * self.ts) if spin is None else float(spin)
        self.fifo, self.cpu = fifo, cpu
        self.on_fault, self.stop_within = on_fault, float(stop_within)
        self.hook = hook
        self.status = (lambda s: print("\r" + s, end="", file=sys.stderr, flush=True)) \
            if status is True else status
        self.handle_signals = handle_signals
        self.clock = clock
        self.meta = dict(meta or {})
        self.n_max = int(round(self.duration / self.ts)) + 1
        self._interrupts = 0

    # ---- events ----------------------------------------------------------------
    def _log_event(self, e):
        if self._faults_fh is not None:
            self._faults_fh.write(str(e) + "\n")
            self._faults_fh.flush()

    def _on_signal(self, signum, frame):
        self._interrupts += 1
        self.supervisor.estop(signal.Signals(signum).name)

    # ---- the run ---------------------------------------------------------------
    def run(self) -> RunResult:
        N = self.n_max
        rec = {n: np.full(N, np.nan) for n in ("time", "t_meas", *TIMING, "miss", "safe",
                                                "fresh")}
        Q = np.full((N, 5), np.nan)
        V = np.full((N, 5), np.nan)
        REF = np.full((N, 10), np.nan)
        U = np.full((N, 3), np.nan)
        UC = np.full((N, 3), np.nan)
        SAT = np.zeros((N, 3))
        log_names: list[str] = []
        LOG: dict[str, np.ndarray] = {}
        channels = self._channels(rec, Q, V, REF, U, UC, SAT, LOG)

        journal = None
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            self._faults_fh = open_new(self.out / "faults.log")
            self._write_json("running", None)

        asked = self.fifo or self.cpu is not None
        snap = scheduling_snapshot() if asked else None
        sched = request_realtime(self.fifo, cpu=self.cpu) if asked else "normal scheduling"
        old_handlers = {}
        if self.handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old_handlers[sig] = signal.signal(sig, self._on_signal)

        sup, est, ctrl, rig, ref_fn, clock = (self.supervisor, self.estimator, self.controller,
                                              self.rig, self.reference, self.clock)
        ts, spin = self.ts, self.spin
        q = np.zeros(5)
        q_good = np.full(5, np.nan)
        v = np.zeros(5)
        x = np.zeros(10)
        zero_v = np.zeros(5)
        misses = skipped = 0
        status = "ok"
        j = 0  # cycles run (record index)
        k = 0  # period index
        next_status = 0.5
        next_flush = 0.5
        safe_since = float("nan")
        rest_since = float("nan")
        # warm up outside the timed loop: the first read (connection, compiled plant) and
        # one call of a copy of the controller (compiled kernels), leaving it untouched
        # (a simulated rig's clock then restarts: the plant does not run during warm-up)
        unwrapped = getattr(rig, "unwrapped", rig)
        try:
            m = rig.read()
            measurement_to_q(m, q)
            x[:5] = np.where(np.isfinite(q), q, 0.0)
            try:
                copy.deepcopy(ctrl)(0.0, x, ref_fn(0.0))
            except Exception:
                pass  # the controller's own errors surface in the loop, as faults
            if hasattr(unwrapped, "start"):
                unwrapped.start()
        except Exception as e:  # RigError, or a rig adapter's own error
            status = f"fault: rig not reachable before the start ({_why(e)})"
            sup.fault(0.0, f"connection lost before the start: {_why(e)}")
            self.n_max = N = 0
        gc.collect()
        gc_was = gc.isenabled()
        gc.disable()
        t0 = clock() + 2 * ts
        try:
            while k < N and j < N:
                deadline = t0 + k * ts
                now = clock()
                if deadline - now > spin:
                    time.sleep(deadline - now - spin)
                while clock() < deadline:
                    pass
                wake = clock()
                t = k * ts
                rec["time"][j] = t
                rec["lateness"][j] = wake - deadline
                # ---- read
                try:
                    m = rig.read()
                except Exception as e:  # RigError, or a rig adapter's own error
                    m = None
                    sup.fault(t, f"connection lost: {_why(e)}")
                    status = f"fault: connection lost at t={t:.3f} s ({_why(e)})"
                t_io = clock() - wake
                c0 = clock()
                if m is None:
                    rec["fresh"][j] = 0.0
                    rec["safe"][j] = 1.0
                    rec["io"][j] = t_io
                    rec["compute"][j] = 0.0
                    rec["miss"][j] = 0.0
                    j += 1
                    break
                measurement_to_q(m, q)
                fresh = sup.check(t, m.t, q, m.valid)
                if fresh:
                    q_good[:] = q
                    v[:] = est(q_good)
                elif math.isfinite(q_good[0]):
                    v[:] = est(q_good)  # the last good sample again: the estimate decays
                rec["t_meas"][j] = m.t
                rec["fresh"][j] = 1.0 if fresh else 0.0
                x[:5], x[5:] = q_good, v
                ref = ref_fn(t)
                have = math.isfinite(q_good[0])
                if not sup.faulted and have:
                    try:
                        u_c = ctrl(t, x, ref)
                    except Exception as e:  # a controller error is a fault, not a crash
                        u_c = None
                        sup.fault(t, f"controller raised {type(e).__name__}: {e}")
                else:
                    u_c = None
                u = sup.command(t, u_c if u_c is not None else (UC[j - 1] if j else zero_v[:3]),
                                q_good if have else q, v if have else zero_v)
                t_c = clock() - c0
                w0 = clock()
                try:
                    rig.write(u, sup.faulted)
                except Exception as e:
                    sup.fault(t, f"connection lost on write: {_why(e)}")
                    status = f"fault: connection lost at t={t:.3f} s ({_why(e)})"
                end = clock()
                rec["io"][j] = t_io + (end - w0)
                rec["compute"][j] = t_c
                missed = (end > deadline + ts) or (wake - deadline > ts)
                rec["miss"][j] = 1.0 if missed else 0.0
                misses += missed
                rec["safe"][j] = 1.0 if sup.faulted else 0.0
                Q[j], V[j] = q_good, v
                REF[j, :5], REF[j, 5:] = ref.q, ref.qd
                U[j] = u
                if u_c is not None:
                    UC[j] = u_c
                    lg = getattr(ctrl, "log", None)  # a controller may log nothing
                    if not isinstance(lg, dict):
                        lg = {}
                    if not log_names and lg:
                        log_names.extend(lg)
                        for n in log_names:
                            LOG[n] = np.full(N, np.nan)
                        channels.update({"ctrl." + n: LOG[n] for n in log_names})
                    for n in log_names:
                        val = lg.get(n)
                        if val is not None:
                            try:
                                LOG[n][j] = val
                            except (TypeError, ValueError):  # not a number: not recorded
                                pass
                elif j > 0:
                    UC[j] = UC[j - 1]
                SAT[j] = sup.sat
                j += 1
                if status != "ok":
                    break
                if self.hook is not None:
                    self.hook(self, k, t)
                # ---- slack: journal, status line, end conditions
                if self.out is not None:
                    if journal is None and j >= 1 and (log_names or j > 1):
                        journal = _Journal(self.out / "run.csv", list(channels),
                                           [rec["time"]] + list(channels.values()))
                    if journal is not None:
                        journal.write_some(j, deadline + 0.6 * ts, clock)
                        if t >= next_flush:  # twice a second of loop time, however many rows
                            next_flush = t + 0.5
                            journal.flush()
                if self.status is not None and t >= next_status:
                    next_status = t + 0.5
                    self.status(self._status_line(t, j, rec, Q, REF, misses))
                if sup.faulted:
                    if not math.isfinite(safe_since):
                        safe_since = t
                    at_rest = abs(v[IX]) < 2e-3 and abs(v[IY]) < 2e-3
                    rest_since = (rest_since if math.isfinite(rest_since) else t) if at_rest \
                        else float("nan")
                    if self.on_fault == "stop" and (
                            (math.isfinite(rest_since) and t - rest_since >= 0.2)
                            or t - safe_since >= self.stop_within or self._interrupts > 1):
                        break
                else:
                    safe_since = rest_since = float("nan")
                # ---- next period (skip the ones already missed)
                k += 1
                late_by = clock() - (t0 + k * ts)
                if late_by > 0:
                    n_skip = int(late_by // ts) + 1 if late_by > ts * 0.5 else 0
                    if n_skip:
                        k += n_skip
                        skipped += n_skip
        except KeyboardInterrupt:
            sup.fault(k * ts, "emergency stop: KeyboardInterrupt", kind="estop")
        except Exception as e:  # whatever stops the loop, what it recorded is kept
            sup.fault(k * ts, f"the loop stopped on {type(e).__name__}: {e}")
            status = f"fault: the loop stopped at t={k * ts:.3f} s ({type(e).__name__}: {e})"
        finally:
            restore_scheduling(snap)  # the process is left as it was found
            if gc_was:
                gc.enable()
            for sig, h in old_handlers.items():
                signal.signal(sig, h)
            if self.status is not None:
                print(file=sys.stderr)
        n = j
        if status == "ok" and sup.faulted:
            status = f"fault: {sup.cause}"
        res = SimResult(rec["time"][:n].copy(),
                        {name: np.asarray(arr)[:n].copy() for name, arr in channels.items()},
                        self._units(), {}, status)
        timing = TimingStats.from_records({nm: rec[nm][:n] for nm in TIMING}, misses, skipped)
        info = dict(self.meta)
        info.update(rig=self.rig.info.name, preset=self.rig.info.preset, ts=self.ts,
                    duration=self.duration, controller=getattr(ctrl, "name", type(ctrl).__name__),
                    scheduling=sched, timing=timing.as_dict(),
                    events=[str(e) for e in sup.events])
        res.meta = info
        if self.out is not None:
            if journal is not None:
                journal.close(n)
            res.save(self.out / "run.npz")
            res.save(self.out / "run.csv")  # replaces the journal with the whole run
            atomic_write(self.out / "timing.json",
                         lambda fh: json.dump(timing.as_dict(), fh, indent=2))
            self._faults_fh.close()
            self._faults_fh = None
        return RunResult(res, timing, list(sup.events), sched)

    # ---- helpers ---------------------------------------------------------------
    def _channels(self, rec, Q, V, REF, U, UC, SAT, LOG) -> dict:
        ch = {}
        for i, name in enumerate(STATE_NAMES):
            ch[name] = Q[:, i] if i < 5 else V[:, i - 5]
        for i, name in enumerate(COORD_NAMES):
            ch[name + "_ref"] = REF[:, i]
            ch[name + "_dot_ref"] = REF[:, 5 + i]
        for i, name in enumerate(INPUT_NAMES):
            ch[name] = U[:, i]
            ch[name + "_cmd"] = UC[:, i]
            ch["sat_" + name[2:]] = SAT[:, i]
        for n in ("t_meas", *TIMING, "miss", "safe", "fresh"):
            ch[n] = rec[n]
        return ch

    def _units(self):
        u = default_units()
        u.update(t_meas="s", lateness="s", compute="s", io="s")
        return u

    def _write_json(self, status, timing):
        info = {"status": status, "meta": {"rig": self.rig.info.name, "ts": self.ts,
                                           "duration": self.duration, **self.meta}}
        atomic_write(self.out / "run.json", lambda fh: json.dump(info, fh, indent=2, default=str))

    def _status_line(self, t, j, rec, Q, REF, misses) -> str:
        lo = max(0, j - int(5.0 / self.ts))
        lat = rec["lateness"][lo:j]
        p99 = float(np.percentile(lat, 99)) if j > lo else float("nan")
        swing = math.degrees(max(abs(Q[j - 1, 2]), abs(Q[j - 1, 3])))
        e = math.hypot(Q[j - 1, IX] - REF[j - 1, IX], Q[j - 1, IY] - REF[j - 1, IY])
        state = "SAFE: " + (self.supervisor.cause or "") if self.supervisor.faulted else "run"
        return (f"t {t:7.2f}/{self.duration:.0f} s | lateness p99 {1e3 * p99:6.3f} ms | "
                f"misses {misses} | swing {swing:5.2f} deg | error {1e3 * e:6.1f} mm | "
                f"R {Q[j - 1, IR]:.3f} m | {state}")[:160]
