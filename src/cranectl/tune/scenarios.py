"""Scenarios (payload, line length, FCMAC seed) and the manoeuvre a candidate is run on."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..reference import Circle, PointToPoint, Recorded

MANOEUVRES = ("circle", "p2p", "reference")
#: The axes a point-to-point move may run along.
AXES = ("xy", "x", "y")


@dataclass(frozen=True)
class Scenario:
    """One variation of the crane and the controller's random start."""

    payload: float  # kg, payload mass M_c
    R_d: float  # m, line length of the manoeuvre
    seed: int  # FCMAC seed (the networks get seed, seed+1, seed+2)

    def __post_init__(self):
        if not (math.isfinite(self.payload) and self.payload > 0):
            raise ValueError(f"Scenario.payload must be > 0 kg, got {self.payload!r}")
        if not (math.isfinite(self.R_d) and self.R_d > 0):
            raise ValueError(f"Scenario.R_d must be > 0 m, got {self.R_d!r}")

    @property
    def key(self) -> str:
        return f"m={self.payload:g} R={self.R_d:g} seed={self.seed}"

    def crane(self, params):
        return replace(params, M_c=float(self.payload))


@dataclass(frozen=True)
class Manoeuvre:
    """What the crane is asked to do.

    ``circle``: the chapter's circle (radius 0.5 m or 90 % of the shorter half-travel,
    0.2 rad/s, centred in the workspace, the printed step start), ``laps`` laps, then a
    smooth stop over ``ramp_out`` s and ``hold`` s at rest. Tracking is scored over the
    last ``score_laps`` of a lap before the stop. ``p2p``: a smooth move over
    ``move_fraction`` of the travel in ``duration`` s, then ``hold`` s at rest; tracking
    is scored over the move and the hold. The p2p move runs along ``axes`` (``xy``: both,
    diagonally; ``x`` or ``y``: that one, the other held at the middle of its travel),
    over ``distance`` m on each moved axis (0: ``move_fraction`` of its travel, centred),
    starting at ``t0`` s, and changes the line by ``hoist`` m during the move (negative:
    hoisting up). ``reference``: a recorded reference (:class:`~cranectl.reference.Recorded`,
    read by :func:`~cranectl.reference.load_recorded`), ``recorded`` its rows (t, x_w,
    y_w, R) and ``source`` where it came from, run at each scenario's line by moving
    the record's line to start there (its hoisting kept), then ``hold`` s at rest;
    tracking is scored over the record and the hold.
    """

    kind: str = "circle"
    laps: float = 1.0
    ramp_out: float = 10.0  # s
    hold: float = 6.0  # s
    score_laps: float = 0.5
    duration: float = 20.0  # s, p2p move time
    move_fraction: float = 0.6  # of the travel, p2p
    residual_after: float = 5.0  # s after the reference stops
    axes: str = "xy"  # p2p: the axes that move, xy | x | y
    distance: float = 0.0  # m, p2p: travel on each moved axis (0: move_fraction of it)
    hoist: float = 0.0  # m, p2p: change of the line during the move (negative: up)
    t0: float = 1.0  # s, p2p: start of the move
    recorded: tuple = ()  # reference: rows (t [s], x_w, y_w, R [m])
    source: str = ""  # reference: the file it was read from

    def __post_init__(self):
        if self.kind not in MANOEUVRES:
            raise ValueError(f"Manoeuvre.kind must be one of {MANOEUVRES}, got {self.kind!r}")
        if self.kind == "reference":
            rows = tuple(tuple(float(v) for v in r) for r in self.recorded)
            if len(rows) < 2 or any(len(r) != 4 for r in rows):
                raise ValueError("Manoeuvre.recorded must be at least 2 rows of t, x_w, y_w, "
                                 "R for kind 'reference'")
            object.__setattr__(self, "recorded", rows)
            self._record()  # the record's own checks, here
        if self.axes not in AXES:
            raise ValueError(f"Manoeuvre.axes must be one of {', '.join(AXES)}, got "
                             f"{self.axes!r}")
        for n in ("distance", "t0"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"Manoeuvre.{n} must be >= 0, got {v!r}")
        if not math.isfinite(self.hoist):
            raise ValueError(f"Manoeuvre.hoist must be finite, got {self.hoist!r}")
        for n in ("laps", "hold", "duration", "move_fraction", "score_laps"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Manoeuvre.{n} must be > 0, got {v!r}")
        if self.hold <= self.residual_after:
            raise ValueError(f"Manoeuvre.hold ({self.hold!r} s) must exceed residual_after "
                             f"({self.residual_after!r} s)")

    def _record(self, R_d: float | None = None) -> Recorded:
        a = np.array(self.recorded, dtype=float)
        dR = 0.0 if R_d is None else R_d - a[0, 3]
        return Recorded(a[:, 0], a[:, 1:], dR, self.source or "recorded reference")

    def reference(self, params, R_d: float):
        if self.kind == "reference":
            return self._record(R_d)
        lim = params.limits
        cx, cy = (lim.x[0] + lim.x[1]) / 2, (lim.y[0] + lim.y[1]) / 2
        if self.kind == "circle":
            half = min(lim.x[1] - lim.x[0], lim.y[1] - lim.y[0]) / 2
            return Circle(radius=min(0.5, 0.9 * half), omega=0.2, R_d=R_d, center=(cx, cy),
                          laps=self.laps, ramp_out=self.ramp_out)
        dx, dy = self.half_moves(params)
        return PointToPoint(start=(cx - dx, cy - dy, R_d),
                            goal=(cx + dx, cy + dy, R_d + self.hoist),
                            duration=self.duration, t0=self.t0)

    def half_moves(self, params) -> tuple[float, float]:
        """Half the p2p move [m] on x_w and y_w."""
        lim = params.limits
        out = []
        for a, (lo, hi) in (("x", lim.x), ("y", lim.y)):
            if a not in self.axes:
                out.append(0.0)
            else:
                out.append(self.distance / 2 if self.distance > 0
                           else self.move_fraction * (hi - lo) / 2)
        return out[0], out[1]

    def check(self, params, lines) -> str | None:
        """Why this p2p manoeuvre cannot run on ``params`` from the line lengths ``lines``
        (None if it can): the move beyond the travel, or the hoist beyond the line range."""
        if self.kind == "reference":
            lim = params.limits
            q = self._record().positions
            for a, k, (lo, hi) in (("x_w", 0, lim.x), ("y_w", 1, lim.y)):
                if q[:, k].min() < lo or q[:, k].max() > hi:
                    return (f"the recorded reference's {a} spans [{q[:, k].min():g}, "
                            f"{q[:, k].max():g}] m, beyond the travel [{lo:g}, {hi:g}] m")
            for r in lines:
                lo, hi = r + q[:, 2].min() - q[0, 2], r + q[:, 2].max() - q[0, 2]
                if lo < lim.R[0] or hi > lim.R[1]:
                    return (f"the recorded reference's hoisting, started at a line of {r:g} m,"
                            f" spans [{lo:g}, {hi:g}] m, beyond the line range "
                            f"[{lim.R[0]:g}, {lim.R[1]:g}] m")
            return None
        if self.kind != "p2p":
            return None
        lim = params.limits
        dx, dy = self.half_moves(params)
        for a, d, (lo, hi) in (("x_w", dx, lim.x), ("y_w", dy, lim.y)):
            if 2 * d > hi - lo:
                return (f"a move of {2 * d:g} m on {a} is longer than its travel [{lo:g}, "
                        f"{hi:g}] m")
        for r in lines:
            if not lim.R[0] <= r + self.hoist <= lim.R[1]:
                return (f"hoisting {self.hoist:g} m from a line of {r:g} m leaves the line "
                        f"range [{lim.R[0]:g}, {lim.R[1]:g}] m")
        return None

    def t_stop(self, params, R_d) -> float:
        return self.reference(params, R_d).t_stop

    def length(self, params, R_d) -> float:
        return self.t_stop(params, R_d) + self.hold

    def score_window(self, params, R_d) -> tuple[float, float]:
        ref = self.reference(params, R_d)
        if self.kind == "circle":
            end = ref.t_stop - self.ramp_out
            return end - self.score_laps * ref.period, end
        if self.kind == "reference":
            return 0.0, ref.t_stop + self.hold
        return ref.t0, ref.t_stop + self.hold


def scenario_grid(payloads, lines, seeds) -> list[Scenario]:
    """Every combination of payload [kg], line length [m] and seed."""
    return [Scenario(float(m), float(r), int(s)) for m in payloads for r in lines for s in seeds]


def standard_sets(params, n_seeds: int = 1, seed0: int = 100, full: bool = False,
                  payloads=(0.5, 1.5), lines=(0.15, 0.85)
                  ) -> tuple[list[Scenario], list[Scenario]]:
    """The stated training and held-out sets for a crane (``payloads``: the training
    range as factors of the preset's payload, ``lines``: as fractions of the line range;
    below, the defaults):

    - training: the four corners payload 0.5x / 1.5x the preset's (the +-50 % range) x
      line lengths at 15 % and 85 % of the line range, and the nominal payload at 50 %
      with ``n_seeds`` seeds (``full`` adds the nominal payload at 15 % and 85 %); every
      scenario has its own FCMAC seed, from ``seed0`` up. The line range is capped at
      1 m on cranes whose line is under 2 m (the lab rigs: the chapter's circle runs
      at about 0.6 m);
    - held-out: payload 0.75x and 1.25x x lines at 30 % and 70 %, seeds from
      ``seed0 + 1000``: none of them was seen in training.
    """
    lo, hi = params.limits.R
    top = min(hi, 1.0) if hi <= 2.0 else hi

    def line(f):
        return round(lo + f * (top - lo), 3)

    m = params.M_c
    (p0, p1), (l0, l1) = (float(v) for v in payloads), (float(v) for v in lines)
    if not (0 < p0 <= p1 and 0 <= l0 <= l1 <= 1):
        raise ValueError(f"need payload factors 0 < lo <= hi and line fractions 0 <= lo <= hi "
                         f"<= 1, got {payloads!r}, {lines!r}")
    pm, lm = (p0 + p1) / 2, (l0 + l1) / 2
    combos = [(p0, l0), (p0, l1), (p1, l0), (p1, l1)] + [(pm, lm)] * n_seeds
    if full:
        combos += [(pm, l0), (pm, l1)]
    train = [Scenario(m * fm, line(fr), seed0 + k) for k, (fm, fr) in enumerate(combos)]
    # held out: inside the training range, at a quarter and three quarters of it (the
    # defaults: payload 0.75x and 1.25x, lines at 30 % and 70 %)
    hp = (p0 + 0.25 * (p1 - p0), p0 + 0.75 * (p1 - p0))
    hl = (l0 + 0.15 / 0.7 * (l1 - l0), l0 + 0.55 / 0.7 * (l1 - l0))
    held = [Scenario(m * fm, line(fr), seed0 + 1000 + i)
            for i, (fm, fr) in enumerate((a, b) for a in hp for b in hl)]
    return train, held
