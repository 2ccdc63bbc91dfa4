"""Reference trajectories. Each returns, at time t, the desired position, velocity and
acceleration of all five coordinates (the angles' references are zero).

The trajectories' arithmetic is written once, as compiled kernels over a parameter
vector (``_circle_into``, ``_p2p_into``, ``_legs_into``); ``__call__`` evaluates one
sample and ``table(N, ts)`` all the samples ``k ts`` of a run (what the compiled closed
loop takes), with the same kernel. :func:`tabulate` does the same at any times for a
composition of them (:class:`Waypoints`, :class:`Then`, as the campaigns' manoeuvres
are built).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from ._compile import njit

_jit = njit(cache=True)


def _k(f):
    return _jit(f) if _jit is not None else f


class RefSample(NamedTuple):
    q: np.ndarray  # desired positions (5) [m, rad]
    qd: np.ndarray  # desired velocities (5)
    qdd: np.ndarray  # desired accelerations (5)


class Reference(Protocol):
    def __call__(self, t: float) -> RefSample: ...


def _finite(name, v, positive=False, nonneg=False):
    if not (isinstance(v, (int, float)) and math.isfinite(v)):
        raise ValueError(f"{name} must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise ValueError(f"{name} must be > 0, got {v!r}")
    if nonneg and v < 0:
        raise ValueError(f"{name} must be >= 0, got {v!r}")


@_k
def _rise(tt, T):
    """Quintic smoothstep on [0, T]: value, integral, derivative."""
    if T <= 0:
        if tt >= 0:
            return 1.0, tt, 0.0
        return 0.0, 0.0, 0.0
    u = min(max(tt / T, 0.0), 1.0)
    val = u * u * u * (10 - 15 * u + 6 * u * u)
    integ = T * (u * u * u * u * (2.5 - 3 * u + u * u)) + max(tt - T, 0.0)
    der = 30 * u * u * ((1 - u) * (1 - u)) / T if 0 < u < 1 else 0.0
    return val, integ, der


@_k
def _smooth_speed_k(t, T_in, T_end, T_out):
    v1, i1, d1 = _rise(t, T_in)
    if math.isnan(T_end) or t <= T_end - T_out:
        return v1, i1, d1
    # past the start of the ramp-out: subtract a rising profile started at T_end - T_out
    t0 = T_end - T_out
    v2, i2, d2 = _rise(t - t0, T_out)
    return v1 - v2, i1 - i2, d1 - d2


def _smooth_speed(t, T_in, T_end, T_out):
    """Speed profile s(t) in [0, 1] that rises from 0 to 1 over [0, T_in] and falls to 0
    over [T_end - T_out, T_end] with the quintic smoothstep (continuous acceleration),
    and its integral S(t) and derivative s'(t)."""
    return _smooth_speed_k(float(t), float(T_in), math.nan if T_end is None else float(T_end),
                           float(T_out))


@_k
def _circle_into(par, t, q, qd, qdd):
    """The circle at t; ``par = [radius, omega, R_d, c_x, c_y, ramp_in, t_stop (nan:
    never), ramp_out]``; q, qd, qdd (5 each, zero outside x_w, y_w, R) are filled."""
    A, omega, R_d, cx, cy, T_in, t_stop, T_out = (par[0], par[1], par[2], par[3], par[4],
                                                   par[5], par[6], par[7])
    s, S, ds = _smooth_speed_k(t, T_in, t_stop, T_out)
    if not math.isnan(t_stop) and t >= t_stop:
        s, ds = 0.0, 0.0
        S = _smooth_speed_k(t_stop, T_in, t_stop, T_out)[1]
    ph, w, dw = omega * S, omega * s, omega * ds
    sp, cp = math.sin(ph), math.cos(ph)
    for i in range(5):
        q[i] = 0.0
        qd[i] = 0.0
        qdd[i] = 0.0
    q[0], q[1], q[4] = cx + A * sp, cy + A * cp, R_d
    qd[0], qd[1] = A * cp * w, -A * sp * w
    qdd[0] = A * (cp * dw - sp * w * w)
    qdd[1] = A * (-sp * dw - cp * w * w)


@_k
def _p2p_into(par, t, q, qd, qdd):
    """The point-to-point move at t; ``par = [start (3), goal (3), duration, t0]``."""
    T = par[6]
    u = min(max((t - par[7]) / T, 0.0), 1.0)
    s = u * u * u * (10 - 15 * u + 6 * u * u)
    inside = 0.0 < u < 1.0
    ds = 30 * u * u * ((1 - u) * (1 - u)) / T if inside else 0.0
    dds = 60 * u * (1 - 3 * u + 2 * u * u) / (T * T) if inside else 0.0
    for i in range(5):
        q[i] = 0.0
        qd[i] = 0.0
        qdd[i] = 0.0
    for a in range(3):
        i = 4 if a == 2 else a
        d = par[3 + a] - par[a]
        q[i] = par[a] + d * s
        qd[i] = d * ds
        qdd[i] = d * dds


@_k
def _circle_table(par, N, ts, Q, QD, QDD):
    for k in range(N + 1):
        _circle_into(par, k * ts, Q[k], QD[k], QDD[k])


@_k
def _p2p_table(par, N, ts, Q, QD, QDD):
    for k in range(N + 1):
        _p2p_into(par, k * ts, Q[k], QD[k], QDD[k])


@_k
def _circle_at(par, T, Q, QD, QDD):
    for k in range(T.size):
        _circle_into(par, T[k], Q[k], QD[k], QDD[k])


@_k
def _p2p_at(par, T, Q, QD, QDD):
    for k in range(T.size):
        _p2p_into(par, T[k], Q[k], QD[k], QDD[k])


@_k
def _legs_into(legs, ends, t, q, qd, qdd):
    """A sequence of point-to-point legs at t: ``legs`` (n, 8) holds each leg's
    parameters as :func:`_p2p_into` takes them, ``ends`` (n) the time each leg (with its
    dwell) ends; leg k runs until ``ends[k]``, the last one for ever after."""
    k = 0
    n = legs.shape[0]
    while k < n - 1 and not t < ends[k]:
        k += 1
    _p2p_into(legs[k], t, q, qd, qdd)


@_k
def _legs_at(legs, ends, T, Q, QD, QDD):
    for k in range(T.size):
        _legs_into(legs, ends, T[k], Q[k], QD[k], QDD[k])


def _sample(kernel, par, t) -> RefSample:
    q, qd, qdd = np.empty(5), np.empty(5), np.empty(5)
    kernel(par, float(t), q, qd, qdd)
    return RefSample(q, qd, qdd)


def _table(kernel, par, N: int, ts: float):
    Q, QD, QDD = np.empty((N + 1, 5)), np.empty((N + 1, 5)), np.empty((N + 1, 5))
    kernel(par, int(N), float(ts), Q, QD, QDD)
    return Q, QD, QDD


@dataclass(frozen=True)
class Circle:
    """The chapter's circle (section 4.6): x_d = c_x + A sin(phase), y_d = c_y + A cos(phase),
    R_d constant, phase' = omega * s(t).

    With ``ramp_in = 0`` and ``laps = None`` this is exactly x_d = 0.5 sin(0.2 t),
    y_d = 0.5 cos(0.2 t): a step in reference velocity at t = 0. ``ramp_in > 0`` brings the
    phase rate up smoothly over that time; with ``laps`` set, the phase rate ramps down
    over ``ramp_out`` seconds so that the reference comes to rest after about ``laps``
    laps, then holds.
    """

    radius: float = 0.5  # m
    omega: float = 0.2  # rad/s
    R_d: float = 0.8  # m
    center: tuple[float, float] = (0.0, 0.0)  # m
    ramp_in: float = 0.0  # s
    laps: float | None = None
    ramp_out: float = 10.0  # s

    def __post_init__(self):
        _finite("Circle.radius", self.radius, nonneg=True)
        _finite("Circle.omega", self.omega, positive=True)
        _finite("Circle.R_d", self.R_d, positive=True)
        _finite("Circle.ramp_in", self.ramp_in, nonneg=True)
        _finite("Circle.ramp_out", self.ramp_out, nonneg=True)
        if self.laps is not None:
            _finite("Circle.laps", self.laps, positive=True)

    @property
    def period(self) -> float:
        """One lap at full speed [s]."""
        return 2 * math.pi / self.omega

    @property
    def t_stop(self) -> float | None:
        """Time at which the reference comes to rest (None: never)."""
        if self.laps is None:
            return None
        # the ramps each lose half their duration of travel against full speed
        return self.laps * self.period + 0.5 * (self.ramp_in + self.ramp_out)

    @property
    def _par(self) -> np.ndarray:
        ts = math.nan if self.t_stop is None else self.t_stop
        return np.array([self.radius, self.omega, self.R_d, self.center[0], self.center[1],
                         self.ramp_in, ts, self.ramp_out], dtype=float)

    def __call__(self, t: float) -> RefSample:
        return _sample(_circle_into, self._par, t)

    def table(self, N: int, ts: float):
        """Positions, velocities, accelerations at ``k ts``, k = 0..N: three (N+1, 5)."""
        return _table(_circle_table, self._par, N, ts)


@dataclass(frozen=True)
class PointToPoint:
    """A smooth move from ``start`` to ``goal`` (x_w, y_w, R) in ``duration`` seconds,
    starting at ``t0``: quintic in time, zero velocity and acceleration at both ends."""

    start: tuple[float, float, float] = (0.0, 0.0, 0.8)
    goal: tuple[float, float, float] = (0.4, 0.3, 0.6)
    duration: float = 8.0  # s
    t0: float = 1.0  # s

    def __post_init__(self):
        _finite("PointToPoint.duration", self.duration, positive=True)
        _finite("PointToPoint.t0", self.t0, nonneg=True)
        for n in ("start", "goal"):
            v = getattr(self, n)
            if len(v) != 3 or not all(math.isfinite(c) for c in v):
                raise ValueError(f"PointToPoint.{n} must be three finite numbers, got {v!r}")
        if self.start[2] <= 0 or self.goal[2] <= 0:
            raise ValueError(f"line length R must be > 0, got start={self.start[2]}, goal={self.goal[2]}")

    @property
    def t_stop(self) -> float:
        return self.t0 + self.duration

    @property
    def _par(self) -> np.ndarray:
        return np.array([*self.start, *self.goal, self.duration, self.t0], dtype=float)

    def __call__(self, t: float) -> RefSample:
        return _sample(_p2p_into, self._par, t)

    def table(self, N: int, ts: float):
        """Positions, velocities, accelerations at ``k ts``, k = 0..N: three (N+1, 5)."""
        return _table(_p2p_table, self._par, N, ts)


@dataclass(frozen=True)
class Waypoints:
    """A reference through ``points`` (x_w, y_w, R): each leg a quintic move of its
    duration (:class:`PointToPoint`), then a dwell; ``t0`` before the first leg."""

    points: tuple[tuple[float, float, float], ...]
    moves: tuple[float, ...]  # s, duration of each leg
    dwells: tuple[float, ...]  # s, stop after each leg
    t0: float = 0.0
    _legs: np.ndarray = field(init=False, repr=False, compare=False)
    _ends: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.points) < 2 or len(self.moves) != len(self.points) - 1 \
                or len(self.dwells) != len(self.moves):
            raise ValueError("Waypoints: need n >= 2 points, n - 1 moves and n - 1 dwells")
        legs, ends = [], []
        start = self.t0
        for k, (T, d) in enumerate(zip(self.moves, self.dwells)):
            leg = PointToPoint(tuple(self.points[k]), tuple(self.points[k + 1]), T, start)
            legs.append(leg._par)
            ends.append(start + T + d)  # leg k holds while t < ends[k]
            start += T + d
        object.__setattr__(self, "_legs", np.array(legs, dtype=float))
        object.__setattr__(self, "_ends", np.array(ends, dtype=float))

    @property
    def t_stop(self) -> float:
        return self.t0 + sum(self.moves) + sum(self.dwells[:-1])

    def __call__(self, t: float) -> RefSample:
        q, qd, qdd = np.empty(5), np.empty(5), np.empty(5)
        _legs_into(self._legs, self._ends, float(t), q, qd, qdd)
        return RefSample(q, qd, qdd)


@dataclass(frozen=True)
class Then:
    """``first`` until ``at`` [s], then ``then`` shifted to start at ``at``."""

    first: object
    then: object
    at: float

    def __call__(self, t: float) -> RefSample:
        return self.first(t) if t < self.at else self.then(t - self.at)


#: The largest reference file read [bytes], and the most samples it may hold.
RECORDED_MAX_BYTES = 64 << 20
RECORDED_MAX_SAMPLES = 1_000_000
#: The columns a recorded reference gives: time [s] and positions x_w, y_w, R [m].
RECORDED_COLUMNS = ("time", "x_w", "y_w", "R")


class Recorded:
    """A reference recorded as positions (x_w, y_w, R) [m] at ``times`` [s]: the path a
    crane is to follow, e.g. an operator's move read from the crane's encoders.

    The times are shifted so that the record starts at t = 0. Between samples the
    reference is the cubic spline through the positions with zero slope at both ends (a
    recorded move starts and ends at rest), its velocity and acceleration the spline's
    first and second derivatives; before the record and after it, the first and the
    last position at rest. ``dR`` [m] is added to the line throughout (the same move at
    another line length). Nothing smooths the record: noise in it is in the
    accelerations the controller is asked for."""

    def __init__(self, times, positions, dR: float = 0.0, source: str = "recorded"):
        from scipy.interpolate import CubicSpline

        t = np.asarray(times, dtype=float)
        q = np.asarray(positions, dtype=float)
        if t.ndim != 1 or t.size < 2 or q.shape != (t.size, 3):
            raise ValueError(f"{source}: a recorded reference needs at least 2 samples of "
                             f"time and x_w, y_w, R, got times {t.shape} and positions "
                             f"{q.shape}")
        if not (np.isfinite(t).all() and np.isfinite(q).all()):
            raise ValueError(f"{source}: a time or position is not a finite number")
        steps = np.diff(t)
        if not (steps > 0).all():
            k = int(np.argmin(steps > 0)) + 1
            raise ValueError(f"{source}: the times must increase; sample {k} "
                             f"(t = {t[k]:g} s) is not after the one before")
        _finite("Recorded.dR", dR)
        self.times = t - t[0]
        self.positions = q.copy()
        self.positions[:, 2] += dR
        if not (self.positions[:, 2] > 0).all():
            raise ValueError(f"{source}: the line R must stay above 0 m, got "
                             f"{self.positions[:, 2].min():g} m")
        self.source = source
        self._spline = CubicSpline(self.times, self.positions, axis=0, bc_type="clamped")

    @property
    def t_stop(self) -> float:
        return float(self.times[-1])

    @property
    def start(self) -> np.ndarray:
        return self.positions[0].copy()

    def shifted(self, dR: float) -> Recorded:
        """The same record with ``dR`` [m] added to the line."""
        return Recorded(self.times, self.positions, dR, self.source)

    def at(self, times):
        """(positions, velocities, accelerations) at ``times``: three (len, 5) arrays."""
        T = np.asarray(times, dtype=float)
        Q, QD, QDD = (np.zeros((T.size, 5)) for _ in range(3))
        inside = (T >= 0) & (T <= self.times[-1])
        cols = [0, 1, 4]  # x_w, y_w, R in the state's positions
        Q[:, cols] = np.where((T < 0)[:, None], self.positions[0], self.positions[-1])
        if inside.any():
            Ti = T[inside]
            Q[np.ix_(inside, cols)] = self._spline(Ti)
            QD[np.ix_(inside, cols)] = self._spline(Ti, 1)
            QDD[np.ix_(inside, cols)] = self._spline(Ti, 2)
        return Q, QD, QDD

    def __call__(self, t: float) -> RefSample:
        q, qd, qdd = self.at(np.array([float(t)]))
        return RefSample(q[0], qd[0], qdd[0])


def load_recorded(path) -> Recorded:
    """A recorded reference from a file: a CSV whose header row names the columns
    ``time`` [s], ``x_w``, ``y_w``, ``R`` [m] (others are ignored, lines starting with
    ``#`` skipped), or a NumPy ``.npz`` with those arrays. A cranectl result (``run.csv``,
    ``run.npz`` of ``simulate`` or ``run``) is such a file: its measured positions.
    Errors are one line naming the file and what is wrong (:class:`ValueError`)."""
    import csv
    import os
    import stat
    from pathlib import Path

    path = Path(path)
    shown = str(path)
    try:
        st = os.stat(path)
    except OSError as e:
        raise ValueError(f"cannot read reference {shown!r}: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"reference {shown!r} is not a regular file")
    if st.st_size > RECORDED_MAX_BYTES:
        raise ValueError(f"reference {shown!r} is larger than {RECORDED_MAX_BYTES >> 20} MB")
    ext = path.suffix.lower()
    cols: dict[str, np.ndarray] = {}
    if ext == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                for c in RECORDED_COLUMNS:
                    for key in (c, "ch:" + c):  # a cranectl result's channels: ch:<name>
                        if key in z.files:
                            cols[c] = np.asarray(z[key], dtype=float).reshape(-1)
                            break
        except (OSError, ValueError, EOFError) as e:
            raise ValueError(f"{shown}: not a NumPy archive ({str(e).splitlines()[0][:80]})")                 from None
    elif ext == ".csv":
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise ValueError(f"cannot read reference {shown!r}: {e}") from None
        if not rows:
            raise ValueError(f"{shown}: empty; the first row names the columns "
                             f"{', '.join(RECORDED_COLUMNS)}")
        head = [h.strip() for h in rows[0]]
        idx = {c: head.index(c) for c in RECORDED_COLUMNS if c in head}
        if len(rows) - 1 > RECORDED_MAX_SAMPLES:
            raise ValueError(f"{shown}: more than {RECORDED_MAX_SAMPLES} samples")
        if len(idx) < len(RECORDED_COLUMNS):
            missing = [c for c in RECORDED_COLUMNS if c not in idx]
            raise ValueError(f"{shown}: no column {', '.join(map(repr, missing))} in the "
                             f"header row; a recorded reference has "
                             f"{', '.join(RECORDED_COLUMNS)} (s, m)")
        data = np.empty((len(rows) - 1, len(RECORDED_COLUMNS)))
        for i, r in enumerate(rows[1:]):
            for j, c in enumerate(RECORDED_COLUMNS):
                try:
                    data[i, j] = float(r[idx[c]])
                except (ValueError, IndexError):
                    got = r[idx[c]] if idx[c] < len(r) else "nothing"
                    raise ValueError(f"{shown}: row {i + 2}, column {c!r}: not a number "
                                     f"({got!r:.40})") from None
        cols = {c: data[:, j] for j, c in enumerate(RECORDED_COLUMNS)}
    else:
        raise ValueError(f"reference {shown!r}: a recorded reference is a .csv or .npz file")
    missing = [c for c in RECORDED_COLUMNS if c not in cols]
    if missing:
        raise ValueError(f"{shown}: no column {', '.join(map(repr, missing))}; a recorded "
                         f"reference has {', '.join(RECORDED_COLUMNS)} (s, m)")
    n = {c: v.size for c, v in cols.items()}
    if len(set(n.values())) != 1:
        raise ValueError(f"{shown}: the columns have different lengths {n}")
    if n["time"] > RECORDED_MAX_SAMPLES:
        raise ValueError(f"{shown}: more than {RECORDED_MAX_SAMPLES} samples")
    return Recorded(cols["time"], np.column_stack([cols["x_w"], cols["y_w"], cols["R"]]),
                    source=shown)


def tabulate(reference, times: np.ndarray):
    """The reference at ``times`` (1-D) as three (len(times), 5) arrays (positions,
    velocities, accelerations), computed by the kernels its ``__call__`` runs, so each row
    is bit for bit ``reference(times[k])``; None when the reference is not one of this
    module's (a user's callable is sampled by the caller)."""
    times = np.ascontiguousarray(times, dtype=float)
    t = type(reference)
    if t is Then:
        first = times < reference.at
        a = tabulate(reference.first, times[first])
        b = tabulate(reference.then, times[~first] - reference.at)
        if a is None or b is None:
            return None
        out = tuple(np.empty((times.size, 5)) for _ in range(3))
        for o, u, v in zip(out, a, b):
            o[first], o[~first] = u, v
        return out
    if t is Recorded:
        return reference.at(times)
    if t is Circle:
        kernel, args = _circle_at, (reference._par,)
    elif t is PointToPoint:
        kernel, args = _p2p_at, (reference._par,)
    elif t is Waypoints:
        kernel, args = _legs_at, (reference._legs, reference._ends)
    else:
        return None
    Q, QD, QDD = (np.empty((times.size, 5)) for _ in range(3))
    kernel(*args, times, Q, QD, QDD)
    return Q, QD, QDD


TRAJECTORIES = {
    "circle": lambda R_d=0.6: Circle(R_d=R_d),
    "circle-smooth": lambda R_d=0.6: Circle(R_d=R_d, ramp_in=5.0, laps=3, ramp_out=10.0),
    "p2p": lambda R_d=0.6: PointToPoint(start=(0.0, 0.0, R_d), goal=(0.4, 0.3, R_d - 0.2)),
}
