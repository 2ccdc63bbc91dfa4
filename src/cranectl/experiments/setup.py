"""The chapter's experiment (section 4.6): what it runs on and with which gains.

What runs: the circle x_d = 0.5 sin(0.2 t), y_d = 0.5 cos(0.2 t) at a constant line length
R_d, for ``laps`` laps; the reference then ramps smoothly to rest (``ramp_out`` s) and
holds (``hold`` s) so the residual swing can be measured. The crane starts at rest with
the payload hanging still under the circle's start point (0, 0.5 m, R_d). The reference
begins as printed (a step in reference velocity at t = 0) unless ``ramp_in`` > 0.

Gain readings (the chapter states no units; model.md section 5 item 4):

- ``faithful``: K_p1, K_d1, K_i1 are the PD/PID gains in newtons (N/m, N s/m, N/(m s)),
  so Lambda = K_d^-1 K_p = diag(0.0625, 0.0625, 0.1) 1/s.
- ``lambda``: K_d1 is the gain K on the filtered error [N s/m] and K_p1 is Lambda itself
  [1/s], as the text's "position feedback gain" in (4.14) -K Lambda e - K e_dot also
  reads; K_p = K_d1 K_p1 = (400, 400, 10) N/m, and the PID's integral gain likewise
  K_d1 K_i1 = (20, 20, 1) N/(m s).
- ``pwm``: the gains act on the rig's PWM in [-1, 1] at ``pwm_full_scale`` N: K_d becomes
  2720 N s/m. Included only to show, with numbers, that it is unstable at 100 Hz.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..control import GAIN_READINGS, chapter_gains
from ..control.pid import PWM_FULL_SCALE
from ..plant import preset
from ..reference import Circle

READINGS = GAIN_READINGS


@dataclass(frozen=True)
class ChapterSetup:
    """Everything the experiment depends on; written into the output."""

    preset: str = "chapter"
    readings: tuple[str, ...] = ("faithful", "lambda")
    line: float | None = None  # m, R_d; None = 0.6 m or the middle of a shorter line travel
    laps: float = 3.0
    ramp_in: float = 0.0  # s, 0 = the printed step start
    ramp_out: float = 10.0  # s
    hold: float = 15.0  # s at rest after the ramp-out
    ts: float = 0.01  # s
    h: float = 1e-3  # s
    seed: int = 0
    k_w: float = 10.0
    n_rules: int = 20
    antiswing_scales: tuple[float, ...] = (0.25, 1.0, 4.0)
    pwm_full_scale: float = PWM_FULL_SCALE  # N
    residual_after: float = 5.0  # s after the reference stops
    workers: int = 2
    frames: int = 48  # animation frames
    structure: bool = True  # also run the short structure comparison (experiments/structure.py)

    def __post_init__(self):
        for r in self.readings:
            if r not in READINGS:
                raise ValueError(f"unknown gain reading {r!r}; choose from {', '.join(READINGS)}")
        if self.line is not None and not (math.isfinite(self.line) and self.line > 0):
            raise ValueError(f"ChapterSetup.line must be > 0, got {self.line!r}")
        for n in ("laps", "ts", "h", "k_w"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ChapterSetup.{n} must be > 0, got {v!r}")

    @property
    def R_d(self) -> float:
        """The constant line length of the experiment [m] (the chapter does not give it)."""
        if self.line is not None:
            return self.line
        lo, hi = preset(self.preset).limits.R
        return min(0.6, (lo + hi) / 2)

    @property
    def radius(self) -> float:
        """The chapter's 0.5 m, or less where the preset's travel cannot hold it (the
        circle is kept within 90 % of the shorter half-travel)."""
        lim = preset(self.preset).limits
        half = min(lim.x[1] - lim.x[0], lim.y[1] - lim.y[0]) / 2
        return min(0.5, 0.9 * half)

    def reference(self) -> Circle:
        lim = preset(self.preset).limits
        center = ((lim.x[0] + lim.x[1]) / 2, (lim.y[0] + lim.y[1]) / 2)
        return Circle(radius=self.radius, omega=0.2, R_d=self.R_d, center=center,
                      ramp_in=self.ramp_in, laps=self.laps, ramp_out=self.ramp_out)

    @property
    def duration(self) -> float:
        return self.reference().t_stop + self.hold

    def last_lap(self) -> tuple[float, float]:
        """The last full-speed lap: the one that ends where the ramp-out begins. A run
        with less than a lap at full speed (``quick_setup``) has the full-speed part
        instead, from the end of the ramp-in; one with none has the moving part, from 0 to
        the stop. Always 0 <= t0 < t1 <= the reference's stop (:meth:`lap_label` names
        which it is)."""
        ref = self.reference()
        end = ref.t_stop - self.ramp_out
        start = max(end - ref.period, self.ramp_in, 0.0)
        if end <= start:
            return 0.0, ref.t_stop
        return start, end

    def lap_label(self) -> str:
        """What :meth:`last_lap` is: "last lap", or the part of a lap it covers."""
        ref = self.reference()
        t0, t1 = self.last_lap()
        frac = (t1 - t0) / ref.period
        if abs(frac - 1.0) < 1e-9:
            return "last lap"
        if t1 == ref.t_stop and t0 == 0.0:
            return f"moving part ({frac:.2f} of a lap, no full-speed part)"
        return f"full-speed part ({frac:.2f} of a lap)"

    def as_dict(self) -> dict:
        """The setup with what follows from it (gains of every reading, run length, last
        lap, the preset's parameters), as written into the report's metrics.json."""
        d = asdict(self)
        d["gains"] = {rd: {k: v.tolist() for k, v in gains(rd, self).items()} for rd in READINGS}
        d["duration_s"] = self.duration
        d["radius_m"] = self.radius
        d["R_d_m"] = self.R_d
        d["last_lap_s"] = list(self.last_lap())
        d["t_stop_s"] = self.reference().t_stop
        d["params"] = preset(self.preset).as_dict()
        return d


def gains(reading: str, setup: ChapterSetup) -> dict[str, np.ndarray]:
    """Position gains (kp, kd, ki) on (x_w, y_w, R) in N/m, N s/m, N/(m s)."""
    return chapter_gains(reading, setup.pwm_full_scale)


def quick_setup(**kw) -> ChapterSetup:
    """A short smoke run: one lap, shorter hold, one process."""
    return ChapterSetup(laps=0.25, ramp_out=3.0, hold=6.0, antiswing_scales=(0.5, 1.0, 2.0),
                        workers=1, frames=8, **kw)


__all__ = ["READINGS", "ChapterSetup", "gains", "quick_setup"]
