"""One configuration for a composite controller: typed, validated, saved as TOML.

A :class:`ControllerConfig` holds every parameter of the controller a user runs on a
crane: the position law (PD, PID or PD + FCMAC (4.14)), the compensator's three
networks (which inputs each sees, their ranges, gains, initial weights), the anti-swing
law (none, the chapter's (4.9), or the redesigned :class:`SwingDamper`) with its
composition, and the actuator limits the controller must respect (asymmetric per-axis
force limits, force-rate limits, a constant feed-forward). Every field has its unit in
a comment; every value is checked when the config is made, with a one-line error
naming the field and the value.

    cfg = load_config("my_crane.toml")
    ctrl = build_controller(cfg, ts=0.01)
    cfg.save("copy.toml")

Files are TOML (read with :mod:`tomllib`, written by :func:`dumps`, a small writer for
this tree of tables: numbers, strings, booleans and arrays of numbers or strings).
Sections: ``[position]``, ``[compensator]`` with ``[compensator.x]``, ``.y``, ``.R``,
``[antiswing]``, ``[limits]``, ``[switching]`` and, when it is on, ``[adaptive_ff]`` (the
adaptive feed-forward on the reference, :mod:`cranectl.control.adaptive_ff`). Missing
keys take the defaults below; unknown keys are errors.

A config may instead describe one of the baselines (top-level ``kind``, default
``"composite"``, the controller above): ``lqr+i`` (section ``[lqr]``: the tolerances of
Bryson's rule), ``smc`` (``[smc]``: the sliding-mode gains), ``pid+ff`` (``[position]``
with ``kind = "pid"``: the PID's gains) and the input shapers ``zv+pid+ff``,
``zvd+pid+ff``, ``ei+pid+ff`` (``[shaper]`` and that ``[position]``), each with
``[limits]``. These are designed on the crane they run on, the nominal model handed to
:func:`build_controller` (``model=``, ``R_d=``): the linearisation, the masses, friction
and payload weight of the feedforward and of the sliding-mode law come from it, as the
registry builds them (:func:`cranectl.control.registry.baseline_config` writes the
config the registry's entry is on a crane). A section the kind does not use is an error.

:func:`check_effect` returns warnings for a compensator that can have no effect on the
given crane (input ranges the crane never leaves or never enters, a learning gain that
cannot build a force of the crane's scale); :func:`build_controller` emits them with
:mod:`warnings`.
"""

from __future__ import annotations

import math
import os
import stat
import tomllib
import warnings
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path

import numpy as np

from .._layout import IA, IB, IR, IX, IY
from . import _kernels as K
from ._base import DEFAULT_TS, ConfigError, check_parts_ts
from .antiswing import COMPOSITIONS, AntiSwingPID, Composite, DampedComposite, SwingDamper
from .ensemble import SwitchingConfig
from .smc import SMC_GAINS

POSITION_KINDS = ("pd", "pid", "pd+fcmac", "pd+switching")
#: Compensator network structures: the dense Gaussian FCMAC or the tiled one of Section 4.2.
NETWORK_KINDS = ("fcmac", "tiled")
ANTISWING_KINDS = ("none", "chapter", "damper")
#: What a config describes: the composite controller, or a baseline designed on the crane.
KINDS = ("composite", "lqr+i", "smc", "pid+ff", "zv+pid+ff", "zvd+pid+ff", "ei+pid+ff")
#: The kinds whose position law is the PID of ``[position]`` (with the drive's feedforward).
PID_KINDS = ("pid+ff", "zv+pid+ff", "zvd+pid+ff", "ei+pid+ff")
#: The sections each kind reads (besides ``name`` and ``kind``).
KIND_SECTIONS = {"composite": ("position", "compensator", "antiswing", "limits", "switching",
                               "adaptive_ff"),
                 "lqr+i": ("lqr", "limits"), "smc": ("smc", "limits"),
                 **{k: ("position", "limits") for k in PID_KINDS[:1]},
                 **{k: ("shaper", "position", "limits") for k in PID_KINDS[1:]}}

#: The names a compensator network may take as inputs, and where each comes from:
#: a state (x[i]) or a tracking error (e[k] = q - q_d on x_w, y_w, R).
INPUT_SOURCES: dict[str, tuple[str, int]] = {
    "x_w": ("x", IX), "y_w": ("x", IY), "alpha": ("x", IA), "beta": ("x", IB), "R": ("x", IR),
    "x_w_dot": ("x", 5 + IX), "y_w_dot": ("x", 5 + IY), "alpha_dot": ("x", 5 + IA),
    "beta_dot": ("x", 5 + IB), "R_dot": ("x", 5 + IR),
    "e_x_w": ("e", 0), "e_y_w": ("e", 1), "e_R": ("e", 2),
}

#: The antecedents of (4.12) per subsystem.
CHAPTER_INPUTS = {
    "x": ("x_w", "alpha", "x_w_dot", "alpha_dot", "e_x_w"),
    "y": ("y_w", "beta", "y_w_dot", "beta_dot", "e_y_w"),
    "R": ("R", "R_dot", "e_R"),
}


#: The most memory a controller configuration may ask for [bytes] (the chapter's
#: compensator needs a few kB); :meth:`NetworkConfig.memory_bytes` states each network's.
MAX_MEMORY = 1 << 30
#: The longest ``name`` a configuration may have [characters].
MAX_NAME = 100
#: The largest configuration file read [bytes].
MAX_FILE_BYTES = 1 << 20
#: The shortest damper entry [s] (below a microsecond its kernel divides by ~0).
MIN_ENTRY_TIME = 1e-6


def _size(n: int) -> str:
    for unit, b in (("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= b:
            return f"{n / b:.3g} {unit}"
    return f"{n} bytes"


def _num(owner, name, v, *, positive=False, nonneg=False, allow_inf=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{owner}.{name} must be a number, got {v!r}")
    v = float(v)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ConfigError(f"{owner}.{name} must be finite, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(f"{owner}.{name} must be > 0, got {v!r}")
    if nonneg and not v >= 0:
        raise ConfigError(f"{owner}.{name} must be >= 0, got {v!r}")
    return v


def _vec(owner, name, v, n, **kw):
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = (v,) * n
    if not isinstance(v, (tuple, list)) or len(v) != n:
        raise ConfigError(f"{owner}.{name} must be {n} numbers, got {v!r}")
    return tuple(_num(owner, f"{name}[{i}]", a, **kw) for i, a in enumerate(v))


def _choice(owner, name, v, choices):
    if v not in choices:
        raise ConfigError(f"{owner}.{name} must be one of {', '.join(choices)}, got {v!r}")
    return v


def _set(obj, **vals):
    for k, v in vals.items():
        object.__setattr__(obj, k, v)


@dataclass(frozen=True)
class PositionConfig:
    """The position law on (x_w, y_w, R), (4.14): ``u = -K_p e - K_d e_dot [- K_i int e]
    [- f_hat] + u_ff``."""

    kind: str = "pd+fcmac"  # pd | pid | pd+fcmac | pd+switching (see [switching])
    kp: tuple[float, float, float] = (400.0, 400.0, 10.0)  # N/m
    kd: tuple[float, float, float] = (80.0, 80.0, 10.0)  # N s/m
    ki: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N/(m s), PID only
    feedforward: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N, constant trim added to u

    def __post_init__(self):
        o = "position"
        _choice(o, "kind", self.kind, POSITION_KINDS)
        _set(self, kp=_vec(o, "kp", self.kp, 3, nonneg=True),
             kd=_vec(o, "kd", self.kd, 3, nonneg=True),
             ki=_vec(o, "ki", self.ki, 3, nonneg=True),
             feedforward=_vec(o, "feedforward", self.feedforward, 3))
        if self.kind in ("pd+fcmac", "pd+switching") and min(self.kd) <= 0:
            raise ConfigError(f"position.kd must be > 0 on every axis for {self.kind} "
                              f"(Lambda = K_d^-1 K_p), got {self.kd!r}")


@dataclass(frozen=True)
class NetworkConfig:
    """One compensator subsystem (a fuzzy CMAC, (4.12), (4.18), (4.32))."""

    inputs: tuple[str, ...] = CHAPTER_INPUTS["x"]  # names from INPUT_SOURCES
    lo: tuple[float, ...] = (-0.75, -0.05, -0.3, -0.2, -0.5)  # input units, mapped to 0
    hi: tuple[float, ...] = (0.75, 0.05, 0.3, 0.2, 0.5)  # input units, mapped to 1
    n_rules: int = 20
    law: str = "full"  # weights (Theorem 4.1) | full (Theorem 4.2)
    k_w: float = 10.0  # N per (m/s) per s: weight learning gain K_w
    k_c: float = 0.1  # centre learning gain (scaled units)
    k_b: float = 0.1  # width learning gain (scaled units)
    w_init: float = 0.0  # N, every weight's initial value: the compensator's output at start
    init: str = "uniform"  # uniform (the chapter's) | fixed_width
    init_width: float = 0.3  # scaled units, for init = fixed_width
    robust: str = "none"  # none | sigma | deadzone | projection
    network: str = "fcmac"  # fcmac (dense Gaussian rules) | tiled (Section 4.2 grid)
    resolution: int = 16  # tiled: elements per input, m
    block: int = 8  # tiled: elements per block, p
    n_layers: int = 8  # tiled: shifted layers, l

    def __post_init__(self):
        from ..fcmac._fcmac import INITS, LAWS, ROBUST

        o = "compensator network"
        ins = tuple(self.inputs) if isinstance(self.inputs, (tuple, list)) else None
        if not ins:
            raise ConfigError(f"{o}.inputs must be a non-empty list of names, got {self.inputs!r}")
        for n in ins:
            if not isinstance(n, str) or n not in INPUT_SOURCES:
                raise ConfigError(f"{o}.inputs: unknown input {n!r}; choose from "
                                  f"{', '.join(INPUT_SOURCES)}")
        if len(set(ins)) != len(ins):
            raise ConfigError(f"{o}.inputs lists an input twice: {ins!r}")
        lo = _vec(o, "lo", self.lo, len(ins))
        hi = _vec(o, "hi", self.hi, len(ins))
        for n, a, b in zip(ins, lo, hi):
            if not a < b:
                raise ConfigError(f"{o}: range of {n} must have lo < hi, got ({a!r}, {b!r})")
        if isinstance(self.n_rules, bool) or not isinstance(self.n_rules, int) or self.n_rules < 1:
            raise ConfigError(f"{o}.n_rules must be an integer >= 1, got {self.n_rules!r}")
        _set(self, inputs=ins, lo=lo, hi=hi, k_w=_num(o, "k_w", self.k_w, positive=True),
             k_c=_num(o, "k_c", self.k_c, nonneg=True), k_b=_num(o, "k_b", self.k_b, nonneg=True),
             w_init=_num(o, "w_init", self.w_init),
             init_width=_num(o, "init_width", self.init_width, positive=True))
        _choice(o, "law", self.law, LAWS)
        _choice(o, "init", self.init, INITS)
        _choice(o, "robust", self.robust, ROBUST)
        _choice(o, "network", self.network, NETWORK_KINDS)
        # the tiled grid's sizes are checked whatever the network (a value set for a
        # network it does not shape is still a mistake to name), as TiledConfig does
        for k, least in (("resolution", 1), ("block", 3), ("n_layers", 2)):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ConfigError(f"{o}.{k} must be an integer >= {least}, got {v!r}")
        if self.n_layers > self.block:
            raise ConfigError(f"{o}.n_layers must be <= block ({self.block}), got "
                              f"{self.n_layers}")
        if self.network == "tiled":
            if self.robust != "none":
                raise ConfigError(f"{o}: robust={self.robust!r} is not offered by the tiled "
                                  f"network; use robust = \"none\"")
            try:
                self.fcmac_config()
            except ValueError as e:
                raise ConfigError(f"{o}: {e}") from None

    def memory_bytes(self) -> int:
        """About how much memory the network needs [bytes]: its parameters (centres and
        widths per rule and input, a weight per rule) and the working copies the
        learning step makes of them (three in all); a tiled network, its weight table."""
        if self.network == "tiled":
            return 3 * 8 * self.fcmac_config().n_fields
        return 3 * 8 * self.n_rules * (2 * len(self.inputs) + 2)

    def fcmac_config(self):
        """The network's own config: an FCMACConfig, or a TiledConfig when tiled."""
        from ..fcmac import FCMACConfig, TiledConfig

        if self.network == "tiled":
            return TiledConfig(n_inputs=len(self.inputs), n_outputs=1, lo=self.lo, hi=self.hi,
                               resolution=self.resolution, block=self.block,
                               n_layers=self.n_layers, law=self.law, k_w=self.k_w,
                               k_c=self.k_c, k_b=self.k_b, w_init=self.w_init)
        return FCMACConfig(n_inputs=len(self.inputs), n_outputs=1, n_rules=self.n_rules,
                           lo=self.lo, hi=self.hi, law=self.law, k_w=self.k_w, k_c=self.k_c,
                           k_b=self.k_b, robust=self.robust, init=self.init,
                           init_width=self.init_width, w_init=self.w_init)


def _chapter_network(axis: str) -> NetworkConfig:
    from .pd_fcmac import InputRanges

    lo, hi = InputRanges().for_axis(axis)
    return NetworkConfig(inputs=CHAPTER_INPUTS[axis], lo=lo, hi=hi)


@dataclass(frozen=True)
class CompensatorConfig:
    """The three FCMAC subsystems (X, Y, R) of (4.12), seeded seed, seed+1, seed+2."""

    seed: int = 0
    x: NetworkConfig = field(default_factory=lambda: _chapter_network("x"))
    y: NetworkConfig = field(default_factory=lambda: _chapter_network("y"))
    R: NetworkConfig = field(default_factory=lambda: _chapter_network("R"))

    def __post_init__(self):
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"compensator.seed must be an integer >= 0, got {self.seed!r}")
        for a in ("x", "y", "R"):
            if not isinstance(getattr(self, a), NetworkConfig):
                raise ConfigError(f"compensator.{a} must be a network table")
        need = {a: getattr(self, a).memory_bytes() for a in ("x", "y", "R")}
        if sum(need.values()) > MAX_MEMORY:
            a = max(need, key=need.get)
            net = getattr(self, a)
            key = "resolution" if net.network == "tiled" else "n_rules"
            raise ConfigError(f"compensator.{a}.{key} = {getattr(net, key)}: the compensator "
                              f"needs about {_size(sum(need.values()))}, more than the "
                              f"{_size(MAX_MEMORY)} a configuration may ask for")


@dataclass(frozen=True)
class AntiSwingConfig:
    """The anti-swing law: ``none``, ``chapter`` (4.9, gains kp, kd, ki on alpha, beta) or
    ``damper`` (:class:`SwingDamper`: zeta, composition, lean, t_return, max_shift,
    entry_time)."""

    kind: str = "damper"  # none | chapter | damper
    kp: tuple[float, float] = (2.5, 15.0)  # N/rad, chapter law
    kd: tuple[float, float] = (18.0, 10.0)  # N s/rad, chapter law
    ki: tuple[float, float] = (0.01, 0.6)  # N/(rad s), chapter law
    zeta: tuple[float, float] = (0.7, 0.7)  # 1, damper's target damping ratio on alpha, beta
    composition: str = "reference"  # reference | force
    lean: bool = True  # subtract the lean the reference acceleration explains
    t_return: float = 10.0  # s, return time of the reference shift (inf: none)
    max_shift: float = math.inf  # m, bound on the reference shift
    entry_time: float = 0.0  # s, damper's smooth entry onto the reference (0: none)
    lean_filter: float = math.inf  # s, time constant of the damper's lean estimate (inf: none)

    def __post_init__(self):
        o = "antiswing"
        _choice(o, "kind", self.kind, ANTISWING_KINDS)
        _choice(o, "composition", self.composition, COMPOSITIONS)
        if not isinstance(self.lean, bool):
            raise ConfigError(f"antiswing.lean must be true or false, got {self.lean!r}")
        _set(self, kp=_vec(o, "kp", self.kp, 2, nonneg=True), kd=_vec(o, "kd", self.kd, 2, nonneg=True),
             ki=_vec(o, "ki", self.ki, 2, nonneg=True), zeta=_vec(o, "zeta", self.zeta, 2, nonneg=True),
             t_return=_num(o, "t_return", self.t_return, positive=True, allow_inf=True),
             max_shift=_num(o, "max_shift", self.max_shift, positive=True, allow_inf=True),
             entry_time=_num(o, "entry_time", self.entry_time, nonneg=True),
             lean_filter=_num(o, "lean_filter", self.lean_filter, positive=True,
                              allow_inf=True))
        if 0 < self.entry_time < MIN_ENTRY_TIME:
            raise ConfigError(f"antiswing.entry_time must be 0 (no entry) or at least "
                              f"{MIN_ENTRY_TIME:g} s, got {self.entry_time!r}")
        if self.kind == "damper" and math.isfinite(self.lean_filter) and \
                self.composition != "reference":
            raise ConfigError(f"antiswing.lean_filter={self.lean_filter!r} needs composition = "
                              f"\"reference\" (the lean estimate acts on the shift)")
        if self.kind == "damper" and self.entry_time > 0 and self.composition != "reference":
            raise ConfigError(f"antiswing.entry_time={self.entry_time!r} needs composition = "
                              f"\"reference\" (the entry shifts the reference)")


@dataclass(frozen=True)
class LimitsConfig:
    """What the controller must respect on its crane. Forces are limited inside the
    controller to ``[u_min, u_max]`` per axis and their rate to ``rate_max``; the
    travel, line range and speeds describe the crane for the compensator's input ranges
    (:func:`ranges_for`) and the inert-compensator check."""

    u_min: tuple[float, float, float] = (-40.0, -40.0, -40.0)  # N, lowest force per axis
    u_max: tuple[float, float, float] = (40.0, 40.0, 40.0)  # N, highest force per axis
    rate_max: tuple[float, float, float] = (math.inf, math.inf, math.inf)  # N/s
    x: tuple[float, float] = (-0.75, 0.75)  # m, rail travel
    y: tuple[float, float] = (-0.75, 0.75)  # m, cart travel
    R: tuple[float, float] = (0.05, 1.5)  # m, line range
    v_max: tuple[float, float, float] = (0.3, 0.3, 0.3)  # m/s, top speed of x_w, y_w, R

    def __post_init__(self):
        o = "limits"
        lo = _vec(o, "u_min", self.u_min, 3)
        hi = _vec(o, "u_max", self.u_max, 3)
        for i, (a, b) in enumerate(zip(lo, hi)):
            if not a < b:
                raise ConfigError(f"limits: u_min[{i}] must be < u_max[{i}], got {a!r}, {b!r}")
        _set(self, u_min=lo, u_max=hi,
             rate_max=_vec(o, "rate_max", self.rate_max, 3, positive=True, allow_inf=True),
             v_max=_vec(o, "v_max", self.v_max, 3, positive=True))
        for n in ("x", "y", "R"):
            a, b = _vec(o, n, getattr(self, n), 2)
            if not a < b:
                raise ConfigError(f"limits.{n} must be a range lo < hi, got {(a, b)!r}")
            _set(self, **{n: (a, b)})
        if self.R[0] <= 0:
            raise ConfigError(f"limits.R must be above 0 m, got {self.R!r}")

    @classmethod
    def of_crane(cls, params, v_max=None, rate_max=(math.inf,) * 3) -> LimitsConfig:
        """The limits of a :class:`~cranectl.plant.CraneParams` (symmetric force limits;
        the speeds ``v_max`` [m/s] the crane's unless given)."""
        lim = params.limits
        return cls(u_min=tuple(-v for v in lim.u_max), u_max=tuple(lim.u_max), rate_max=rate_max,
                   x=lim.x, y=lim.y, R=lim.R, v_max=tuple(lim.v_max) if v_max is None else v_max)


@dataclass(frozen=True)
class AdaptiveFFConfig:
    """The adaptive feed-forward on the reference (:mod:`cranectl.control.adaptive_ff`):
    ``u += theta_hat . [a_d, v_d, tanh(v_d / v_eps), 1]`` per axis, learned by
    ``theta_hat_dot = -Gamma Y_d r`` with ``Gamma`` from the adaptation time ``tau`` by
    the rule stated there. ``tau = inf`` on an axis (the default on all three): none."""

    tau: tuple[float, float, float] = (math.inf, math.inf, math.inf)  # s, adaptation time
    t_acc: float = 10.0  # s, the drive's time to top speed (the acceleration's scale)
    v_eps: float = 0.01  # m/s, smoothing of the Coulomb term's sign
    #: the regressor's reference: "tracked" (the loop's, a damper's shift included) or
    #: "manoeuvre" (before the shift: no measured angle reaches the regressor)
    regressor: str = "tracked"
    #: the estimates' prior, per axis (x, y, R): moved mass [kg], viscous [N s/m] and
    #: Coulomb [N] friction, constant force [N]; zeros (the default): learned from nothing.
    #: Set from the crane's nominal values (what a model-based feed-forward takes as its
    #: truth), the adaptation then learns the departure from them.
    m0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fv0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fc0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    b0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        o = "adaptive_ff"
        from .adaptive_ff import REGRESSORS

        _choice(o, "regressor", self.regressor, REGRESSORS)
        _set(self, tau=_vec(o, "tau", self.tau, 3, positive=True, allow_inf=True),
             t_acc=_num(o, "t_acc", self.t_acc, positive=True),
             v_eps=_num(o, "v_eps", self.v_eps, positive=True),
             m0=_vec(o, "m0", self.m0, 3), fv0=_vec(o, "fv0", self.fv0, 3),
             fc0=_vec(o, "fc0", self.fc0, 3), b0=_vec(o, "b0", self.b0, 3))

    @property
    def theta0(self):
        """The prior as the law takes it: (3 axes, 4 terms m, fv, fc, b)."""
        return np.array([self.m0, self.fv0, self.fc0, self.b0], dtype=float).T

    @property
    def active(self) -> bool:
        return any(math.isfinite(t) for t in self.tau)


#: The LQR's state order: x_w, y_w, alpha, beta, R and their rates.
LQR_STATE = ("x_w", "y_w", "alpha", "beta", "R", "x_w_dot", "y_w_dot", "alpha_dot",
             "beta_dot", "R_dot")


@dataclass(frozen=True)
class LQRConfig:
    """``kind = "lqr+i"``: LQR with integral action on the crane linearised at the
    hanging payload, weights ``Q = diag(1 / state^2)``, ``R = diag(1 / force^2)``,
    ``Q_i = diag(1 / integral^2)`` (Bryson's rule: each number the deviation tolerated).
    A tolerance left out (an empty list) is Bryson's rule on the config's ``[limits]``
    (:func:`cranectl.control.registry.lqi_tolerances`: positions 1/150 of the shorter
    travel, speeds a third of the top speed, angles 0.02 rad, angle rates 0.1 rad/s,
    forces a quarter of the limit, integrals the position's over 2 s)."""

    state: tuple[float, ...] = ()  # m, rad, m/s, rad/s in LQR_STATE order (10)
    force: tuple[float, ...] = ()  # N, on F_x, F_y, F_R (3)
    integral: tuple[float, ...] = ()  # m s, on the integrals of e_x_w, e_y_w, e_R (3)

    def __post_init__(self):
        for n, k in (("state", len(LQR_STATE)), ("force", 3), ("integral", 3)):
            v = getattr(self, n)
            if isinstance(v, (tuple, list)) and len(v) == 0:
                _set(self, **{n: ()})
            else:
                _set(self, **{n: _vec("lqr", n, v, k, positive=True)})

    def resolved(self, limits: LimitsConfig) -> LQRConfig:
        """The tolerances left out filled in by Bryson's rule on ``limits``."""
        from ..campaigns.baselines import lqi_tolerances

        sym = tuple(max(abs(a), abs(b)) for a, b in zip(limits.u_min, limits.u_max))
        bry = lqi_tolerances(replace(limits, u_min=tuple(-u for u in sym), u_max=sym))
        return LQRConfig(**{n: getattr(self, n) or bry[n] for n in ("state", "force",
                                                                       "integral")})


@dataclass(frozen=True)
class SMCConfig:
    """``kind = "smc"``: the hierarchical sliding-mode law of
    :class:`~cranectl.control.smc.HierarchicalSMC` (the gains' meaning and how the
    defaults were chosen: :data:`~cranectl.control.smc.SMC_GAINS`); its model terms
    (moved masses, payload, friction, g) come from the crane it is built on."""

    c1: float = SMC_GAINS["c1"]  # 1/s, position surface s1 = c1 e + e_dot
    c2: float = SMC_GAINS["c2"]  # 1/s, swing surface s2 = c2 theta + theta_dot
    a: float = SMC_GAINS["a"]  # rad/m, S = a s1 + s2 (any sign, not 0)
    kappa: float = SMC_GAINS["kappa"]  # 1/s, reaching law's proportional rate
    eta: float = SMC_GAINS["eta"]  # rad/s^2, switching gain
    phi: float = SMC_GAINS["phi"]  # rad/s, boundary layer of tanh(S / phi)
    c_R: float = SMC_GAINS["c_R"]  # 1/s, line surface s_R = c_R e_R + e_R_dot
    kappa_R: float = SMC_GAINS["kappa_R"]  # 1/s
    eta_R: float = SMC_GAINS["eta_R"]  # m/s^2
    phi_R: float = SMC_GAINS["phi_R"]  # m/s
    margin: float = 1.5  # 1, switching gain over the nominal Coulomb friction it rejects

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "a":
                v = _num("smc", "a", v)
                if v == 0:
                    raise ConfigError("smc.a must not be 0 (S = a s1 + s2 would ignore the "
                                      "position), got 0.0")
            else:
                v = _num("smc", f.name, v, nonneg=f.name == "margin",
                         positive=f.name != "margin")
            _set(self, **{f.name: v})

    def gains(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in SMC_GAINS}


@dataclass(frozen=True)
class ShaperConfig:
    """The input shapers' kinds (``zv+pid+ff``, ``zvd+pid+ff``, ``ei+pid+ff``): the
    shaper on the horizontal reference, re-tuned every sample to sqrt(g / R) of the
    measured line (:class:`~cranectl.control.shaping.InputShaper`)."""

    V: float = 0.05  # 1, the EI shaper's tolerated residual at the swing frequency

    def __post_init__(self):
        v = _num("shaper", "V", self.V, nonneg=True)
        if not v < 1:
            raise ConfigError(f"shaper.V must be in [0, 1), got {v!r}")
        _set(self, V=v)


def _baseline_position() -> PositionConfig:
    from ..campaigns.baselines import BASELINE_KD, BASELINE_KI, BASELINE_KP

    return PositionConfig(kind="pid", kp=BASELINE_KP, kd=BASELINE_KD, ki=BASELINE_KI)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything a composite controller is built from (see the module docstring), or a
    baseline (``kind`` other than ``"composite"``)."""

    name: str = "custom"
    position: PositionConfig = field(default_factory=PositionConfig)
    compensator: CompensatorConfig = field(default_factory=CompensatorConfig)
    antiswing: AntiSwingConfig = field(default_factory=AntiSwingConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    switching: SwitchingConfig = field(default_factory=SwitchingConfig)
    adaptive_ff: AdaptiveFFConfig = field(default_factory=AdaptiveFFConfig)
    kind: str = "composite"  # one of KINDS: composite, or a baseline
    lqr: LQRConfig = field(default_factory=LQRConfig)  # kind lqr+i
    smc: SMCConfig = field(default_factory=SMCConfig)  # kind smc
    shaper: ShaperConfig = field(default_factory=ShaperConfig)  # the shapers' kinds

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"name must be a non-empty string, got {self.name!r:.60}")
        if len(self.name) > MAX_NAME or not self.name.isprintable():
            raise ConfigError(f"name must be at most {MAX_NAME} printable characters on one "
                              f"line, got {len(self.name)} characters starting "
                              f"{self.name[:30]!r}")
        for f, cls in (("position", PositionConfig), ("compensator", CompensatorConfig),
                       ("antiswing", AntiSwingConfig), ("limits", LimitsConfig),
                       ("switching", SwitchingConfig), ("adaptive_ff", AdaptiveFFConfig),
                       ("lqr", LQRConfig), ("smc", SMCConfig), ("shaper", ShaperConfig)):
            if not isinstance(getattr(self, f), cls):
                raise ConfigError(f"{f} must be a {cls.__name__}, got {getattr(self, f)!r}")
        _choice("config", "kind", self.kind, KINDS)
        if self.kind in PID_KINDS:
            if self.position == PositionConfig():  # not set: the baselines' lab gains
                _set(self, position=_baseline_position())
            if self.position.kind != "pid":
                raise ConfigError(f"kind = {self.kind!r} needs position.kind = \"pid\" (its "
                                  f"inner loop), got {self.position.kind!r}")
        if self.kind == "lqr+i":  # the tolerances left out: Bryson's rule on [limits]
            _set(self, lqr=self.lqr.resolved(self.limits))

    @property
    def is_baseline(self) -> bool:
        """A baseline kind: designed on the crane it runs on (build it with a model)."""
        return self.kind != "composite"

    def save(self, path, header: str = "") -> None:
        """Write as TOML, atomically; ``header`` lines go first, as comments."""
        from .._io import atomic_write

        text = dumps(self, header)
        atomic_write(Path(path), lambda fh: fh.write(text))

    def replace(self, **changes) -> ControllerConfig:
        return replace(self, **changes)


# ---- derived ranges and the inert-compensator check -------------------------------------


def ranges_for(limits: LimitsConfig, inputs, angle: float = 0.05, angle_rate: float = 0.2,
               error: float | None = None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Input ranges (lo, hi) for ``inputs`` from the crane's travel, line range and top
    speeds: positions over their travel, R over the line range, speeds over +-v_max,
    angles over +-``angle`` [rad], their rates over +-``angle_rate`` [rad/s], tracking
    errors over +-``error`` [m] (default a tenth of the shorter travel)."""
    if error is None:
        error = 0.1 * min(limits.x[1] - limits.x[0], limits.y[1] - limits.y[0])
    table = {"x_w": limits.x, "y_w": limits.y, "R": limits.R,
             "x_w_dot": (-limits.v_max[0], limits.v_max[0]),
             "y_w_dot": (-limits.v_max[1], limits.v_max[1]),
             "R_dot": (-limits.v_max[2], limits.v_max[2]),
             "alpha": (-angle, angle), "beta": (-angle, angle),
             "alpha_dot": (-angle_rate, angle_rate), "beta_dot": (-angle_rate, angle_rate),
             "e_x_w": (-error, error), "e_y_w": (-error, error), "e_R": (-error, error)}
    lo = tuple(float(table[n][0]) for n in inputs)
    hi = tuple(float(table[n][1]) for n in inputs)
    return lo, hi


def fitted_compensator(limits: LimitsConfig, seed: int = 0, inputs=None, **net) -> CompensatorConfig:
    """A compensator whose input ranges come from the crane (:func:`ranges_for`);
    ``inputs`` maps an axis to its inputs (default (4.12)); ``net`` options apply to all
    three networks (per-axis options: build the NetworkConfigs yourself)."""
    inputs = dict(CHAPTER_INPUTS, **(inputs or {}))
    nets = {}
    for a in ("x", "y", "R"):
        lo, hi = ranges_for(limits, inputs[a])
        nets[a] = NetworkConfig(inputs=inputs[a], lo=lo, hi=hi, **net)
    return CompensatorConfig(seed=seed, **nets)


def check_effect(cfg: ControllerConfig, t_learn: float = 10.0) -> list[str]:
    """Reasons why the compensator of ``cfg`` could have no effect on its crane (empty if
    none). Two checks per network:

    - *ranges*: over the crane's own range of an input (travel, line, +-v_max), the
      scaled input should span at least 0.05 and at most 10 of the receptive fields'
      unit box and overlap it; otherwise (nearly) every state of the crane fires the
      same rules and the input tells the network nothing;
    - *learning speed*: with ``phi`` normalised (sum 1), one sample can move the output
      by at most ``k_w |r| ts``, so in ``t_learn`` s at a filtered error of
      ``r = Lambda e_ref`` (``e_ref`` = the top of the error input's range, or a tenth
      of the travel) the output can change by at most ``k_w r t_learn``; below 1 % of
      the axis's force span the compensator stays at its initial output (PD alone).
    """
    if cfg.is_baseline or cfg.position.kind not in ("pd+fcmac", "pd+switching"):
        return []
    out = []
    lim = cfg.limits
    own = dict(zip(INPUT_SOURCES, zip(*ranges_for(lim, tuple(INPUT_SOURCES)))))
    lam = np.array(cfg.position.kp) / np.array(cfg.position.kd)
    span = np.array(lim.u_max) - np.array(lim.u_min)
    for k, axis in enumerate(("x", "y", "R")):
        net = getattr(cfg.compensator, axis)
        for name, lo, hi in zip(net.inputs, net.lo, net.hi):
            if name.startswith(("alpha", "beta")):
                continue  # the swing has no travel limit to compare with
            a, b = own[name]
            s0, s1 = (a - lo) / (hi - lo), (b - lo) / (hi - lo)
            if s1 - s0 < 0.05:
                out.append(f"compensator.{axis}: input {name} spans only {s1 - s0:.3g} of the "
                           f"receptive fields over the crane's range [{a:g}, {b:g}] (network "
                           f"range [{lo:g}, {hi:g}]): the rules cannot tell its states apart")
            elif s1 - s0 > 10:
                out.append(f"compensator.{axis}: input {name}'s network range [{lo:g}, {hi:g}] "
                           f"covers only {100 / (s1 - s0):.2g} % of the crane's range [{a:g}, "
                           f"{b:g}]: elsewhere every state fires the same edge rules")
            elif s1 < 0 or s0 > 1:
                out.append(f"compensator.{axis}: input {name} over the crane's range "
                           f"[{a:g}, {b:g}] lies outside the network range [{lo:g}, {hi:g}]")
        e_names = [n for n in net.inputs if n.startswith("e_")]
        e_ref = (net.hi[net.inputs.index(e_names[0])] if e_names
                 else 0.1 * min(lim.x[1] - lim.x[0], lim.y[1] - lim.y[0]))
        reach = net.k_w * lam[k] * e_ref * t_learn
        if reach < 0.01 * span[k]:
            out.append(f"compensator.{axis}: k_w={net.k_w:g} can build at most {reach:.3g} N in "
                       f"{t_learn:g} s at an error of {e_ref:g} m (Lambda={lam[k]:.3g} 1/s), "
                       f"under 1 % of the force span {span[k]:g} N: it will act like PD alone")
    return out


# ---- building --------------------------------------------------------------------------


class SelectInputs:
    """A compensator network fed a chosen subset of the quantities of :data:`INPUT_SOURCES`
    (the X/Y/R network of (4.12) with inputs removed or added)."""

    def __init__(self, net, inputs):
        self.net = net
        self.inputs = tuple(inputs)
        # positions in the vector [x (10), e (3)] that gather() indexes
        self._idx = np.array([INPUT_SOURCES[n][1] + (10 if INPUT_SOURCES[n][0] == "e" else 0)
                              for n in self.inputs])

    def gather(self, x, e) -> np.ndarray:
        return np.concatenate((x, e))[self._idx]

    def __getattr__(self, name):  # params, last_phi, norms, config, seed, reset, ...
        net = self.__dict__.get("net")  # absent while copy or pickle rebuilds the object
        if net is None:
            raise AttributeError(name)
        return getattr(net, name)


class ConfiguredFCMAC:
    """PD + FCMAC (4.14) whose networks see the inputs of their config: the law of
    :class:`~cranectl.control.pd_fcmac.PDFCMAC` (``inner``, built with the selection of
    ``selectors`` as its ``inputs``), which it runs."""

    def __init__(self, pdfcmac, selectors):
        self.inner = pdfcmac
        self.selectors = list(selectors)

    def __getattr__(self, name):
        inner = self.__dict__.get("inner")  # absent while copy or pickle rebuilds the object
        if inner is None:
            raise AttributeError(name)
        return getattr(inner, name)

    @property
    def learning(self):
        return self.inner.learning

    @learning.setter
    def learning(self, v):
        self.inner.learning = bool(v)

    def reset(self):
        self.inner.reset()

    @property
    def log(self):
        return self.inner.log

    def compiled_form(self):
        """Its inner law's (which holds the log)."""
        from .compiled import child_form

        return child_form(self.inner)

    def __call__(self, t, x, ref):
        return self.inner(t, x, ref)


class Actuation:
    """Feed-forward, force-rate limit and asymmetric per-axis force limits around a
    controller, in that order: ``u = clip(rate_limit(inner(t, x, ref) + u_ff))``
    (the kernel :func:`cranectl.control._kernels.actuation_law`). Every limit that acts
    is logged (``lim_<axis>`` = 1, ``rate_lim_<axis>`` = 1): nothing is clipped
    silently. The first sample has no previous force, so no rate limit."""

    def __init__(self, inner, limits: LimitsConfig, feedforward=(0.0, 0.0, 0.0), ts: float = DEFAULT_TS):
        self.inner = inner
        self.u_min = np.array(limits.u_min)
        self.u_max = np.array(limits.u_max)
        self.rate = np.array(limits.rate_max) * ts
        self.ff = np.array(feedforward, dtype=float)
        self._rate_on = bool(np.isfinite(self.rate).any())
        self.ts = float(ts)
        self.name = inner.name
        check_parts_ts(f"Actuation {self.name}", self.ts, controller=inner)
        #: the law's parameters as its kernel takes them
        self.kernel_params = np.concatenate([self.u_min, self.u_max, self.rate, self.ff,
                                             [float(self._rate_on)]])
        #: the channels the kernel logs, in order
        self.LOG = ((("rate_lim_x", "rate_lim_y", "rate_lim_R") if self._rate_on else ())
                    + ("lim_x", "lim_y", "lim_R"))
        self.reset()

    @property
    def learning(self):
        return bool(getattr(self.inner, "learning", False))

    @learning.setter
    def learning(self, v):
        if hasattr(self.inner, "learning"):
            self.inner.learning = bool(v)

    @property
    def learned_keys(self) -> tuple[str, ...]:
        return tuple(getattr(self.inner, "learned_keys", ()))

    def state_dict(self):
        out = {"actuation.u_prev": self._u_prev.copy(), "actuation.started": self._started.copy()}
        out.update(self.inner.state_dict())
        return out

    def load_state_dict(self, d):
        from ._base import check_state_dict

        check_state_dict(f"Actuation {self.name}", self.state_dict(), d)
        self._u_prev = np.array(d["actuation.u_prev"], dtype=float)
        self._started = np.array(d["actuation.started"], dtype=float)
        self.inner.load_state_dict({k: v for k, v in d.items() if not k.startswith("actuation.")})

    def compiled_form(self):
        """The actuation stage around its inner controller's form."""
        from .compiled import CompiledForm, child_form

        def put(s, end, c=self):
            c._u_prev, c._started = s[:3].copy(), s[3:].copy()

        return CompiledForm("actuation", self, params=self.kernel_params,
                            state=np.concatenate([self._u_prev, self._started]), log=self.LOG,
                            children=(child_form(self.inner),), put=put)

    def reset(self):
        self.inner.reset()
        self._u_prev = np.zeros(3)
        self._started = np.zeros(1)  # no force yet: the first sample has no rate limit
        self.log = {}

    def __call__(self, t, x, ref):
        u = np.array(self.inner(t, x, ref), dtype=float)
        if u.shape != (3,):
            raise ValueError(f"Actuation {self.name}: the controller returned forces of shape "
                             f"{u.shape}, not (3,)")
        s = np.concatenate([self._u_prev, self._started])
        lg = np.empty(len(self.LOG))
        K.actuation_law(self.kernel_params, s, u, lg)
        self._u_prev, self._started = s[:3].copy(), s[3:].copy()
        log = dict(self.inner.log)
        log.update(zip(self.LOG, lg.tolist()))
        self.log = log
        return u


def _network(net: NetworkConfig, seed: int):
    from ..fcmac import FCMAC, TiledFCMAC

    cls = TiledFCMAC if net.network == "tiled" else FCMAC
    return cls(net.fcmac_config(), seed=seed)


def _networks(comp: CompensatorConfig):
    return [SelectInputs(_network(getattr(comp, a), comp.seed + k), getattr(comp, a).inputs)
            for k, a in enumerate(("x", "y", "R"))]


def _switching(p: PositionConfig, comp: CompensatorConfig, sw: SwitchingConfig, ts: float):
    """PD with the switching ensemble: every candidate structure of ``sw`` built on each
    axis's network config (inputs, ranges, law, gains, initial weight), the structure
    replaced by the candidate's."""
    from ..fcmac import AlbusCMAC, AlbusConfig
    from .ensemble import DEFAULT_CANDIDATES, PDSwitching

    axes = [getattr(comp, a) for a in ("x", "y", "R")]
    cands = {}
    for name in sw.candidates:
        kind, opts = DEFAULT_CANDIDATES[name]
        nets = []
        for k, net in enumerate(axes):
            if kind == "albus":
                if net.w_init != 0:
                    raise ConfigError(f"switching.candidates: albus starts at zero weights; "
                                      f"compensator w_init={net.w_init!r} needs it dropped")
                nets.append(AlbusCMAC(AlbusConfig(n_inputs=len(net.inputs), n_outputs=1,
                                                  lo=net.lo, hi=net.hi, k_w=net.k_w, **opts),
                                      seed=comp.seed + k))
            else:
                o = {"network": "tiled" if kind == "tiled" else "fcmac", **opts}
                if kind == "tiled":
                    o["robust"] = "none"
                nets.append(_network(replace(net, **o), comp.seed + k))
        cands[name] = nets
    sels = [SelectInputs(None, net.inputs) for net in axes]
    return PDSwitching(p.kp, p.kd, ts=ts, candidates=cands,
                       inputs=[tuple(int(i) for i in s._idx) for s in sels], **sw.options())


def _build_baseline(cfg: ControllerConfig, ts: float, model, R_d):
    """A baseline kind, designed on ``model`` (the nominal crane) at line ``R_d`` [m], as
    the registry's entry of that name is, inside the config's limits."""
    from ..campaigns import baselines as B

    if model is None or R_d is None:
        raise ConfigError(f"config {cfg.name!r} of kind {cfg.kind!r} is designed on the crane "
                          f"it runs on: build it with model= (the nominal crane model) and "
                          f"R_d= (the line length [m])")
    p = model.params
    lim = cfg.limits
    u_lim = tuple(max(abs(a), abs(b)) for a, b in zip(lim.u_min, lim.u_max))
    trim = (0.0, 0.0, 0.0)
    if cfg.kind == "lqr+i":
        tol = {n: getattr(cfg.lqr, n) for n in ("state", "force", "integral")}
        inner = B.lqi_design(model, R_d, ts, tolerances=tol, u_max=u_lim)
    elif cfg.kind == "smc":
        inner = B.smc(p, ts, R_d, margin=cfg.smc.margin, **cfg.smc.gains())
    else:
        pos = cfg.position
        gains = {"kp": pos.kp, "kd": pos.kd, "ki": pos.ki}
        trim = pos.feedforward
        if cfg.kind == "pid+ff":
            inner = B.pid_ff(p, ts, gains=gains, u_max=u_lim)
        else:
            inner = B.shaped(cfg.kind.split("+")[0])(p, ts, R_d, V=cfg.shaper.V, gains=gains,
                                                      u_max=u_lim)
    out = Actuation(inner, lim, trim, ts=ts)
    out.name = cfg.name
    return out


def build_controller(cfg: ControllerConfig, ts: float = DEFAULT_TS, warn: bool = True, record=False,
                     model=None, R_d=None):
    """The controller ``cfg`` describes, for the sample time ``ts`` [s]. A baseline kind
    is designed on ``model`` (the nominal crane model) at the line length ``R_d`` [m]."""
    from .pd_fcmac import PDFCMAC
    from .pid import PD, PID

    if not isinstance(cfg, ControllerConfig):
        raise TypeError(f"build_controller needs a ControllerConfig, got {type(cfg).__name__}")
    if not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts > 0):
        raise ConfigError(f"ts must be a positive sample time in seconds, got {ts!r}")
    if cfg.is_baseline:
        return _build_baseline(cfg, ts, model, R_d)
    if warn:
        for w in check_effect(cfg):
            warnings.warn(w, stacklevel=2)
    p = cfg.position
    if p.kind == "pd":
        pos = PD(p.kp, p.kd, ts=ts)
    elif p.kind == "pid":
        u_lim = np.maximum(np.abs(cfg.limits.u_min), np.abs(cfg.limits.u_max))
        pos = PID(p.kp, p.kd, p.ki, ts=ts, u_max=u_lim)
    elif p.kind == "pd+switching":
        pos = _switching(p, cfg.compensator, cfg.switching, ts)
    else:
        sels = _networks(cfg.compensator)
        inner = PDFCMAC(p.kp, p.kd, ts=ts, networks=[s.net for s in sels], name="pd+fcmac",
                        record=record, inputs=[tuple(s._idx) for s in sels])
        pos = ConfiguredFCMAC(inner, sels)
    if cfg.adaptive_ff.active:  # on the reference the position law tracks
        from .adaptive_ff import AdaptiveFeedforward, adaptation_gains, prior_outside

        f = cfg.adaptive_ff
        gamma, s = adaptation_gains(p.kd, f.tau, cfg.limits.v_max, f.t_acc)
        u_lim = np.maximum(np.abs(cfg.limits.u_min), np.abs(cfg.limits.u_max))
        box = u_lim[:, None] / s
        th0 = f.theta0
        bad = prior_outside(th0, box)
        if bad is not None:
            i, j = bad
            key = ("m0", "fv0", "fc0", "b0")[j]
            raise ConfigError(f"adaptive_ff.{key}[{i}] = {th0[i, j]:g} is outside what the "
                              f"drive's force limit allows, |{key}[{i}]| <= {box[i, j]:g}")
        pos = AdaptiveFeedforward(pos, p.kp, p.kd, gamma, box, v_eps=f.v_eps, ts=ts,
                                  regressor=f.regressor, theta0=th0)
    a = cfg.antiswing
    if a.kind == "chapter":
        ctrl = Composite(pos, AntiSwingPID(a.kp, a.kd, a.ki, ts=ts))
    elif a.kind == "damper":
        ctrl = DampedComposite(pos, SwingDamper(zeta=a.zeta, composition=a.composition,
                                                lean=a.lean, t_return=a.t_return,
                                                kp=p.kp[:2], kd=p.kd[:2],
                                                max_shift=a.max_shift, ts=ts,
                                                entry_time=a.entry_time,
                                                lean_filter=a.lean_filter))
    else:
        ctrl = pos
    out = Actuation(ctrl, cfg.limits, p.feedforward, ts=ts)
    out.name = cfg.name
    return out


# ---- TOML ------------------------------------------------------------------------------


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_fmt(a) for a in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def dumps(cfg: ControllerConfig, header: str = "") -> str:
    """The config as TOML text (tables for the sections, ``[compensator.x]`` ...), after
    the ``header`` lines as comments."""
    lines = [f"# {h}".rstrip() for h in header.splitlines()]
    lines += ["# cranectl controller configuration (SI units: m, s, N, rad)",
              f"name = {_fmt(cfg.name)}"]
    if cfg.is_baseline:  # written only for a baseline: composite configs read as before
        lines.append(f"kind = {_fmt(cfg.kind)}")
    lines.append("")

    def table(prefix, obj):
        scalars = [(f.name, getattr(obj, f.name)) for f in fields(obj)
                   if not is_dataclass(getattr(obj, f.name))]
        lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {_fmt(v)}" for k, v in scalars)
        lines.append("")
        for f in fields(obj):
            v = getattr(obj, f.name)
            if is_dataclass(v):
                table(f"{prefix}.{f.name}", v)

    if cfg.is_baseline:
        for sect in KIND_SECTIONS[cfg.kind]:
            table(sect, getattr(cfg, sect))
        return "\n".join(lines)
    for sect in ("position", "compensator", "antiswing", "limits", "switching"):
        table(sect, getattr(cfg, sect))
    if cfg.adaptive_ff.active:  # written only when on: configs without it read as before
        table("adaptive_ff", cfg.adaptive_ff)
    return "\n".join(lines)


def _tuples(v):
    return tuple(v) if isinstance(v, list) else v


def _from(cls, d: dict, where: str):
    if not isinstance(d, dict):
        raise ConfigError(f"[{where}] must be a table, got {d!r}")
    names = {f.name: f for f in fields(cls)}
    kw = {}
    for k, v in d.items():
        if k not in names:
            raise ConfigError(f"[{where}] has an unknown key {k!r}; known: {', '.join(names)}")
        kw[k] = _tuples(v)
    return kw


def loads(text: str) -> ControllerConfig:
    """Parse TOML text into a validated :class:`ControllerConfig`."""
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"not valid TOML: {e}") from None
    except RecursionError:
        raise ConfigError("not a controller configuration: its arrays or tables are nested "
                          "too deeply") from None
    top = _from(ControllerConfig, d, "top level")
    kind = top.get("kind", "composite")
    if kind not in KINDS:
        raise ConfigError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    for sect in ("position", "compensator", "antiswing", "limits", "switching", "adaptive_ff",
                 "lqr", "smc", "shaper"):
        if sect in top and sect not in KIND_SECTIONS[kind]:
            raise ConfigError(f"[{sect}] has no meaning for kind = {kind!r} (it reads "
                              + ", ".join(f"[{x}]" for x in KIND_SECTIONS[kind]) + ")")
    for sect, cls in (("lqr", LQRConfig), ("smc", SMCConfig), ("shaper", ShaperConfig)):
        if sect in top:
            top[sect] = cls(**_from(cls, d[sect], sect))
    if "position" in top:
        pk = _from(PositionConfig, d["position"], "position")
        if kind in PID_KINDS:  # what it leaves out: the baselines' PID, as without [position]
            b = _baseline_position()
            pk = {"kind": "pid", "kp": b.kp, "kd": b.kd, "ki": b.ki, **pk}
        top["position"] = PositionConfig(**pk)
    if "compensator" in top:
        ck = _from(CompensatorConfig, d["compensator"], "compensator")
        for a in ("x", "y", "R"):
            if a in ck:
                ck[a] = NetworkConfig(**_from(NetworkConfig, ck[a], f"compensator.{a}"))
        top["compensator"] = CompensatorConfig(**ck)
    if "antiswing" in top:
        top["antiswing"] = AntiSwingConfig(**_from(AntiSwingConfig, d["antiswing"], "antiswing"))
    if "limits" in top:
        top["limits"] = LimitsConfig(**_from(LimitsConfig, d["limits"], "limits"))
    if "switching" in top:
        top["switching"] = SwitchingConfig(**_from(SwitchingConfig, d["switching"], "switching"))
    if "adaptive_ff" in top:
        top["adaptive_ff"] = AdaptiveFFConfig(**_from(AdaptiveFFConfig, d["adaptive_ff"],
                                                      "adaptive_ff"))
    return ControllerConfig(**top)


def load_config(path) -> ControllerConfig:
    """Read a TOML controller configuration; errors name the file and the bad value."""
    path = Path(path)
    try:
        st = os.stat(path)  # not open(): opening a FIFO would wait for a writer
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"config {str(path)!r} is not a regular file")
        if st.st_size > MAX_FILE_BYTES:
            raise ConfigError(f"config {str(path)!r} is {_size(st.st_size)}, larger than "
                              f"{_size(MAX_FILE_BYTES)}: not a controller configuration")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise ConfigError(f"config {str(path)!r} is larger than {_size(MAX_FILE_BYTES)}")
        text = raw.decode("utf-8")
    except OSError as e:
        raise ConfigError(f"cannot read config {str(path)!r}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a TOML text file (not UTF-8)") from None
    if not text.strip():
        raise ConfigError(f"{path}: the config file is empty; write at least one section "
                          "(a complete example: cranectl tune's output, or ControllerConfig().save)")
    try:
        return loads(text)
    except (ConfigError, TypeError) as e:
        raise ConfigError(f"{path}: {e}") from None


#: Where the configs shipped with the package live (``cranectl/configs/<name>.toml``).
CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"


def config_header(path) -> str:
    """The comment lines at the top of a TOML config file, without their ``#``."""
    out = []
    for line in Path(path).read_text().splitlines():
        if not line.startswith("#"):
            break
        out.append(line[1:].strip())
    return "\n".join(out)


def packaged_config_path(name: str) -> Path:
    p = CONFIG_DIR / f"{name}.toml"
    if not p.exists():
        avail = sorted(q.stem for q in p.parent.glob("*.toml")) if p.parent.exists() else []
        raise ConfigError(f"no packaged config {name!r}; available: {', '.join(avail) or 'none'}")
    return p


def packaged_config(name: str) -> ControllerConfig:
    """The config shipped with the package under ``name`` (e.g. ``chapter-tuned``)."""
    return load_config(packaged_config_path(name))


__all__ = ["ANTISWING_KINDS", "CHAPTER_INPUTS", "INPUT_SOURCES", "POSITION_KINDS", "Actuation",
           "AdaptiveFFConfig", "AntiSwingConfig", "CompensatorConfig", "ConfigError", "ControllerConfig",
           "LimitsConfig", "NetworkConfig", "PositionConfig", "build_controller", "check_effect",
           "dumps", "fitted_compensator", "load_config", "loads", "packaged_config",
           "ranges_for"]
