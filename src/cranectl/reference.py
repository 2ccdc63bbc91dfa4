"""Reference trajectories. Each returns, at time t, the desired position, velocity and
acceleration of all five coordinates (the angles' references are zero)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from ._layout import IR, IX, IY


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


def _smooth_speed(t, T_in, T_end, T_out):
    """Speed profile s(t) in [0, 1] that rises from 0 to 1 over [0, T_in] and falls to 0
    over [T_end - T_out, T_end] with the quintic smoothstep (continuous acceleration),
    and its integral S(t) and derivative s'(t)."""

    def rise(tt, T):  # smoothstep value, integral, derivative on [0, T]
        if T <= 0:
            return (1.0, tt, 0.0) if tt >= 0 else (0.0, 0.0, 0.0)
        u = min(max(tt / T, 0.0), 1.0)
        val = u**3 * (10 - 15 * u + 6 * u * u)
        integ = T * (u**4 * (2.5 - 3 * u + u * u)) + max(tt - T, 0.0)
        der = 30 * u * u * (1 - u) ** 2 / T if 0 < u < 1 else 0.0
        return val, integ, der

    v1, i1, d1 = rise(t, T_in)
    if T_end is None or t <= T_end - T_out:
        return v1, i1, d1
    # past the start of the ramp-out: subtract a rising profile started at T_end - T_out
    t0 = T_end - T_out
    v2, i2, d2 = rise(t - t0, T_out)
    return v1 - v2, i1 - i2, d1 - d2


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

    def __call__(self, t: float) -> RefSample:
        s, S, ds = _smooth_speed(t, self.ramp_in, self.t_stop, self.ramp_out)
        if self.t_stop is not None and t >= self.t_stop:
            s, ds = 0.0, 0.0
            _, S, _ = _smooth_speed(self.t_stop, self.ramp_in, self.t_stop, self.ramp_out)
        ph, w, dw = self.omega * S, self.omega * s, self.omega * ds
        A = self.radius
        sp, cp = math.sin(ph), math.cos(ph)
        q = np.zeros(5)
        qd = np.zeros(5)
        qdd = np.zeros(5)
        q[IX], q[IY], q[IR] = self.center[0] + A * sp, self.center[1] + A * cp, self.R_d
        qd[IX], qd[IY] = A * cp * w, -A * sp * w
        qdd[IX] = A * (cp * dw - sp * w * w)
        qdd[IY] = A * (-sp * dw - cp * w * w)
        return RefSample(q, qd, qdd)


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

    def __call__(self, t: float) -> RefSample:
        T = self.duration
        u = min(max((t - self.t0) / T, 0.0), 1.0)
        s = u**3 * (10 - 15 * u + 6 * u * u)
        inside = 0.0 < u < 1.0
        ds = 30 * u * u * (1 - u) ** 2 / T if inside else 0.0
        dds = 60 * u * (1 - 3 * u + 2 * u * u) / T**2 if inside else 0.0
        a, b = np.array(self.start), np.array(self.goal)
        q = np.zeros(5)
        qd = np.zeros(5)
        qdd = np.zeros(5)
        idx = [IX, IY, IR]
        q[idx] = a + (b - a) * s
        qd[idx] = (b - a) * ds
        qdd[idx] = (b - a) * dds
        return RefSample(q, qd, qdd)


TRAJECTORIES = {
    "circle": lambda R_d=0.6: Circle(R_d=R_d),
    "circle-smooth": lambda R_d=0.6: Circle(R_d=R_d, ramp_in=5.0, laps=3, ramp_out=10.0),
    "p2p": lambda R_d=0.6: PointToPoint(start=(0.0, 0.0, R_d), goal=(0.4, 0.3, R_d - 0.2)),
}
