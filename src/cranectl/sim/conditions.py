"""Realistic conditions of a run: what the controller measures, what the drive does with
its command, and what pushes the payload.

- :class:`Sensing`: encoder quantisation, Gaussian noise on the coordinates (drawn from a
  seed, one row per sample), and velocities estimated from the measured coordinates
  (filtered differences, as on the rig) instead of the true rates.
- :class:`Drive`: the command delayed by whole samples, a first-order drive lag and a
  slew limit, between the controller's saturated command and the crane.
- :class:`Wind`: a steady wind on the payload (stated as the lean it gives the hanging
  payload), Dryden turbulence on top of it, and pushes (force pulses).
- :class:`Conditions`: the three together, with named presets (:data:`PRESETS`): the
  lab rig's sensors, the noisy sensing the robustness targets are judged under, the same
  behind a 20 ms delay, and a stated industrial set.

Each is a frozen description; a run draws its own noise and gusts from ``seed``, so two
runs with the same conditions and seed see the same disturbances. The sensor and the
drive are compiled kernels (:func:`cranectl.sim._kernels.measure_law`,
:func:`~cranectl.sim._kernels.drive_law`), run by both closed loops; the wind is a
payload-force table (:func:`cranectl.sim.loop.simulate`'s ``payload_force``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import _kernels as SK

#: The rig's encoders (model.md section 4): 10 um on positions and the line, 4096
#: pulses per revolution on the angles.
ENCODER_POSITION = 1e-5  # m
ENCODER_ANGLE = 1.534e-3  # rad


def _finite_nonneg(owner, name, v):
    v = float(v)
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{owner}.{name} must be finite and >= 0, got {v!r}")
    return v


@dataclass(frozen=True)
class Sensing:
    """What the controller measures: coordinates with Gaussian noise (standard deviations
    ``noise_position`` [m] on x_w, y_w, R and ``noise_angle`` [rad] on alpha, beta), then
    rounded to the encoder steps (0: not quantised); rates estimated from them by a
    backward difference low-passed with time constant ``tau_v`` [s] when
    ``estimate_rates`` (else the true rates)."""

    position_step: float = ENCODER_POSITION
    angle_step: float = ENCODER_ANGLE
    noise_position: float = 0.0
    noise_angle: float = 0.0
    estimate_rates: bool = True
    tau_v: float = 0.02

    def __post_init__(self):
        for n in ("position_step", "angle_step", "noise_position", "noise_angle"):
            object.__setattr__(self, n, _finite_nonneg("Sensing", n, getattr(self, n)))
        t = float(self.tau_v)
        if not (math.isfinite(t) and t > 0):
            raise ValueError(f"Sensing.tau_v must be finite and > 0, got {self.tau_v!r}")

    @property
    def noisy(self) -> bool:
        return self.noise_position > 0 or self.noise_angle > 0

    def sensor(self, ts: float, seed: int = 0, n: int = 1):
        """The sensor of one run at sample time ``ts``: a :class:`SensorRun` with its noise
        (``n`` rows; calls past them repeat the last) drawn from ``seed``."""
        return SensorRun(self, ts, seed, n)


class SensorRun:
    """A :class:`Sensing` in one run: a callable ``x -> measured x`` with its own noise
    table and estimator state (``reset()`` starts it again: the same noise, a fresh
    estimator). The compiled loop runs the same kernel on :meth:`kernel_params`,
    :meth:`kernel_state` and :meth:`table`, then hands the state back
    (:meth:`advance`)."""

    def __init__(self, sensing: Sensing, ts: float, seed: int = 0, n: int = 1):
        self.sensing = sensing
        self.ts = float(ts)
        s = sensing
        self.step = np.array([s.position_step, s.position_step, s.angle_step, s.angle_step,
                              s.position_step])
        self._p = np.concatenate([self.step, [self.ts, math.exp(-self.ts / s.tau_v),
                                              1.0 if s.estimate_rates else 0.0]])
        sd = np.array([s.noise_position, s.noise_position, s.noise_angle, s.noise_angle,
                       s.noise_position])
        self.noise = np.random.default_rng(seed).normal(0.0, 1.0, (max(int(n), 1), 5)) * sd
        self.reset()

    def reset(self) -> None:
        self.k = 0
        self._s = np.zeros(SK.MEASURE_STATE)

    def kernel_params(self) -> np.ndarray:
        return self._p

    def kernel_state(self) -> np.ndarray:
        return self._s.copy()

    def table(self, n: int):
        """(noise rows of the next ``n`` calls (n, 5), use_noise), for the compiled loop."""
        idx = np.minimum(self.k + np.arange(max(n, 1)), len(self.noise) - 1)
        return self.noise[idx], self.sensing.noisy

    def advance(self, n: int, state=None) -> None:
        """Count ``n`` calls made by the compiled loop, and take its estimator state."""
        self.k += int(n)
        if state is not None:
            self._s = np.array(state, dtype=float)

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        y = np.empty(10)
        SK.measure_law(self._p, self._s, self.noise[min(self.k, len(self.noise) - 1)],
                       self.sensing.noisy, x, y)
        self.k += 1
        return y


@dataclass(frozen=True)
class Drive:
    """Between the controller's saturated command and the crane: a delay of ``delay``
    whole samples, a first-order lag with time constant ``tau`` [s] (0: none), a slew
    limit ``slew`` [N/s] (inf: none). The sample time is the run's."""

    delay: int = 0
    tau: float = 0.0
    slew: float = math.inf

    def __post_init__(self):
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) \
                or not 0 <= int(self.delay) <= 1000:
            raise ValueError(f"Drive.delay must be a whole number of samples in [0, 1000], "
                             f"got {self.delay!r}")
        object.__setattr__(self, "delay", int(self.delay))
        object.__setattr__(self, "tau", _finite_nonneg("Drive", "tau", self.tau))
        s = float(self.slew)
        if not (s > 0) or math.isnan(s):
            raise ValueError(f"Drive.slew must be > 0 N/s (inf: none), got {self.slew!r}")
        object.__setattr__(self, "slew", s)

    @property
    def is_off(self) -> bool:
        return self.delay == 0 and self.tau == 0 and math.isinf(self.slew)

    @classmethod
    def from_delay(cls, seconds: float, ts: float, **kw) -> Drive:
        """A drive delaying by ``seconds`` (a whole number of samples of ``ts``)."""
        n = seconds / ts
        if not math.isfinite(n) or abs(n - round(n)) > 1e-6 or n < 0:
            raise ValueError(f"a delay of {seconds!r} s is not a whole number of samples of "
                             f"{ts!r} s")
        return cls(delay=int(round(n)), **kw)

    def kernel_params(self, ts: float) -> np.ndarray:
        a = math.exp(-ts / self.tau) if self.tau > 0 else 0.0
        return np.array([float(self.delay), a, self.slew * ts])

    def initial_state(self) -> np.ndarray:
        return np.zeros(SK.drive_state_size(self.delay))


@dataclass(frozen=True)
class Wind:
    """Wind on the payload: a steady horizontal force that leans the hanging payload by
    ``lean_deg`` [deg] (``F = M_c g tan(lean)``), blowing towards ``direction_deg`` (0: +X,
    90: +Y), with Dryden turbulence of intensity ``intensity`` (sigma_u / U) and length
    scale ``length`` [m] at mean speed ``speed`` [m/s] on top; and ``pushes``, tuples
    ``(t_start [s], duration [s], F_X [N], F_Y [N])``.

    The force follows the drag law on the gust speed, ``F(t) = F_s (1 + u(t)/U) |1 +
    u(t)/U|``, with ``u`` Dryden's longitudinal gust, the first-order spectrum
    ``sigma^2 (2 L / (pi U)) / (1 + (L w / U)^2)``, sampled exactly (an AR(1) process
    with pole ``exp(-U ts / L)``). The payload's own speed (about 0.3 m/s at most against a
    wind of several m/s) is left out of the relative speed."""

    lean_deg: float = 0.0
    direction_deg: float = 0.0
    intensity: float = 0.0
    length: float = 30.0
    speed: float = 5.0
    pushes: tuple = ()

    def __post_init__(self):
        for n in ("lean_deg", "direction_deg"):
            v = float(getattr(self, n))
            if not math.isfinite(v):
                raise ValueError(f"Wind.{n} must be finite, got {v!r}")
        if not abs(float(self.lean_deg)) < 45:
            raise ValueError(f"Wind.lean_deg must be in (-45, 45), got {self.lean_deg!r}")
        _finite_nonneg("Wind", "intensity", self.intensity)
        for n in ("length", "speed"):
            v = float(getattr(self, n))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Wind.{n} must be finite and > 0, got {v!r}")
        pushes = tuple(tuple(float(v) for v in p) for p in self.pushes)
        for p in pushes:
            if len(p) != 4 or not all(math.isfinite(v) for v in p) or p[1] <= 0:
                raise ValueError(f"Wind.pushes: each push is (t_start, duration > 0, F_X, F_Y)"
                                 f", got {p!r}")
        object.__setattr__(self, "pushes", pushes)

    @property
    def is_off(self) -> bool:
        return self.lean_deg == 0 and not self.pushes

    def force(self, params, n: int, ts: float, seed: int = 0) -> np.ndarray:
        """The payload force of ``n`` samples [N, world X, Y, Z] for the crane ``params``."""
        F = np.zeros((n, 3))
        Fs = params.M_c * params.g * math.tan(math.radians(self.lean_deg))
        if Fs != 0.0:
            g = np.ones(n)
            if self.intensity > 0:
                from scipy.signal import lfilter

                phi = math.exp(-self.speed * ts / self.length)
                rng = np.random.default_rng(seed)
                u_prev = rng.normal(0.0, self.intensity)  # stationary from the start
                e = rng.normal(0.0, 1.0, n)
                u, _ = lfilter([self.intensity * math.sqrt(1 - phi * phi)], [1.0, -phi], e,
                               zi=[phi * u_prev])
                g = 1.0 + u
            mag = Fs * g * np.abs(g)
            th = math.radians(self.direction_deg)
            F[:, 0] = mag * math.cos(th)
            F[:, 1] = mag * math.sin(th)
        t = np.arange(n) * ts
        for t0, dur, fx, fy in self.pushes:
            on = (t >= t0) & (t < t0 + dur)
            F[on, 0] += fx
            F[on, 1] += fy
        return F


@dataclass(frozen=True)
class Conditions:
    """The conditions of a run: sensing (None: the exact state), drive (None: the
    command applied as it is saturated), wind (None: still air)."""

    name: str = "custom"
    sensing: Sensing | None = None
    drive: Drive | None = None
    wind: Wind | None = None
    description: str = ""

    def with_(self, **changes) -> Conditions:
        return replace(self, **changes)

    def for_run(self, params, n: int, ts: float, seed: int = 0):
        """``(sensor, drive, payload_force)`` of one run of ``n`` samples: the arguments
        of :func:`cranectl.sim.loop.simulate` (each None where the conditions are ideal)."""
        sensor = self.sensing.sensor(ts, seed, n) if self.sensing is not None else None
        drive = self.drive if self.drive is not None and not self.drive.is_off else None
        F = self.wind.force(params, n, ts, seed + 7919) if self.wind is not None and \
            not self.wind.is_off else None
        return sensor, drive, F

    def summary(self) -> str:
        parts = []
        s = self.sensing
        if s is None:
            parts.append("exact state")
        else:
            parts.append(f"encoders {s.position_step * 1e3:g} mm / {s.angle_step * 1e3:g} mrad")
            if s.noisy:
                parts.append(f"noise {s.noise_position * 1e3:g} mm / {s.noise_angle * 1e3:g} mrad")
            parts.append(f"estimated rates (tau {s.tau_v * 1e3:g} ms)" if s.estimate_rates
                         else "true rates")
        d = self.drive
        if d is not None and not d.is_off:
            if d.delay:
                parts.append(f"delay {d.delay} samples")
            if d.tau:
                parts.append(f"drive lag {d.tau * 1e3:g} ms")
            if math.isfinite(d.slew):
                parts.append(f"slew {d.slew:g} N/s")
        w = self.wind
        if w is not None and not w.is_off:
            if w.lean_deg:
                parts.append(f"wind leaning the payload {w.lean_deg:g} deg"
                             + (f", Dryden turbulence {w.intensity:g}" if w.intensity else ""))
            if w.pushes:
                parts.append(f"{len(w.pushes)} push(es)")
        return ", ".join(parts)


#: The named conditions: ``ideal`` (exact state, no delay, still air), ``lab`` (the rig's
#: encoders, estimated rates), ``noisy`` (the robustness targets' sensing: encoders +
#: 0.5 mm / 2 mrad noise + estimated rates), ``noisy-delay`` (the same behind a 20 ms
#: command delay), ``industrial`` (the stated industrial set: 1 mm / 2 mrad noise,
#: rates estimated over 0.1 s (a slow crane's filter), 20 ms delay, 50 ms drive lag, a wind leaning the payload 1 deg with
#: Dryden turbulence of intensity 0.2).
PRESETS: dict[str, Conditions] = {
    "ideal": Conditions("ideal", description="the exact state, no delay, still air"),
    "lab": Conditions("lab", Sensing(), description="the lab rig's encoders, estimated rates"),
    "noisy": Conditions("noisy", Sensing(noise_position=5e-4, noise_angle=2e-3),
                        description="encoders + 0.5 mm / 2 mrad noise + estimated rates"),
    "noisy-delay": Conditions("noisy-delay", Sensing(noise_position=5e-4, noise_angle=2e-3),
                              Drive(delay=2),
                              description="the noisy sensing behind a 2-sample (20 ms at "
                                          "10 ms) command delay"),
    "industrial": Conditions("industrial", Sensing(noise_position=1e-3, noise_angle=2e-3,
                                                   tau_v=0.1),
                             Drive(delay=2, tau=0.05),
                             Wind(lean_deg=1.0, intensity=0.2, length=30.0, speed=5.0),
                             description="1 mm / 2 mrad noise, rates estimated over 0.1 s, "
                                         "20 ms delay, "
                                         "50 ms drive lag, steady wind (1 deg lean) with "
                                         "Dryden turbulence"),
}


def default_for(params) -> str:
    """The conditions a run on crane ``params`` gets when none are named: the lab rig's
    sensors (``lab``) on a crane whose line is under 2 m (the lab rigs, the rule the
    tuner's line ranges use), the stated industrial set (``industrial``) otherwise."""
    return "lab" if params.limits.R[1] <= 2.0 else "industrial"


def conditions(name_or_obj) -> Conditions:
    """A :class:`Conditions` from a preset name (or one given as it is)."""
    if isinstance(name_or_obj, Conditions):
        return name_or_obj
    if name_or_obj is None:
        return PRESETS["ideal"]
    key = str(name_or_obj).strip().lower()
    if key not in PRESETS:
        import difflib

        near = difflib.get_close_matches(key, list(PRESETS), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"unknown conditions {name_or_obj!r}{hint}; choose one of "
                         f"{', '.join(PRESETS)}")
    return PRESETS[key]


__all__ = ["Conditions", "Drive", "PRESETS", "Sensing", "SensorRun", "Wind", "conditions",
           "default_for"]
