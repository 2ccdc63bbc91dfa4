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

A third reading, ``tuned``, is not a reading of the chapter's numbers: it is the
redesigned controller (PD + FCMAC + swing damper, :class:`~cranectl.control.SwingDamper`)
as ``cranectl tune`` left it, from the config committed in the package
(``cranectl/configs/chapter-tuned.toml``, ``tuned_config``). It is run where that config
was tuned, on the ``chapter`` preset only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from ..control import GAIN_READINGS, chapter_gains
from ..control.pid import PWM_FULL_SCALE
from ..plant import preset
from ..reference import Circle

#: The reading of the redesigned, tuned controller (see the module docstring).
TUNED = "tuned"

READINGS = (*GAIN_READINGS, TUNED)

#: Integral gain of the PID comparison in the tuned reading, per unit of K_p [1/s]: the
#: chapter's own ratio K_i1 / K_p1 (0.25 / 5 on x_w, y_w and 0.1 / 1 on R).
TUNED_KI_PER_KP = (0.05, 0.05, 0.1)


#: What the tuned reading changes from the chapter's controller, and why (the report's
#: words; the numbers come from the config).
TUNED_CHANGES = (
    ("Anti-swing: the chapter's PID (4.9) is replaced by the swing damper "
     "(`cranectl.control.SwingDamper`): it shifts the position loop's reference at a rate "
     "c (angle + reference acceleration / g) on x_w and y_w, with c = 2 zeta sqrt(g R) - "
     "2 R_dot re-scheduled from the measured line length. Why: behind a position loop stiff "
     "enough to track, (4.9)'s positive rate gains undamp the swing; damping needs a positive "
     "angle gain and a negative rate gain on the cart force, which the reference shift "
     "produces through the loop itself, and the lean term keeps it from fighting the "
     "manoeuvre."),
    ("Composition: through the reference, not the additive force of (4.7). Why: a "
     "compensator behind an additive anti-swing force learns to cancel it (the chapter's "
     "'compensating the coupling'); behind a shifted reference it learns a tracking task."),
    ("Compensator inputs: the swing angles and their rates are left out of the X and Y "
     "networks. Why: as inputs they close a second swing feedback inside the compensator "
     "that, at the learning gain needed for mm tracking, pumps the swing."),
    ("Input ranges from the crane's travel, line range and speeds, not the lab constants, "
     "and a learning gain K_w per axis."),
    ("Learning law: the weights law of Theorem 4.1 on every network, not (4.32). Why: with "
     "the centres and widths learning too, at the learning gains mm tracking needs, the "
     "swing burst mid-run on the 0.3 m line at the tuning's starting gains (to 0.76 deg "
     "at zeta_alpha 0.21, 1.04 deg at 0.3; 0.26-0.27 deg with the weights law, measured), "
     "and the weights alone learn the friction the rail and the cart meet on the circle. "
     "The run 'Thm 4.2 law' below is the tuned config with (4.32) in their place."),
    ("Entry: the swing damper starts the position loop's reference at the crane's measured "
     "position and velocity and joins the chapter's circle smoothly over entry_time s "
     "(quintic shapes, `SwingDamper`; the tuner chose the time). Why: the printed start is "
     "a step of 0.1 m/s in reference velocity, and behind a stiff loop the swing it kicks "
     "up was the run's largest (0.52 to 0.73 deg). The price: during the entry the crane "
     "trails the circle, by up to 0.2 |v0| T (T the entry time). The circle "
     "tracked after the entry, the "
     "last lap the tracking is scored on, the whole-run peak and the residual window are "
     "the chapter's, unchanged; the baselines take the printed step start."),
    ("Prior knowledge: the line network's weights start at the nominal payload's weight "
     "M_c g (the printed networks start at zero and the line sags until they learn it)."),
    ("An adaptive feed-forward (`cranectl.control.adaptive_ff`, not in the chapter) on the "
     "manoeuvre's reference: per axis a moved mass, viscous and Coulomb friction and a "
     "constant force, learned by a desired-compensation law, starting at the crane's "
     "nominal values; and the damper damps about an estimate of the swing's slow lean "
     "(`antiswing.lean_filter`). Why: with the position gains a noisy sensor and a delay "
     "allow, the feed-forward does the tracking the stiff gains did; the lean estimate "
     "keeps a steady wind from walking the trolley away."),
    ("Gains: K_p, K_d, K_w per axis, the damping targets, the shift's return time, the "
     "entry time and the feed-forward's adaptation times found by `cranectl tune` (CMA-ES) "
     "from the drive design `chapter-drive`, over payloads +-50 %, several line lengths and "
     "FCMAC seeds, not the chapter's K_p1, K_d1; every training run behind the noisy sensor "
     "with estimated rates and a 20 ms command delay (`noisy-delay`), the cost scoring the "
     "command's total variation, the time at the force limits and the loop's stability "
     "margins (6 dB, 30 deg, 3 samples, met at the shortest, middle and longest training "
     "line). Why: tuned on the exact state the gains went to 17-37 kN/m, which tracked to "
     "a fraction of a millimetre in the clean simulation and behind 0.5 mm of sensor noise "
     "chattered at about 4000 N/s, and limit-cycled at the force limits behind 10 ms of "
     "delay."),
)


def tuned_command(name: str = "chapter-tuned") -> str:
    """The command that regenerates the tuned config, from the file's header."""
    from ..control.config import config_header, packaged_config_path

    path = name if name.endswith(".toml") else packaged_config_path(name)
    for line in config_header(path).splitlines():
        if line.startswith("regenerate:"):
            return line.split(":", 1)[1].strip()
    return "(not recorded in the file)"


@lru_cache(maxsize=8)
def tuned_config(name: str = "chapter-tuned"):
    """The committed tuned configuration (a packaged name or a TOML path)."""
    from ..control.config import load_config, packaged_config

    return load_config(name) if name.endswith(".toml") else packaged_config(name)


@dataclass(frozen=True)
class ChapterSetup:
    """Everything the experiment depends on; written into the output."""

    preset: str = "chapter"
    #: None: faithful, lambda and, on the chapter preset (where it was tuned), tuned
    readings: tuple[str, ...] | None = None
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
    tuned_config: str = "chapter-tuned"  # packaged config name or TOML path of ``tuned``
    quick: bool = False  # a smoke run (quick_setup): its report says it is not the reproduction

    def __post_init__(self):
        if self.readings is None:
            rds = ("faithful", "lambda") + ((TUNED,) if self.preset == "chapter" else ())
            object.__setattr__(self, "readings", rds)
        object.__setattr__(self, "readings", tuple(self.readings))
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
    """Position gains (kp, kd, ki) on (x_w, y_w, R) in N/m, N s/m, N/(m s). For the tuned
    reading: the tuned config's, with ``ki = TUNED_KI_PER_KP * kp`` for the PID run."""
    if reading == TUNED:
        p = tuned_config(setup.tuned_config).position
        kp = np.array(p.kp)
        return {"kp": kp, "kd": np.array(p.kd), "ki": np.array(TUNED_KI_PER_KP) * kp}
    return chapter_gains(reading, setup.pwm_full_scale)


def quick_setup(**kw) -> ChapterSetup:
    """A short smoke run: one lap, shorter hold, one process."""
    return ChapterSetup(laps=0.25, ramp_out=3.0, hold=6.0, antiswing_scales=(0.5, 1.0, 2.0),
                        workers=1, frames=8, quick=True, **kw)


__all__ = [
    "READINGS",
    "TUNED",
    "TUNED_CHANGES",
    "TUNED_KI_PER_KP",
    "ChapterSetup",
    "gains",
    "quick_setup",
    "tuned_command",
    "tuned_config",
]
