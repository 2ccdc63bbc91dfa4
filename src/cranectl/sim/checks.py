"""Checks every closed loop makes, whichever engine runs it: the plan of a run checked
before anything is allocated (steps, substeps, work, memory, the reference), and the
classification of a run that stopped (a physical divergence or the integrator's step).

>>> p = plan_run(10.0, ts=0.01, h=1e-3)
>>> p.n_samples, p.n_sub, p.steps
(1000, 10, 10000)
>>> plan_run(1e12, ts=0.01, h=1e-3)
Traceback (most recent call last):
...
cranectl.sim.checks.RunTooLarge: duration=1e+12 s at ts=0.01 s is 100000000000001 samples: the run would need about ... PB of memory ...
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from .._layout import IR, IX, IY, NX, STATE_NAMES

#: At most this many RK4 substeps per control sample (ts / h).
MAX_SUBSTEPS = 100_000
#: At most this many RK4 steps in one run (duration / h), unless ``max_steps`` says more.
MAX_STEPS = 200_000_000
#: Bytes the loop holds per sample, besides the controller's log: time, state (10),
#: reference (10), applied and commanded forces (3 + 3), saturation flags (3), and one
#: copy of every channel when the result is saved (column stack), as float64.
BYTES_PER_SAMPLE = 8 * (1 + NX + 10 + 3 + 3 + 3) + 8 * 32
#: Bytes per logged controller quantity per sample: the per-sample dict entry and its
#: float while running, the channel array and its saved copy after.
BYTES_PER_LOG_ENTRY = 24 + 8 + 8 + 8 + 60
#: Log entries assumed before the controller has said how many it logs.
DEFAULT_LOG_ENTRIES = 40
#: Fraction of the available memory a run may plan to use.
MEMORY_FRACTION = 0.8


def _si_bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB", "EB"):
        if abs(n) < 1000 or unit == "EB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1000.0
    return f"{n:.1f} EB"  # pragma: no cover


def available_memory() -> int | None:
    """Bytes of memory a new allocation can use now: MemAvailable of /proc/meminfo (Linux),
    else the free physical pages, capped by an address-space limit (RLIMIT_AS) if set;
    None if unknown."""
    avail = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = None
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            avail = soft if avail is None else min(avail, soft)
    except (ImportError, OSError, ValueError):
        pass
    return avail


class RunTooLarge(MemoryError):
    """A run that would need more memory than is available (raised before allocating)."""


@dataclass(frozen=True)
class RunPlan:
    """What a run will do: ``n_samples`` control samples (plus the initial one),
    ``n_sub`` RK4 substeps of ``h`` seconds each, ``steps`` RK4 steps in all, and about
    ``bytes_needed`` bytes of memory."""

    n_samples: int
    n_sub: int
    h: float
    steps: int
    bytes_needed: int

    def check_for(self, duration: float, ts: float) -> None:
        """Raise ValueError unless this is the plan of a run of ``duration`` s at ``ts``."""
        if self.n_samples != _n_samples(duration, ts) or abs(self.n_sub * self.h - ts) > 1e-9 * ts:
            raise ValueError(f"the plan given ({self.n_samples} samples of {self.n_sub} x "
                             f"{self.h:g} s) is not that of duration={duration:g} s at "
                             f"ts={ts:g} s")


def _n_samples(duration: float, ts: float) -> int:
    """How many control samples a run of ``duration`` s at ``ts`` takes (after the first)."""
    return int(round(duration / ts))


def check_steps(ts: float, h: float) -> int:
    """Number of RK4 substeps per sample; errors name the bad value."""
    for name, v in (("ts", ts), ("h", h)):
        if isinstance(v, bool) or not (isinstance(v, (int, float, np.floating, np.integer))
                                       and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite positive time step, got {v!r}")
    if h > ts * (1 + 1e-12):
        raise ValueError(f"integration step h={h} must not exceed the sample time ts={ts}")
    ratio = ts / h
    if ratio > MAX_SUBSTEPS * (1 + 1e-9):
        raise ValueError(f"ts={ts} / h={h} is {ratio:.3g} RK4 substeps per sample, more than "
                         f"{MAX_SUBSTEPS}: raise h (the default is 1e-3 s)")
    n = round(ratio)
    if abs(n * h - ts) > 1e-9 * ts:
        raise ValueError(f"sample time ts={ts} must be a whole number of integration steps h={h}")
    return n


def plan_run(duration: float, ts: float, h: float, n_log: int = DEFAULT_LOG_ENTRIES,
             max_steps: int | None = None, memory: int | None = None) -> RunPlan:
    """Check a run before anything is allocated: the duration (finite, at least one
    sample), the steps (:func:`check_steps`), the work (at most ``max_steps`` RK4 steps,
    default :data:`MAX_STEPS`) and the memory it needs against ``memory`` bytes (default:
    what is available now). Errors say what was asked, what it would need and what to
    change; a run too big for memory raises MemoryError before it starts."""
    if isinstance(duration, bool) or not (isinstance(duration, (int, float, np.floating,
                                                                  np.integer))
                                          and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a finite positive number of seconds, got {duration!r}")
    n_sub = check_steps(ts, h)
    if duration < ts * (1 - 1e-9):
        raise ValueError(f"duration={duration:g} s is shorter than one sample ts={ts:g} s: "
                         f"nothing would be simulated")
    N = _n_samples(duration, ts)
    need = (N + 1) * (BYTES_PER_SAMPLE + BYTES_PER_LOG_ENTRY * max(int(n_log), 0))
    avail = available_memory() if memory is None else memory
    if avail is not None and need > MEMORY_FRACTION * avail:
        raise RunTooLarge(f"duration={duration:g} s at ts={ts:g} s is {N + 1} samples: the run "
                          f"would need about {_si_bytes(need)} of memory and "
                          f"{_si_bytes(avail)} is available; shorten the duration or raise ts")
    steps = N * n_sub
    limit = MAX_STEPS if max_steps is None else int(max_steps)
    if steps > limit:
        raise ValueError(f"duration={duration:g} s at h={ts / n_sub:g} s is {steps:.3g} RK4 steps, "
                         f"more than the limit of {limit:.3g} (max_steps); raise h or shorten "
                         f"the duration")
    return RunPlan(N, n_sub, ts / n_sub, steps, int(need))


def _one_line(v, limit: int = 120) -> str:
    """``repr(v)`` on one line and at most ``limit`` characters (an array of more than
    one dimension by its shape: its rows would take a line each)."""
    if isinstance(v, np.ndarray) and v.ndim > 1:
        return f"an array of shape {v.shape}"
    r = " ".join(repr(v).split())
    return r if len(r) <= limit else r[:limit - 3] + "..."


def check_x0(x0) -> np.ndarray:
    """The initial state as a float array of shape ``(NX,)`` (one of shape (10, 1) or
    (1, 10) is refused, as every array argument of the wrong shape is: not reshaped);
    errors are one line naming the bad value."""
    try:
        x = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"x0 must be {NX} finite numbers, got {_one_line(x0)}") from None
    if x.shape != (NX,):
        raise ValueError(f"x0 must be {NX} finite numbers, shape ({NX},), got shape {x.shape}: "
                         f"{_one_line(x0)}")
    if not np.all(np.isfinite(x)):
        i = int(np.argmin(np.isfinite(x)))
        raise ValueError(f"x0 must be {NX} finite numbers, got {STATE_NAMES[i]}={float(x[i])!r} "
                         f"(x0[{i}])")
    if x[IR] <= 0:
        raise ValueError(f"initial line length R must be > 0, got {x[IR]!r}")
    return x


def reference_beyond_range(q, t: float, lim) -> str | None:
    """None if the reference positions ``q`` (five) are within the crane's range ``lim``
    (travel, line and swing, with the margin beyond which a run counts as diverged: the
    bounds of :func:`out_of_range`), else the status naming the value asked for."""
    bad = out_of_range(q, lim)
    if bad is None:
        return None
    return f"reference asks for {bad} at t={t:.3f} s, beyond the crane's range"


def check_reference_sample(ref, t: float, lim=None) -> str | None:
    """None if the reference sample at ``t`` is three arrays of five finite numbers (and,
    with the crane's limits ``lim``, positions within its range:
    :func:`reference_beyond_range`), else the status that says what was wrong with it."""
    try:
        q, qd, qdd = (np.asarray(v, dtype=float) for v in ref)
    except (TypeError, ValueError):
        return f"reference returned {ref!r} at t={t:.3f} s, not (q, qd, qdd)"
    for name, v in (("q", q), ("qd", qd), ("qdd", qdd)):
        if v.shape != (5,):
            return f"reference {name} has shape {v.shape}, not (5,), at t={t:.3f} s"
        if not np.all(np.isfinite(v)):
            return f"reference returned non-finite {name} {v!r} at t={t:.3f} s"
    return None if lim is None else reference_beyond_range(q, t, lim)


def check_reference(reference, times) -> None:
    """Raise ValueError naming the first time at which ``reference`` is not finite or
    ill-shaped (for engines that sample the reference before the run)."""
    for t in times:
        bad = check_reference_sample(reference(float(t)), float(t))
        if bad:
            raise ValueError(bad)


def reference_out_of_range(reference, duration: float, lim, n: int = 2001) -> str | None:
    """Where the reference asks for a position outside the travel or line range (without
    the margin), sampled at ``n`` times over [0, duration], or None."""
    names = ("x_w", "y_w", None, None, "R")
    for t in np.linspace(0.0, float(duration), int(n)):
        q = np.asarray(reference(float(t)).q, dtype=float)
        for i, name in enumerate(names):
            if name is None:
                continue
            lo, hi = getattr(lim, "R" if name == "R" else name[0])
            if not lo <= q[i] <= hi:
                return (f"the reference asks for {name}={q[i]:.4g} m at t={t:.3f} s, outside the "
                        f"range [{lo:g}, {hi:g}] m")
    return None


def out_of_range(x, lim) -> str | None:
    """What is outside the travel, line or angle range (with the margin), or None."""
    m = lim.margin
    checks = (
        ("x_w", x[IX], lim.x[0] - m, lim.x[1] + m),
        ("y_w", x[IY], lim.y[0] - m, lim.y[1] + m),
        ("R", x[IR], max(lim.R[0] - m, 1e-3), lim.R[1] + m),
        ("alpha", x[2], -lim.angle_max, lim.angle_max),
        ("beta", x[3], -lim.angle_max, lim.angle_max),
    )
    for name, v, lo, hi in checks:
        if not lo <= v <= hi:
            return f"{name}={v:.4g} outside [{lo:.4g}, {hi:.4g}]"
    return None


#: Samples before the stop whose integration is checked by :func:`classify_stop`.
CHECK_WINDOW = 20
#: Integration error of one sample, as a fraction of the sample's change of state, above
#: which the step is called unstable (a converged step is below 1e-4 of it).
STEP_ERROR_LIMIT = 0.05


def sample_step_error(model, x, u, h: float, n_sub: int, x_next, payload_force=None):
    """The integration error of one sample from ``x`` (force ``u`` held) reached as
    ``x_next`` with ``n_sub`` RK4 steps of ``h``, against 16 times finer steps: the pair
    (|error|, |change of state|) in the max norm. The error is inf when ``x_next`` is not
    finite and the finer integration is; None when the finer one is not finite either."""
    fine = model.step(np.asarray(x, float), np.asarray(u, float), h / 16, 16 * n_sub,
                      payload_force)
    if not np.all(np.isfinite(fine)):
        return None
    change = float(np.max(np.abs(fine - x)))
    if not np.all(np.isfinite(x_next)):
        return math.inf, change
    return float(np.max(np.abs(np.asarray(x_next) - fine))), change


def classify_stop(model, X, U, k: int, ts: float, n_sub: int, status: str,
                  FP=None) -> str:
    """Tell a step-size instability from a physical divergence. ``X[:k + 1]`` are the
    states of a run that stopped at sample ``k`` (``X[k]`` the one out of range), ``U``
    the forces held over each sample of ``ts`` seconds (``n_sub`` RK4 steps of
    ``h = ts / n_sub``), ``FP`` the payload forces (or None). The last
    :data:`CHECK_WINDOW` samples are integrated again with 16 times finer steps: where
    RK4 with ``h`` is within its stability limit the two agree to far below the change
    over the sample (a relative 1e-5 at the default ``h``); beyond it the error is of
    the order of the change itself. If it exceeds :data:`STEP_ERROR_LIMIT` of the change
    in any of those samples the status says the integrator, not the crane, went
    unstable."""
    if not status.startswith("diverged"):
        return status
    h = ts / n_sub
    worst, first = 0.0, None
    for j in range(max(0, k - CHECK_WINDOW), k):
        e = sample_step_error(model, X[j], U[j], h, n_sub, X[j + 1],
                              None if FP is None else FP[j])
        if e is None:
            continue
        err, change = e
        if err <= 1e-9:
            continue
        ratio = err / max(change, 1e-12)
        if ratio > STEP_ERROR_LIMIT and first is None:
            first = j
        worst = max(worst, ratio)
    if first is None:
        return status
    size = "more than 100 times" if worst > 100 else f"{100 * worst:.0f} % of"
    return (f"integrator unstable: the RK4 step h={h:g} s is too large for this run (from "
            f"t={first * ts:.3f} s on, a sample's integration error against 16 times finer "
            f"steps exceeds {STEP_ERROR_LIMIT:.0%} of its change of state, at worst {size} "
            f"it); use a smaller h; {status}")


__all__ = ["MAX_STEPS", "MAX_SUBSTEPS", "RunPlan", "RunTooLarge", "available_memory", "check_reference",
           "check_reference_sample", "check_steps", "check_x0", "classify_stop",
           "out_of_range", "plan_run", "reference_beyond_range", "reference_out_of_range",
           "sample_step_error"]
