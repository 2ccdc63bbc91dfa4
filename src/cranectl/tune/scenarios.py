"""Scenarios (payload, line length, FCMAC seed) and the manoeuvre a candidate is run on."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..reference import Circle, PointToPoint

MANOEUVRES = ("circle", "p2p")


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
    is scored over the move and the hold.
    """

    kind: str = "circle"
    laps: float = 1.0
    ramp_out: float = 10.0  # s
    hold: float = 6.0  # s
    score_laps: float = 0.5
    duration: float = 20.0  # s, p2p move time
    move_fraction: float = 0.6  # of the travel, p2p
    residual_after: float = 5.0  # s after the reference stops

    def __post_init__(self):
        if self.kind not in MANOEUVRES:
            raise ValueError(f"Manoeuvre.kind must be one of {MANOEUVRES}, got {self.kind!r}")
        for n in ("laps", "hold", "duration", "move_fraction", "score_laps"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Manoeuvre.{n} must be > 0, got {v!r}")
        if self.hold <= self.residual_after:
            raise ValueError(f"Manoeuvre.hold ({self.hold!r} s) must exceed residual_after "
                             f"({self.residual_after!r} s)")

    def reference(self, params, R_d: float):
        lim = params.limits
        cx, cy = (lim.x[0] + lim.x[1]) / 2, (lim.y[0] + lim.y[1]) / 2
        if self.kind == "circle":
            half = min(lim.x[1] - lim.x[0], lim.y[1] - lim.y[0]) / 2
            return Circle(radius=min(0.5, 0.9 * half), omega=0.2, R_d=R_d, center=(cx, cy),
                          laps=self.laps, ramp_out=self.ramp_out)
        dx = self.move_fraction * (lim.x[1] - lim.x[0]) / 2
        dy = self.move_fraction * (lim.y[1] - lim.y[0]) / 2
        return PointToPoint(start=(cx - dx, cy - dy, R_d), goal=(cx + dx, cy + dy, R_d),
                            duration=self.duration, t0=1.0)

    def t_stop(self, params, R_d) -> float:
        return self.reference(params, R_d).t_stop

    def length(self, params, R_d) -> float:
        return self.t_stop(params, R_d) + self.hold

    def score_window(self, params, R_d) -> tuple[float, float]:
        ref = self.reference(params, R_d)
        if self.kind == "circle":
            end = ref.t_stop - self.ramp_out
            return end - self.score_laps * ref.period, end
        return ref.t0, ref.t_stop + self.hold


def scenario_grid(payloads, lines, seeds) -> list[Scenario]:
    """Every combination of payload [kg], line length [m] and seed."""
    return [Scenario(float(m), float(r), int(s)) for m in payloads for r in lines for s in seeds]


def standard_sets(params, n_seeds: int = 1, seed0: int = 100, full: bool = False
                  ) -> tuple[list[Scenario], list[Scenario]]:
    """The stated training and held-out sets for a crane:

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
    combos = [(0.5, 0.15), (0.5, 0.85), (1.5, 0.15), (1.5, 0.85)] + [(1.0, 0.5)] * n_seeds
    if full:
        combos += [(1.0, 0.15), (1.0, 0.85)]
    train = [Scenario(m * fm, line(fr), seed0 + k) for k, (fm, fr) in enumerate(combos)]
    held = [Scenario(m * fm, line(fr), seed0 + 1000 + i)
            for i, (fm, fr) in enumerate((a, b) for a in (0.75, 1.25) for b in (0.3, 0.7))]
    return train, held
