"""Physical parameters of the crane, as frozen dataclasses, and the named presets.

Force sign convention (written down once): the control vector acting on the plant is
``u = [F_x, F_y, F_R]`` and enters the model (eq. 4.1) as the generalised force
``tau = [F_x, F_y, 0, 0, F_R]``. ``F_R`` is the force *along increasing R*: positive
pays the line out, so holding a payload of mass ``M_c`` needs ``F_R = -M_c g``.
The InTeCo manual takes its force positive when the line winds up; its
``F_R`` is minus ours (see :func:`cranectl.plant.to_manual_force`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np


def _check_positive(obj, names):
    for n in names:
        v = getattr(obj, n)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{type(obj).__name__}.{n} must be a finite positive number, got {v!r}")


def _check_nonneg(obj, names):
    for n in names:
        v = getattr(obj, n)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{type(obj).__name__}.{n} must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class Friction:
    """Coulomb plus viscous friction per actuated axis: ``T = f_c sign(v) + f_v v``.

    The sign function is smoothed as ``tanh(v / v_eps)``: a stated width, so that the
    dynamics stay Lipschitz and a fixed-step integration converges as the step shrinks
    (see the step-convergence test). Below ``v_eps`` the axis behaves as if stuck
    behind a steep viscous slope ``f_c / v_eps``.
    """

    fc_x: float = 5.0  # N, rail
    fv_x: float = 100.0  # N s/m, rail
    fc_y: float = 7.5  # N, cart
    fv_y: float = 82.0  # N s/m, cart
    fc_R: float = 10.0  # N, lift-line
    fv_R: float = 75.0  # N s/m, lift-line
    v_eps: float = 0.01  # m/s, width of the smoothed sign
    #: N s/m, damping of the swing (rope and air): a force ``-c_swing v_rel`` on the
    #: payload, ``v_rel`` its velocity relative to the cart at a fixed line length, so the
    #: small swing decays as ``exp(-c_swing t / (2 M_c))`` whatever the line
    c_swing: float = 0.0

    def __post_init__(self):
        _check_nonneg(self, ("fc_x", "fv_x", "fc_y", "fv_y", "fc_R", "fv_R", "c_swing"))
        _check_positive(self, ("v_eps",))

    @classmethod
    def off(cls) -> Friction:
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def coulomb(self) -> np.ndarray:
        """Coulomb levels of (x_w, y_w, R) [N]."""
        return np.array([self.fc_x, self.fc_y, self.fc_R])

    @property
    def viscous(self) -> np.ndarray:
        """Viscous coefficients of (x_w, y_w, R) [N s/m]."""
        return np.array([self.fv_x, self.fv_y, self.fv_R])

    @property
    def is_off(self) -> bool:
        return not (self.coulomb.any() or self.viscous.any() or self.c_swing)


@dataclass(frozen=True)
class Limits:
    """Travel and actuator limits. A state outside ``[lo - margin, hi + margin]`` ends a
    simulation as diverged; forces are saturated at ``u_max`` (and the time at
    saturation is logged, never hidden)."""

    x: tuple[float, float] = (-0.75, 0.75)  # m, rail travel
    y: tuple[float, float] = (-0.75, 0.75)  # m, cart travel
    R: tuple[float, float] = (0.05, 1.5)  # m, lift-line length
    u_max: tuple[float, float, float] = (40.0, 40.0, 40.0)  # N, |F_x|, |F_y|, |F_R|
    angle_max: float = 1.2  # rad, |alpha|, |beta| beyond which the run is diverged
    margin: float = 0.5  # m, slack beyond travel before a run counts as diverged
    #: m/s, top speeds of the drives on (x_w, y_w, R): not used by the model, but the
    #: scale of a controller's speed inputs (:class:`cranectl.control.config.LimitsConfig`)
    v_max: tuple[float, float, float] = (0.3, 0.3, 0.3)

    def __post_init__(self):
        for n in ("x", "y", "R"):
            lo, hi = getattr(self, n)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"Limits.{n} must be a finite range lo < hi, got {(lo, hi)!r}")
        if self.R[0] <= 0:
            raise ValueError(f"Limits.R lower end must be > 0, got {self.R[0]!r}")
        if len(self.u_max) != 3 or not all(math.isfinite(v) and v > 0 for v in self.u_max):
            raise ValueError(f"Limits.u_max must be three finite positive forces, got {self.u_max!r}")
        _check_positive(self, ("angle_max",))
        if not self.angle_max < math.pi / 2:
            raise ValueError(f"Limits.angle_max must be below pi/2 rad (at |beta| = pi/2 the "
                             f"swing angles are singular coordinates), got {self.angle_max!r}")
        _check_nonneg(self, ("margin",))
        if len(self.v_max) != 3 or not all(math.isfinite(v) and v > 0 for v in self.v_max):
            raise ValueError(f"Limits.v_max must be three finite positive speeds, got "
                             f"{self.v_max!r}")


@dataclass(frozen=True)
class CraneParams:
    """Masses (manual's names; the chapter calls them M_r, M_c, M_m), gravity, friction
    and limits of a 3D overhead crane."""

    M_s: float = 6.5  # kg, rail (bridge), moves along X
    M_w: float = 0.8  # kg, cart, moves along X and Y
    M_c: float = 1.3  # kg, payload (point mass on a massless rigid line)
    g: float = 9.81  # m/s^2
    friction: Friction = field(default_factory=Friction)
    limits: Limits = field(default_factory=Limits)
    name: str = "custom"
    #: kg, the hoist's rotating inertia (drum, gearbox, motor) referred to the line, as a
    #: mass: J / r^2 for a drum of radius r (motor inertia through the gear ratio); it
    #: adds to the payload's inertia along R only (none in the presets)
    J_R: float = 0.0

    def __post_init__(self):
        _check_positive(self, ("M_s", "M_w", "M_c", "g"))
        _check_nonneg(self, ("J_R",))
        if not isinstance(self.friction, Friction):
            raise ValueError(f"CraneParams.friction must be a Friction, got {self.friction!r}")
        if not isinstance(self.limits, Limits):
            raise ValueError(f"CraneParams.limits must be a Limits, got {self.limits!r}")

    def without_friction(self) -> CraneParams:
        return replace(self, friction=Friction.off())

    def viscous_only(self) -> CraneParams:
        """The same crane with Coulomb friction removed (for linearisation: its smoothed
        sign has no useful linear part at rest)."""
        f = self.friction
        return replace(self, friction=replace(f, fc_x=0.0, fc_y=0.0, fc_R=0.0))

    def replace(self, **changes) -> CraneParams:
        return replace(self, **changes)

    def as_dict(self) -> dict:
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (Friction, Limits)):
                out[f.name] = {g.name: getattr(v, g.name) for g in fields(v)}
            else:
                out[f.name] = v
        return out

    @property
    def vector(self) -> np.ndarray:
        """``[M_s, M_w, M_c, g, J_R]``, the layout the generated model code takes."""
        return np.array([self.M_s, self.M_w, self.M_c, self.g, self.J_R], dtype=float)

    @property
    def friction_vector(self) -> np.ndarray:
        """``[fc_x, fc_y, fc_R, fv_x, fv_y, fv_R, v_eps, c_swing]``."""
        f = self.friction
        return np.array([f.fc_x, f.fc_y, f.fc_R, f.fv_x, f.fv_y, f.fv_R, f.v_eps, f.c_swing],
                        dtype=float)


#: The chapter's rig (section 4.6): rail 6.5 kg, cart 0.8 kg, payload 1.3 kg, rail 1.5 m.
#: Force limits are not given there; 40 N per axis is our stated assumption.
CHAPTER = CraneParams(name="chapter")

#: The InTeCo manual's rig, with its travel (X 0.72 m, Y 0.88 m, line 0.62 m) and the
#: drive force at full PWM inferred as about 34 N per axis. Travel is stated about the
#: centre of the workspace (the rig's encoders count from one end: shift at the boundary).
INTECO = CraneParams(
    M_s=2.2,
    M_w=1.155,
    M_c=1.0,
    limits=Limits(x=(-0.36, 0.36), y=(-0.44, 0.44), R=(0.05, 0.67), u_max=(34.0, 34.0, 34.0),
                  margin=0.1),
    name="inteco",
)

#: An industrial double-girder overhead travelling crane of 20 t rated capacity, 20 m
#: span, 30 m of runway and 12 m of lift, carrying 10 t (half its rating). Not a specific
#: product: the numbers are the typical values of manufacturers' catalogues for that
#: class (FEM 2m / ISO M5), rounded, with the assumptions marked. Speeds, for the
#: controller's configuration (CraneParams holds no speed limit): long travel 1.0 m/s
#: (60 m/min), cross travel 0.5 m/s (30 m/min), hoist 0.13 m/s (8 m/min), typical
#: two-speed catalogue figures.
INDUSTRIAL = CraneParams(
    M_s=18000.0,  # kg, bridge (two girders, end carriages, drives): typical for 20 t x 20 m
    M_w=5000.0,  # kg, crab/trolley with the hoist: typical for 20 t
    M_c=10000.0,  # kg, payload: half the rated 20 t (an assumption of this preset)
    friction=Friction(
        # rolling resistance of steel wheels on rail with bearings, about 0.7 % of the
        # wheel load (textbook range 0.5-1 %; assumption): 0.007 * 33 t * g
        fc_x=2300.0,  # N, bridge
        fv_x=2000.0,  # N s/m, bridge drive and gearing (assumption)
        fc_y=1000.0,  # N, trolley: 0.007 * 15 t * g
        fv_y=1000.0,  # N s/m, trolley drive (assumption)
        # hoist: rope sheaves and gearbox of about 90 % efficiency lose ~10 % of the
        # 10 t load's weight (assumption)
        fc_R=9800.0,  # N, hoist
        fv_R=20000.0,  # N s/m, hoist (assumption)
        v_eps=0.01,  # m/s, as for the lab presets
    ),
    limits=Limits(
        x=(-15.0, 15.0),  # m, 30 m runway, about its middle
        y=(-9.0, 9.0),  # m, 20 m span less the trolley's end approaches
        R=(2.0, 12.0),  # m, line below the trolley: 12 m lift height
        # N: drives sized for ~0.3-0.5 m/s^2 with the load (an assumption: catalogue
        # accelerations 0.2-0.5 m/s^2), hoist for the rated 20 t (196 kN) with margin
        u_max=(25000.0, 10000.0, 250000.0),
        angle_max=1.2,  # rad
        margin=2.0,  # m
        v_max=(1.0, 0.5, 0.13),  # m/s, the catalogue speeds above
    ),
    name="industrial",
)

#: A workshop overhead travelling crane: single girder, 5 t rated capacity, 16 m span,
#: 30 m of runway, 8 m of lift, an electric wire-rope hoist on a trolley under the girder,
#: carrying 2.5 t (half its rating, as the industrial preset). No controller in the
#: package was tuned on it. Not a specific product: where a number is a catalogue
#: class's published range it is said so, every other number is an assumption stated
#: here. Published for this class (single-girder cranes of 125 kg to 12 t SWL, spans to
#: 32 m, lift heights of 6 to 20 m, hoisting at 10 m/min single-speed or 8/2 m/min
#: variable-frequency): the OMIS CMR and ABUS ranges as summarised in "Single Girder Crane
#: Sizing and Selection" (sourcebyspec.com, 2026); 5 t and the 16 m span are common
#: catalogue steps of that range.
WORKSHOP = CraneParams(
    # kg, bridge: a 16 m single box girder at about 125 kg/m (2 t) and two end
    # carriages with their travel drives (about 300 kg each): an assumption
    M_s=2600.0,
    M_w=500.0,  # kg, trolley with a 5 t wire-rope hoist: an assumption
    M_c=2500.0,  # kg, payload: half the rated 5 t (an assumption of this preset)
    friction=Friction(
        # rolling resistance 0.7 % of the wheel load, as INDUSTRIAL (textbook range
        # 0.5-1 %): 0.007 * 5.6 t * g and 0.007 * 3.0 t * g
        fc_x=385.0,  # N, bridge
        fv_x=340.0,  # N s/m, bridge drive: INDUSTRIAL's 60 N s/m per tonne moved (assumption)
        fc_y=206.0,  # N, trolley
        fv_y=200.0,  # N s/m, trolley drive: INDUSTRIAL's 67 N s/m per tonne (assumption)
        # hoist: rope reeving and gearbox of about 90 % efficiency lose ~10 % of the
        # 2.5 t load's weight, as INDUSTRIAL (assumption)
        fc_R=2450.0,  # N, hoist
        fv_R=5000.0,  # N s/m, hoist: INDUSTRIAL's 2000 N s/m per tonne of load (assumption)
        v_eps=0.01,  # m/s, as every preset
    ),
    limits=Limits(
        x=(-15.0, 15.0),  # m, 30 m of runway about its middle (assumption)
        y=(-7.0, 7.0),  # m, 16 m span less the trolley's end approaches of 1 m (assumption)
        R=(1.0, 8.0),  # m, line below the trolley: 8 m of lift, 1 m hook approach
        # N: travel drives sized for 0.5 m/s^2 with the load (catalogue accelerations
        # 0.2-0.5 m/s^2, as INDUSTRIAL) plus friction: 5.6 t * 0.5 + 385 = 3185 -> 3500,
        # 3.0 t * 0.5 + 206 = 1706 -> 2000; the hoist for the rated 5 t (49 kN) with a
        # dynamic factor of 1.25 (assumption) -> 61 kN -> 65 kN
        u_max=(3500.0, 2000.0, 65000.0),
        angle_max=1.2,  # rad
        margin=1.0,  # m
        # m/s: long travel 40 m/min, cross travel 20 m/min (typical two-speed catalogue
        # figures: an assumption, the summary above gives none), hoist 8 m/min (the
        # variable-frequency figure above)
        v_max=(0.67, 0.33, 0.133),
    ),
    name="workshop",
)

PRESETS: dict[str, CraneParams] = {"chapter": CHAPTER, "inteco": INTECO,
                                   "industrial": INDUSTRIAL, "workshop": WORKSHOP}

#: Top speeds [m/s] of (x_w, y_w, R) of each preset (``Limits.v_max``), for controller
#: configurations (:class:`cranectl.control.config.LimitsConfig`). The lab rigs: 0.3 m/s
#: measured on an InTeCo rig (model.md section 4); industrial: the catalogue figures above.
SPEEDS: dict[str, tuple[float, float, float]] = {n: p.limits.v_max for n, p in PRESETS.items()}


def preset(name: str) -> CraneParams:
    """Return the named parameter preset (``chapter``, ``inteco``, ``industrial`` or
    ``workshop``)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}") from None
