"""The safety supervisor, between the controller and the rig.

Every control period the loop hands it the measurement (:meth:`Supervisor.check`),
then the controller's forces (:meth:`Supervisor.command`), and writes what it returns.
It enforces:

- **limits**: force per axis (clipped, counted) and force rate per axis (clipped);
  travel of the rail and the cart with a braking distance: when the axis moves
  towards an end and ``v^2 / (2 a_brake) + margin`` reaches it, the command on that
  axis is replaced by a braking force, so the axis decelerates *before* the end, not at
  it; a position beyond the travel, a line length outside its range or a swing angle
  beyond ``swing_max`` is a fault; a drive saturated for longer than
  ``saturation_time`` is a fault (overload);
- **plausibility of every measurement**: a non-finite value; a jump faster than the
  rig can move (``v_max`` per coordinate, plus two encoder steps); stale (repeated
  time stamp) or missing samples, tolerated ``max_stale`` in a row (the controller then
  sees the last good sample) and a fault beyond; a dead connection; an actuated axis
  pushed at ``stuck_force`` of its limit for ``stuck_time`` without its encoder
  changing (stuck encoder or jammed axis); a swing encoder that does not change for
  ``stuck_window`` s while its axis changes speed by more than the frozen angle explains
  (stuck angle encoder, below);
- **emergency stop** from :meth:`estop` (the API; the loop calls it on Ctrl-C and
  SIGTERM) and on any fault.

The **safe state**, latched until :meth:`reset`: the controller is frozen (its
``learning`` is switched off and it is no longer called, so nothing in it moves); the
horizontal drives brake, ``F = -k_brake v`` from the estimated velocity (zero force if
no valid measurement: friction and the rig's brakes stop it); the hoist holds the load
with the force it was holding it with (low-passed over the last ``hold_tau`` s) plus a
PD on the line length about where it was at the fault, so the load is never dropped.
Every fault and reset is logged with the time and cause (:attr:`events`, and the
optional ``log`` callable, e.g. a line in ``faults.log``).

Forces are in the package's convention [F_x, F_y, F_R] (F_R positive pays out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._layout import IA, IB, IR, IX, IY
from ..plant._params import Limits

_NAMES = ("x_w", "y_w", "alpha", "beta", "R")
_FORCES = ("F_x", "F_y", "F_R")


def _triple(name, v, positive=True):
    a = np.broadcast_to(np.asarray(v, dtype=float), 3).copy()
    if not np.all(np.isfinite(a)) or (positive and np.any(a <= 0)):
        raise ValueError(f"SafetyLimits.{name} must be finite and > 0 per axis, got {v!r}")
    return a


#: The crane the defaults of :class:`SafetyLimits` describe: the chapter's rig.
_CRANE = Limits()


@dataclass(frozen=True)
class SafetyLimits:
    """What the supervisor enforces; units in the field comments. Its force, travel and
    line limits are the crane's (:meth:`for_params`; the defaults: the chapter's rig,
    :class:`cranectl.plant.Limits`), tightened where asked, never wider: the supervisor
    is the last limit between the controller and the drives, and a config's own limits
    (:class:`cranectl.control.config.LimitsConfig`) act before it, inside them."""

    force_max: tuple[float, float, float] = _CRANE.u_max  # N per axis
    force_rate: tuple[float, float, float] = (4000.0, 4000.0, 4000.0)  # N/s per axis
    travel_x: tuple[float, float] = _CRANE.x  # m
    travel_y: tuple[float, float] = _CRANE.y  # m
    line: tuple[float, float] = _CRANE.R  # m, R
    swing_max: float = 0.35  # rad, |alpha|, |beta|
    brake_decel: float = 1.0  # m/s^2, deceleration the braking distance is planned with
    brake_margin: float = 0.02  # m, kept free before a travel end
    k_brake: float = 150.0  # N s/m, braking law on x and y (safe state and travel ends)
    v_max: tuple[float, ...] = (1.0, 1.0, 6.0, 6.0, 1.0)  # m/s, rad/s: plausible rates
    quantum: tuple[float, ...] = (1e-5, 1e-5, 1.534e-3, 1.534e-3, 1e-5)  # encoder steps
    max_stale: int = 3  # stale or missing samples in a row before a fault
    stuck_force: float = 0.6  # fraction of force_max
    stuck_time: float = 0.5  # s
    stuck_window: float = 2.0  # s a swing encoder may read one value while its axis ...
    stuck_dv: float = 0.1  # m/s ... changes speed by more than this beyond what it explains
    saturation_time: float = 3.0  # s
    hold_tau: float = 0.5  # s, low-pass of the hoist force held in the safe state
    kp_hold: float = 300.0  # N/m, hoist position hold in the safe state
    kd_hold: float = 60.0  # N s/m

    def __post_init__(self):
        _triple("force_max", self.force_max)
        _triple("force_rate", self.force_rate)
        for n in ("travel_x", "travel_y", "line"):
            lo, hi = getattr(self, n)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"SafetyLimits.{n} must be a finite range lo < hi, got {(lo, hi)!r}")
        for n in ("swing_max", "brake_decel", "k_brake", "stuck_time", "stuck_window", "stuck_dv",
                  "saturation_time", "hold_tau", "stuck_force"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SafetyLimits.{n} must be finite and > 0, got {v!r}")
        if not (isinstance(self.max_stale, int) and self.max_stale >= 0):
            raise ValueError(f"SafetyLimits.max_stale must be an integer >= 0, got {self.max_stale!r}")

    @classmethod
    def for_params(cls, params, **changes) -> SafetyLimits:
        """Limits from a crane's parameters: its force limits, travel and line range,
        with ``changes`` (which may only tighten them: :meth:`check_within`)."""
        lim = params.limits
        base = dict(force_max=tuple(lim.u_max), travel_x=tuple(lim.x), travel_y=tuple(lim.y),
                    line=tuple(lim.R))
        base.update(changes)
        out = cls(**base)
        out.check_within(params)
        return out

    def check_within(self, params) -> None:
        """Refuse (ValueError naming the value) limits wider than the crane ``params``
        allows: a force beyond its drives, a travel or line range beyond its own."""
        lim = params.limits
        for k, (a, b) in enumerate(zip(self.force_max, lim.u_max)):
            if a > b * (1 + 1e-9):
                raise ValueError(f"SafetyLimits.force_max[{k}] = {a:g} N is beyond the drive "
                                 f"of crane {params.name!r} ({b:g} N)")
        for n, (lo, hi), (clo, chi) in (("travel_x", self.travel_x, lim.x),
                                        ("travel_y", self.travel_y, lim.y),
                                        ("line", self.line, lim.R)):
            if lo < clo - 1e-12 or hi > chi + 1e-12:
                raise ValueError(f"SafetyLimits.{n} = ({lo:g}, {hi:g}) m is beyond crane "
                                 f"{params.name!r}'s ({clo:g}, {chi:g}) m")


@dataclass(frozen=True)
class Event:
    t: float  # s, loop time
    kind: str  # "fault", "estop", "reset", "stale"
    cause: str

    def __str__(self):
        return f"t={self.t:.3f} s {self.kind}: {self.cause}"


class Supervisor:
    """Checks measurements and commands, and holds the crane in the safe state on a
    fault. ``ts`` [s] is the control period; ``controller`` (optional) is frozen on a
    fault; ``log`` (optional) is called with each :class:`Event` as it happens."""

    RUN, SAFE = 0, 1

    def __init__(self, limits: SafetyLimits, ts: float, controller=None, log=None,
                 g: float = 9.81):
        self.limits = limits
        self.ts = float(ts)
        self.g = float(g)  # m/s^2, for the stuck swing-encoder check
        self.controller = controller
        self.log = log
        L = limits
        self._fmax = np.asarray(L.force_max, dtype=float)
        self._dfmax = np.asarray(L.force_rate, dtype=float) * self.ts
        self._vmax = np.asarray(L.v_max, dtype=float)
        self._quant = np.asarray(L.quantum, dtype=float)
        self._hold_a = math.exp(-self.ts / L.hold_tau)
        self.events: list[Event] = []
        self._estop: str | None = None
        self._learning = None
        self.mode = self.RUN
        self.fault_t = float("nan")
        self._u = np.zeros(3)
        self._u_last = np.zeros(3)
        self._q_last = np.full(5, np.nan)
        self._t_last = float("nan")
        self._stale = 0
        self._sat_since = np.full(3, np.nan)
        self._stuck_since = np.full(3, np.nan)
        self._q_changed = np.full(5, np.nan)  # coordinate value at its last change
        self._t_changed = np.full(5, np.nan)  # and the time of that change
        # positions of x_w, y_w over the last stuck_window (ring buffer, rig time stamps)
        self._win_n = max(3, int(round(limits.stuck_window / self.ts)) + 1)
        self._win = np.zeros((self._win_n, 3))  # t_meas, x_w, y_w
        self._win_i = 0
        self._win_count = 0
        self._F_hold = 0.0
        self._hold_init = False
        self._R_hold = float("nan")
        self.sat = np.zeros(3)  # 1 where the force limit clipped this sample
        self.intervened = np.zeros(3)  # 1 where a travel-end brake replaced the command

    # ---- state -----------------------------------------------------------------
    @property
    def faulted(self) -> bool:
        return self.mode == self.SAFE

    @property
    def cause(self) -> str | None:
        for e in reversed(self.events):
            if e.kind in ("fault", "estop"):
                return e.cause if self.faulted else None
        return None

    def _event(self, t, kind, cause):
        e = Event(float(t), kind, cause)
        self.events.append(e)
        if self.log is not None:
            try:
                self.log(e)
            except Exception:  # a broken log must not stop the supervisor
                pass

    def fault(self, t: float, cause: str, kind: str = "fault") -> None:
        """Enter the safe state now (latched); further faults are logged too."""
        self._event(t, kind, cause)
        if self.mode == self.SAFE:
            return
        self.mode = self.SAFE
        self.fault_t = float(t)
        q = self._q_last
        self._R_hold = q[IR] if math.isfinite(q[IR]) else float("nan")
        c = self.controller
        if c is not None and hasattr(c, "learning"):
            self._learning = c.learning
            c.learning = False

    def estop(self, cause: str = "API") -> None:
        """Request an emergency stop; taken at the next :meth:`check` (safe to call from
        a signal handler or another thread)."""
        self._estop = cause

    def reset(self, t: float) -> bool:
        """Leave the safe state (explicitly). Returns False, and stays safe, while the
        last measurement is not plausible."""
        if self.mode != self.SAFE:
            return True
        if not np.all(np.isfinite(self._q_last)) or self._stale > self.limits.max_stale:
            self._event(t, "reset", "refused: no plausible measurement")
            return False
        self.mode = self.RUN
        self._estop = None
        self._sat_since[:] = np.nan
        self._stuck_since[:] = np.nan
        c = self.controller
        if c is not None and self._learning is not None:
            c.learning = self._learning
        self._learning = None
        self._event(t, "reset", "explicit reset")
        return True

    # ---- measurements ----------------------------------------------------------
    def check(self, t: float, t_meas: float, q: np.ndarray, valid: bool) -> bool:
        """Judge one measurement (package coordinates ``q``, rig time stamp ``t_meas``).
        Returns True if ``q`` is fresh and plausible (usable, also in the safe state);
        False if it is to be replaced by the last good sample. Whether the controller
        may run is :attr:`faulted`."""
        if self._estop is not None:
            cause, self._estop = self._estop, None
            self.fault(t, f"emergency stop: {cause}", kind="estop")
        L = self.limits
        fresh = valid and not (t_meas == self._t_last)
        if not fresh:
            self._stale += 1
            if self._stale > L.max_stale and self.mode == self.RUN:
                what = "missing" if not valid else "stale (time stamp not advancing)"
                self.fault(t, f"{self._stale} samples in a row {what}")
            return False
        if not np.all(np.isfinite(q)):
            bad = [n for n, v in zip(_NAMES, q) if not math.isfinite(v)]
            self.fault(t, f"non-finite measurement of {', '.join(bad)}")
            self._stale += 1
            return False
        dt = t_meas - self._t_last if math.isfinite(self._t_last) else float("nan")
        if math.isfinite(dt):
            if dt <= 0:
                self.fault(t, f"rig time stamp went backwards ({self._t_last:.6f} -> {t_meas:.6f} s)")
                return False
            jump = np.abs(q - self._q_last)
            allowed = self._vmax * dt + 2 * self._quant
            if np.any(jump > allowed):
                i = int(np.argmax(jump - allowed))
                self.fault(t, f"implausible jump of {_NAMES[i]} by {jump[i]:.4g} in {dt * 1e3:.1f} ms "
                              f"(faster than {self._vmax[i]:g}/s)")
                return False
        self._stale = 0
        self._t_last = t_meas
        # stuck detection bookkeeping
        for i in range(5):
            if q[i] != self._q_changed[i]:
                self._q_changed[i] = q[i]
                self._t_changed[i] = t
        w = self._win[self._win_i]
        w[0], w[1], w[2] = t_meas, q[IX], q[IY]
        self._win_i = (self._win_i + 1) % self._win_n
        self._win_count += 1
        self._q_last[:] = q
        if self.mode == self.RUN:
            self._check_ranges(t, q)
        return True

    def _check_ranges(self, t, q):
        L = self.limits
        for i, (lo, hi) in ((IX, L.travel_x), (IY, L.travel_y)):
            if not lo <= q[i] <= hi:
                self.fault(t, f"{_NAMES[i]}={q[i]:.4f} m beyond travel [{lo}, {hi}]")
                return
        if not L.line[0] <= q[IR] <= L.line[1]:
            self.fault(t, f"line length R={q[IR]:.4f} m outside [{L.line[0]}, {L.line[1]}]")
            return
        for i in (IA, IB):
            if abs(q[i]) > L.swing_max:
                self.fault(t, f"swing {_NAMES[i]}={math.degrees(q[i]):.1f} deg beyond "
                              f"{math.degrees(L.swing_max):.1f} deg")
                return
        if self._win_count >= self._win_n:
            self._check_swing_encoders(t, q)

    def _check_swing_encoders(self, t, q):
        """A swing encoder is stuck if it read one value ``a0`` over the whole window while
        its axis changed speed by more than that angle explains.

        Why: the rope is the only horizontal force on the payload, so its acceleration is
        ``-g tan(a)`` (alpha for x, beta for y, the package's convention). Averaged over a
        window of a pendulum period or more, the trolley's speed changes as the payload's
        does, so an angle frozen at ``a0`` for the window allows a change of speed
        between the window's halves of ``-g tan(a0) W / 2``; a trolley speeding up or slowing
        down by ``stuck_dv`` more than that must have moved the encoder. Travel at constant
        speed (any distance) and the slow sweep of a circle, whose swing stays within an
        encoder step, are not faults."""
        L = self.limits
        n, i0 = self._win_n, self._win_i  # i0: the oldest sample
        old, mid, new = self._win[i0], self._win[(i0 + n // 2) % n], self._win[(i0 - 1) % n]
        if not (new[0] > mid[0] > old[0]):
            return
        span = new[0] - old[0]
        for ang, col in ((IA, 1), (IB, 2)):
            if t - self._t_changed[ang] < L.stuck_window:
                continue
            dv = (new[col] - mid[col]) / (new[0] - mid[0]) - (mid[col] - old[col]) / (mid[0] - old[0])
            explained = -self.g * math.tan(q[ang]) * span / 2
            if abs(dv - explained) > L.stuck_dv:
                axis = _NAMES[IX if ang == IA else IY]
                self.fault(t, f"{_NAMES[ang]} encoder stuck: {q[ang]:.4f} rad for "
                              f"{t - self._t_changed[ang]:.1f} s while {axis} changed speed by "
                              f"{dv:+.3f} m/s ({explained:+.3f} m/s explained)")
                return

    # ---- commands --------------------------------------------------------------
    def command(self, t: float, u_ctrl, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The forces to write this period: ``u_ctrl`` limited (RUN) or the safe-state
        law (SAFE). ``q``, ``v``: last good coordinates and estimated velocities (5,)."""
        L = self.limits
        u = self._u
        have = bool(np.all(np.isfinite(q)) and np.all(np.isfinite(v)))
        if self.mode == self.RUN:
            uc = np.asarray(u_ctrl, dtype=float)
            if uc.shape != (3,) or not np.all(np.isfinite(uc)):
                from ..sim.checks import _one_line

                self.fault(t, "controller returned non-finite or ill-shaped forces "
                              + _one_line(uc))
            else:
                u[:] = uc
        if self.mode == self.SAFE:
            self._safe_law(u, q, v, have)
        # force limit (counted), then travel-end braking, then the rate limit
        self.sat[:] = np.abs(u) > self._fmax
        np.clip(u, -self._fmax, self._fmax, out=u)
        self.intervened[:] = 0.0
        if have:
            for k, (i, (lo, hi)) in enumerate(((IX, L.travel_x), (IY, L.travel_y))):
                p, vel = q[i], v[i]
                d = vel * vel / (2 * L.brake_decel) + L.brake_margin
                brake = -L.k_brake * vel
                if vel > 0 and p + d >= hi and u[k] > brake:
                    u[k] = max(brake, -self._fmax[k])
                    self.intervened[k] = 1.0
                elif vel < 0 and p - d <= lo and u[k] < brake:
                    u[k] = min(brake, self._fmax[k])
                    self.intervened[k] = 1.0
        du = u - self._u_last
        np.clip(du, -self._dfmax, self._dfmax, out=du)
        u[:] = self._u_last + du
        self._u_last[:] = u
        if self.mode == self.RUN:
            if self._hold_init:
                self._F_hold = self._hold_a * self._F_hold + (1 - self._hold_a) * u[2]
            else:
                self._F_hold, self._hold_init = u[2], True
            self._check_drives(t, q, have)
        return u

    def _safe_law(self, u, q, v, have):
        L = self.limits
        if have:
            u[0] = -L.k_brake * v[IX]
            u[1] = -L.k_brake * v[IY]
            if not math.isfinite(self._R_hold):
                self._R_hold = q[IR]
            u[2] = self._F_hold - L.kp_hold * (q[IR] - self._R_hold) - L.kd_hold * v[IR]
        else:
            u[0] = u[1] = 0.0
            u[2] = self._F_hold

    def _check_drives(self, t, q, have):
        L = self.limits
        for k, i in enumerate((IX, IY, IR)):
            if self.mode != self.RUN:
                return
            if self.sat[k]:
                if not math.isfinite(self._sat_since[k]):
                    self._sat_since[k] = t
                elif t - self._sat_since[k] >= L.saturation_time:
                    self.fault(t, f"{_FORCES[k]} saturated at {self._fmax[k]:g} N for "
                                  f"{t - self._sat_since[k]:.2f} s (overload)")
                    return
            else:
                self._sat_since[k] = np.nan
            # the hoist holds a load at rest with a large force: stuck detection on x, y only
            if have and k < 2 and abs(self._u_last[k]) >= L.stuck_force * self._fmax[k]:
                if not math.isfinite(self._stuck_since[k]):
                    self._stuck_since[k] = t
                quiet = t - max(self._stuck_since[k], self._t_changed[i])
                if quiet >= L.stuck_time:
                    self.fault(t, f"{_NAMES[i]} encoder stuck or axis jammed: |{_FORCES[k]}| >= "
                                  f"{L.stuck_force * self._fmax[k]:.1f} N for {quiet:.2f} s "
                                  f"with no encoder change")
                    return
            else:
                self._stuck_since[k] = np.nan
