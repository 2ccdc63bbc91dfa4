"""Composable actuator and sensor wrappers at the rig boundary (as Gymnasium wraps
actions and observations): each wraps a :class:`~cranectl.realtime.rig.Rig` and is one.

Actuator side (``write``):

- :class:`ForcePWM`: the package's forces ``[F_x, F_y, F_R]`` [N] (F_R positive pays
  out) to the rig's PWM in [-1, 1] at its full scale (``pwm_R`` positive winds up); the
  outermost actuator wrapper, since the loop speaks newtons;
- :class:`Saturate`: clip the command to ``[-limit, limit]`` per axis (in the units of
  the rig below it), counting the samples it clipped;
- :class:`RateLimit`: limit the change of the command per sample;
- :class:`TransportDelay`: hold commands back ``steps`` samples (and, with
  ``measurements=True``, measurements too).

Sensor side (``read``):

- :class:`Quantise`: encoder quantisation of positions and angles (defaults: 10 um,
  1.534e-3 rad, model.md's 4096 pulses per revolution);
- :class:`Noise`: white Gaussian noise, seeded (two runs with one seed agree).

Velocities are not measured: the loop estimates them from the coordinates with
:class:`cranectl.control.VelocityEstimator`, as a controller on the rig does.

A typical simulated rig with the real one's imperfections::

    rig = ForcePWM(Quantise(SimRig("inteco")))
"""

from __future__ import annotations

import collections
import math

import numpy as np

from .rig import Measurement, Rig


def _pos(name, v):
    a = np.broadcast_to(np.asarray(v, dtype=float), 3).copy()
    if not np.all(np.isfinite(a) & (a > 0)):
        raise ValueError(f"{name} must be finite and > 0 per axis, got {v!r}")
    return a


class RigWrapper(Rig):
    """Pass everything through to ``rig``; subclasses override read and/or write."""

    def __init__(self, rig: Rig):
        self.rig = rig

    @property
    def info(self):
        return self.rig.info

    @property
    def unwrapped(self) -> Rig:
        r = self.rig
        while isinstance(r, RigWrapper):
            r = r.rig
        return r

    def read(self) -> Measurement:
        return self.rig.read()

    def write(self, cmd, safe: bool = False) -> None:
        self.rig.write(cmd, safe)

    def close(self) -> None:
        self.rig.close()


class ForcePWM(RigWrapper):
    """Forces [N] in the package's convention -> PWM in the rig's, at ``full_scale``
    newtons per axis (default: the rig's reported full scale). A force beyond full
    scale is clipped to PWM = +-1 and counted in ``clipped`` (never silently)."""

    def __init__(self, rig: Rig, full_scale=None):
        super().__init__(rig)
        self.full_scale = _pos("ForcePWM full_scale",
                               rig.info.full_scale if full_scale is None else full_scale)
        self._pwm = np.zeros(3)
        self.clipped = np.zeros(3, dtype=np.int64)

    def write(self, force, safe: bool = False) -> None:
        p = self._pwm
        np.divide(force, self.full_scale, out=p)
        p[2] = -p[2]  # F_R pays out; pwm_R winds up
        over = np.abs(p) > 1.0
        if over.any():
            self.clipped += over
            np.clip(p, -1.0, 1.0, out=p)
        self.rig.write(p, safe)


class Saturate(RigWrapper):
    """Clip the command at ``limit`` per axis; ``clipped`` counts clipped samples."""

    def __init__(self, rig: Rig, limit=1.0):
        super().__init__(rig)
        self.limit = _pos("Saturate limit", limit)
        self._c = np.zeros(3)
        self.clipped = np.zeros(3, dtype=np.int64)

    def write(self, cmd, safe: bool = False) -> None:
        self.clipped += np.abs(cmd) > self.limit
        np.clip(cmd, -self.limit, self.limit, out=self._c)
        self.rig.write(self._c, safe)


class RateLimit(RigWrapper):
    """Change of the command limited to ``max_step`` per sample and axis (a force-rate
    limit of ``max_step / ts`` in the command's units per second)."""

    def __init__(self, rig: Rig, max_step):
        super().__init__(rig)
        self.max_step = _pos("RateLimit max_step", max_step)
        self._last = np.zeros(3)
        self.limited = np.zeros(3, dtype=np.int64)

    def write(self, cmd, safe: bool = False) -> None:
        d = np.asarray(cmd, dtype=float) - self._last
        self.limited += np.abs(d) > self.max_step
        np.clip(d, -self.max_step, self.max_step, out=d)
        self._last += d
        self.rig.write(self._last, safe)


class TransportDelay(RigWrapper):
    """Commands reach the rig ``steps`` samples late (zeros until then); with
    ``measurements=True`` measurements reach the loop ``steps`` samples late too."""

    def __init__(self, rig: Rig, steps: int = 1, measurements: bool = False):
        super().__init__(rig)
        if not (isinstance(steps, int) and steps >= 0):
            raise ValueError(f"TransportDelay steps must be an integer >= 0, got {steps!r}")
        self.steps = steps
        self._cmd = collections.deque([np.zeros(3) for _ in range(steps)])
        self._meas = collections.deque() if measurements else None

    def write(self, cmd, safe: bool = False) -> None:
        if self.steps == 0:
            self.rig.write(cmd, safe)
            return
        self._cmd.append(np.array(cmd, dtype=float))
        self.rig.write(self._cmd.popleft(), safe)

    def read(self) -> Measurement:
        m = self.rig.read()
        if self._meas is None or self.steps == 0:
            return m
        self._meas.append(Measurement(m.t, m.q_rig.copy(), m.valid))
        if len(self._meas) <= self.steps:
            first = self._meas[0]
            return Measurement(first.t, first.q_rig.copy(), False)
        return self._meas.popleft()


class Quantise(RigWrapper):
    """Encoder quantisation: positions (x_w, y_w, R) to ``position`` [m], angles to
    ``angle`` [rad], both about the hanging position (alpha_I about pi/2)."""

    def __init__(self, rig: Rig, position: float = 1e-5, angle: float = 1.534e-3):
        super().__init__(rig)
        if not (math.isfinite(position) and position > 0 and math.isfinite(angle) and angle > 0):
            raise ValueError(f"quantisation steps must be finite and > 0, got {position!r}, {angle!r}")
        self.step = np.array([position, position, angle, angle, position])
        self._zero = np.array([0.0, 0.0, math.pi / 2, 0.0, 0.0])
        self._m = Measurement()

    def read(self) -> Measurement:
        m = self.rig.read()
        q = self._m.q_rig
        np.subtract(m.q_rig, self._zero, out=q)
        np.divide(q, self.step, out=q)
        np.round(q, out=q)
        q *= self.step
        q += self._zero
        self._m.t, self._m.valid = m.t, m.valid
        return self._m


class Noise(RigWrapper):
    """White Gaussian measurement noise: ``position`` [m] and ``angle`` [rad] standard
    deviations, from a generator seeded ``seed``."""

    def __init__(self, rig: Rig, position: float = 1e-4, angle: float = 1e-3, seed: int = 0):
        super().__init__(rig)
        if not (position >= 0 and angle >= 0 and math.isfinite(position) and math.isfinite(angle)):
            raise ValueError(f"noise levels must be finite and >= 0, got {position!r}, {angle!r}")
        self.sigma = np.array([position, position, angle, angle, position])
        self.rng = np.random.default_rng(seed)
        self._m = Measurement()
        self._n = np.zeros(5)

    def read(self) -> Measurement:
        m = self.rig.read()
        self.rng.standard_normal(out=self._n)
        np.multiply(self._n, self.sigma, out=self._m.q_rig)
        self._m.q_rig += m.q_rig
        self._m.t, self._m.valid = m.t, m.valid
        return self._m
