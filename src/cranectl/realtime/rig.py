"""The Rig interface, the simulated crane stepped in real time, and a hardware adapter.

A rig speaks its own language: it reports a :class:`Measurement` (time stamp and the
five coordinates ``x_w, y_w, alpha_I, beta_I, R`` in the InTeCo manual's angle
convention: the hanging payload reads ``alpha_I = pi/2, beta_I = 0``) and takes a
command of one normalised PWM value per axis in ``[-1, 1]`` (``pwm_R`` positive winds
the line up, as the manual's force). The loop converts at this boundary and nowhere
else: :func:`measurement_to_q` maps a measurement to the package's coordinates with
:func:`cranectl.plant.from_manual_angles`, and :class:`cranectl.realtime.wrappers.ForcePWM`
maps the package's forces [N] to PWM at the rig's full scale.

Three rigs implement the interface:

- :class:`SimRig`: the simulated crane in this process, advanced to the wall clock at
  every read and write (the plant runs in continuous time, the command is held
  between writes, as a drive holds its PWM);
- :class:`cranectl.realtime.client.ModbusRig`: a simulated rig in another process
  (``cranectl rig serve``) over Modbus TCP;
- :class:`HardwareRig`: the adapter a user fills in for their own I/O board or PLC.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._layout import IA, IB, IR, NX
from ..plant import CraneModel, CraneParams, from_manual_angles, preset, to_manual_angles

#: Version of the rig protocol (the register map of :mod:`cranectl.realtime.server`).
PROTOCOL_VERSION = 1


class RigError(RuntimeError):
    """The rig cannot be reached or refused a request (a dead connection, a timeout)."""


class RigMismatch(ValueError):
    """The rig's reported configuration does not match what the loop expects."""


@dataclass(frozen=True)
class RigInfo:
    """What a rig reports about itself; the loop refuses a rig that disagrees."""

    name: str  # what it is ("sim", "modbus://127.0.0.1:5020", ...)
    preset: str  # parameter preset the rig was built for (a real rig: its model name)
    ts: float  # s, sample time the rig is configured for
    full_scale: tuple[float, float, float]  # N, drive force at PWM = 1 per axis
    protocol: int = PROTOCOL_VERSION

    def check(self, preset: str | None = None, ts: float | None = None,
              protocol: int = PROTOCOL_VERSION) -> None:
        """Raise :class:`RigMismatch` (one line, naming both values) on a mismatch."""
        if protocol != self.protocol:
            raise RigMismatch(f"rig {self.name} speaks protocol version {self.protocol}, "
                              f"this client speaks {protocol}")
        if preset is not None and preset != self.preset:
            raise RigMismatch(f"rig {self.name} is configured for preset {self.preset!r}, "
                              f"the loop for {preset!r}")
        if ts is not None and abs(ts - self.ts) > 1e-9 * max(ts, self.ts):
            raise RigMismatch(f"rig {self.name} is configured for sample time {self.ts} s, "
                              f"the loop runs at {ts} s")


@dataclass
class Measurement:
    """One sample from a rig, in the rig's angle convention.

    ``q_rig`` = [x_w, y_w, alpha_I, beta_I, R] [m, rad]; ``t`` is the rig's own time
    stamp [s] (a stale sample repeats it); ``valid`` is False when the rig delivered
    nothing this cycle (a missing sample; ``q_rig`` then holds the last values).
    """

    t: float = float("nan")
    q_rig: np.ndarray = field(default_factory=lambda: np.full(5, np.nan))
    valid: bool = False


def measurement_to_q(m: Measurement, out: np.ndarray) -> np.ndarray:
    """The package's coordinates [x_w, y_w, alpha, beta, R] from a rig measurement,
    written into ``out`` (5,)."""
    qr = m.q_rig
    a, b = from_manual_angles(qr[2], qr[3])
    out[0], out[1], out[IA], out[IB], out[IR] = qr[0], qr[1], a, b, qr[4]
    return out


def q_to_rig(q: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The rig's [x_w, y_w, alpha_I, beta_I, R] from the package's coordinates."""
    aI, bI = to_manual_angles(q[IA], q[IB])
    out[0], out[1], out[2], out[3], out[4] = q[0], q[1], aI, bI, q[IR]
    return out


class Rig:
    """The interface every rig implements (and every wrapper passes through).

    ``read()`` returns the latest :class:`Measurement` (it may raise :class:`RigError`
    on a dead connection); ``write(cmd, safe=False)`` sends one command per axis in the
    rig's units (PWM in [-1, 1], ``pwm_R`` positive winds up); ``safe`` tells the rig
    that the supervisor holds it in the safe state; ``close()`` releases it.
    """

    info: RigInfo

    def read(self) -> Measurement:
        raise NotImplementedError

    def write(self, cmd: np.ndarray, safe: bool = False) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SimCrane:
    """The crane model advanced in continuous time with the PWM command held.

    ``advance_to(t)`` integrates with RK4 in steps of at most ``h`` up to time ``t``
    (the last step shortened to land on ``t`` exactly). The drives turn PWM into force
    at ``full_scale`` N per axis, times ``drive_gain`` (1 = healthy; less models a
    weak or jammed drive). Used by :class:`SimRig` and by the rig server.
    """

    def __init__(self, params: CraneParams | str = "chapter", x0=None, h: float = 1e-3,
                 full_scale=None):
        self.params = preset(params) if isinstance(params, str) else params
        self.model = CraneModel(self.params)
        self.h = float(h)
        fs = self.params.limits.u_max if full_scale is None else full_scale
        self.full_scale = np.broadcast_to(np.asarray(fs, dtype=float), 3).copy()
        if not np.all(np.isfinite(self.full_scale) & (self.full_scale > 0)):
            raise ValueError(f"full_scale must be three finite positive forces, got {fs!r}")
        self.drive_gain = np.ones(3)
        self.reset(x0)
        self.model.step(self.x, np.zeros(3), self.h, 1)  # compile the plant now, not mid-run

    def reset(self, x0=None) -> None:
        x = np.zeros(NX)
        x[IR] = 0.6 if x0 is None else 0.0
        if x0 is not None:
            x = np.array(x0, dtype=float)
            if x.shape != (NX,) or not np.all(np.isfinite(x)) or x[IR] <= 0:
                raise ValueError(f"x0 must be {NX} finite numbers with R > 0, got {x0!r}")
        self.x = x
        self.t = 0.0
        self.pwm = np.zeros(3)
        self.drive_gain[:] = 1.0

    def force(self) -> np.ndarray:
        """The force the drives apply now, in the package's convention [F_x, F_y, F_R]."""
        f = self.pwm * self.full_scale * self.drive_gain
        return np.array([f[0], f[1], -f[2]])  # pwm_R winds up: F_R (pays out) is minus

    def advance_to(self, t: float) -> None:
        dt = t - self.t
        if dt <= 0:
            return
        u = self.force()
        n = int(dt / self.h)
        if n:
            self.x = self.model.step(self.x, u, self.h, n)
        rest = dt - n * self.h
        if rest > 1e-12:
            self.x = self.model.step(self.x, u, rest, 1)
        self.t = t

    def set_payload_mass(self, m: float) -> None:
        """A sudden change of payload mass (the state is kept)."""
        if not (math.isfinite(m) and m > 0):
            raise ValueError(f"payload mass must be > 0 kg, got {m!r}")
        self.params = self.params.replace(M_c=float(m))
        self.model = CraneModel(self.params)

    def push(self, impulse) -> None:
        """An impulsive push on the payload, ``impulse`` = world [J_x, J_y, J_z] [N s]:
        the velocities jump by M(q)^-1 J(q)^T impulse, J the payload position's Jacobian
        (p = (x_w + R cb sa, y_w + R sb, -R cb ca))."""
        q = self.x[:5]
        sa, ca, sb, cb, R = math.sin(q[IA]), math.cos(q[IA]), math.sin(q[IB]), math.cos(q[IB]), q[IR]
        J = np.array([
            [1.0, 0.0, R * cb * ca, -R * sb * sa, cb * sa],
            [0.0, 1.0, 0.0, R * cb, sb],
            [0.0, 0.0, R * cb * sa, R * sb * ca, -cb * ca],
        ])
        dq = np.linalg.solve(self.model.mass_matrix(q), J.T @ np.asarray(impulse, dtype=float))
        self.x = self.x.copy()
        self.x[5:] += dq

    def q_rig(self, out: np.ndarray) -> np.ndarray:
        return q_to_rig(self.x[:5], out)


class SimRig(Rig):
    """The simulated crane stepped in real time in this process.

    Every read and write first advances the plant to the wall clock (``clock``, default
    :func:`time.perf_counter`, counted from construction), so the plant runs in real
    time whatever the loop does; the command is held between writes. Measurements are
    exact; wrap the rig in :class:`cranectl.realtime.wrappers.Quantise` for encoders.
    """

    def __init__(self, params: CraneParams | str = "chapter", ts: float = 0.01, x0=None,
                 h: float = 1e-3, full_scale=None, clock=time.perf_counter):
        self.crane = SimCrane(params, x0=x0, h=h, full_scale=full_scale)
        self.clock = clock
        self._t0 = clock()
        self._m = Measurement()
        self.info = RigInfo("sim", self.crane.params.name, float(ts),
                            tuple(float(v) for v in self.crane.full_scale))

    def now(self) -> float:
        return self.clock() - self._t0

    def start(self) -> None:
        """Restart the rig's clock (the plant does not move while nobody runs it)."""
        self._t0 = self.clock() - self.crane.t

    def read(self) -> Measurement:
        self.crane.advance_to(self.now())
        self._m.t = self.crane.t
        self.crane.q_rig(self._m.q_rig)
        self._m.valid = True
        return self._m

    def write(self, cmd, safe: bool = False) -> None:
        cmd = np.asarray(cmd, dtype=float)
        if cmd.shape != (3,) or not np.all(np.isfinite(cmd)) or np.any(np.abs(cmd) > 1.0):
            raise ValueError(f"PWM command must be three finite values in [-1, 1], got {cmd!r}")
        self.crane.advance_to(self.now())
        self.crane.pwm[:] = cmd


class HardwareRig(Rig):
    """The adapter for your own rig: fill in the four methods below.

    What each must do, for the loop and the supervisor to work unchanged:

    - ``__init__``: open the I/O board or the PLC connection; set ``self.info`` to a
      :class:`RigInfo` with the rig's name, its preset (the CraneParams name you run the
      controller for), the sample time its driver is configured for and the drive force
      at PWM = 1 per axis (model.md: about 34 N on the InTeCo rig).
    - ``read``: return a :class:`Measurement` with the rig's own time stamp [s] and
      ``q_rig = [x_w, y_w, alpha_I, beta_I, R]`` in metres and radians in the manual's
      convention (hanging payload: alpha_I = pi/2). Convert encoder counts here: the
      InTeCo rig counts positions from one end of the rails, so subtract the centre of
      travel; angles are counts * 2 pi / 4096. Repeat the last time stamp if no new
      sample arrived (the supervisor counts stale samples); raise :class:`RigError`
      if the board does not answer.
    - ``write``: send ``cmd`` = [pwm_x, pwm_y, pwm_R] in [-1, 1] (``pwm_R`` positive
      winds up); when ``safe`` is True the supervisor is holding the crane: engage the
      rig's brakes if it has any.
    - ``close``: write zero PWM and release the board.

    Until filled in, every method raises :class:`NotImplementedError`.
    """

    def __init__(self, *args, **kwargs):
        raise NotImplementedError(
            "HardwareRig is a template: copy it and fill in __init__, read, write and close "
            "for your I/O board (see its docstring)")

    def read(self) -> Measurement:
        raise NotImplementedError("HardwareRig.read: return the rig's Measurement")

    def write(self, cmd, safe: bool = False) -> None:
        raise NotImplementedError("HardwareRig.write: send PWM [-1, 1] per axis")

    def close(self) -> None:
        raise NotImplementedError("HardwareRig.close: zero the PWM and release the board")
