"""The one registry of named controllers, as the CLI and the experiments build them.

Each entry is a builder taking the common keyword options (sample time, force limits,
position gains, seed, the anti-swing scale, the compensator's size and learning gain)
and a one-line description. A model-based entry (``needs_model``) is designed on a
plant model that the caller passes in (``model=``, a :class:`cranectl.plant.CraneModel`);
the controllers themselves never import the plant.

New controllers add an entry with :func:`register`.

>>> from cranectl.control import registry
>>> c = registry.build("pid+antiswing", ts=0.01)
>>> c.name
'pid+antiswing'
>>> registry.build("magic")
Traceback (most recent call last):
...
ValueError: unknown controller 'magic'; choose one of pd, pd+antiswing, pid, pid+antiswing, ...
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .._layout import DEFAULT_TS
from .antiswing import AntiSwingPID, Composite, DampedComposite, SwingDamper
from .pid import CHAPTER_KD, CHAPTER_KI, CHAPTER_KP, PD, PDVFF, PID


@dataclass(frozen=True)
class Entry:
    """A named controller: ``builder(**options)`` and what it is."""

    builder: Callable
    doc: str
    needs_model: bool = False


#: name -> Entry, in the order the CLI lists them.
REGISTRY: dict[str, Entry] = {}


def register(name: str, builder: Callable, doc: str, needs_model: bool = False) -> None:
    """Add a named controller; ``builder`` takes the keyword options of :func:`build`."""
    if name in REGISTRY:
        raise ValueError(f"controller {name!r} is already registered")
    REGISTRY[name] = Entry(builder, doc, needs_model)


def _pd(o):
    return PD(o["kp"], o["kd"], ts=o["ts"])


def _pid(o):
    return PID(o["kp"], o["kd"], o["ki"], ts=o["ts"], u_max=o["u_max"])


def _fcmac(kind, law):
    def f(o):
        from .pd_fcmac import PDFCMAC, make_networks

        opts = {"memory_size": 4096} if kind == "albus" else {"law": law,
                                                             "n_rules": o["n_rules"]}
        nets = make_networks(kind=kind, k_w=o["k_w"], seed=o["seed"], **opts)
        return PDFCMAC(o["kp"], o["kd"], ts=o["ts"], networks=nets, record=o["record"],
                       name=f"pd+{kind}" + ("41" if law == "weights" else ""))

    return f


def _switching(o):
    from .ensemble import PDSwitching, candidate_networks

    return PDSwitching(o["kp"], o["kd"], ts=o["ts"],
                       candidates=candidate_networks(k_w=o["k_w"], seed=o["seed"]))


def _with_as(position):
    def f(o):
        return Composite(position(o), AntiSwingPID(ts=o["ts"], scale=o["antiswing_scale"]))

    return f


def _with_damper(position):
    def f(o):
        return DampedComposite(position(o), SwingDamper(kp=tuple(o["kp"])[:2],
                                                        kd=tuple(o["kd"])[:2], ts=o["ts"]))

    return f


#: Weights of the LQR baseline: Q = diag(1/dx^2) for the states' tolerable deviations
#: [m, rad, m/s, rad/s], R = diag(1/dF^2) [N], Q_i for the integrals of the position
#: errors [m s].
LQI_TOLERANCES = {"state": (0.01, 0.01, 0.02, 0.02, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1),
                  "force": (10.0, 10.0, 10.0), "integral": (0.02, 0.02, 0.02)}


def lqi_tolerances(params) -> dict:
    """Bryson's rule on the crane's own limits: the weights ``1 / tolerance^2`` of
    :data:`LQI_TOLERANCES`, scaled to the crane ``params`` (a
    :class:`~cranectl.plant.CraneParams`):

    - force: a quarter of each drive's limit (the headroom the chapter's 10 N of a 40 N
      drive leaves for friction, the swing and disturbances);
    - positions x_w, y_w, R: 1/150 of the shorter travel; their integrals: that over 2 s
      [m s];
    - speeds of x_w, y_w, R: a third of each drive's top speed (``limits.v_max``);
    - swing angles 0.02 rad and their rates 0.1 rad/s, on every crane (no travel sets
      them).

    On the ``chapter`` preset (40 N drives, 1.5 m travel, 0.3 m/s) this gives exactly
    :data:`LQI_TOLERANCES`, so its baseline is unchanged; on a heavier crane the force
    tolerance grows with the drives instead of staying at the lab rig's 10 N.
    """
    from ..campaigns.baselines import lqi_tolerances as bryson

    return bryson(params.limits)


def lqi_design(model, R_d: float, ts: float, tolerances=None, u_max=None):
    """LQR with integral action designed on ``model`` (a plant model handed in) linearised
    at the hanging payload, R = R_d, viscous friction only (Coulomb's sign has no
    linearisation at rest). It is the model-based alternative: it knows M_s, M_w, M_c, g
    and the viscous coefficients. Its weights: ``tolerances``, by default Bryson's rule on
    the crane's own limits (:func:`lqi_tolerances`). Its anti-windup limit: ``u_max``
    [N], by default the crane's drives."""
    from ..campaigns.baselines import lqi_design as design

    return design(model, R_d, ts, tolerances, u_max)


def _lqi(o):
    return lqi_design(o["model"], o["R_d"], o["ts"], u_max=o["u_max"])


for _name, _builder, _doc in (
    ("pd", _pd, "position PD (4.14 without compensation)"),
    ("pd+antiswing", _with_as(_pd), "PD with the anti-swing PID (4.7), (4.9)"),
    ("pid", _pid, "position PID with anti-windup"),
    ("pid+antiswing", _with_as(_pid), "PID with the anti-swing PID: the chapter's comparison"),
    ("pd+fcmac", _fcmac("fcmac", "full"), "PD with FCMAC compensation (4.14), Theorem 4.2 law"),
    ("pd+fcmac+antiswing", _with_as(_fcmac("fcmac", "full")),
     "the chapter's controller: PD + FCMAC (4.2) + anti-swing PID"),
    ("pd+fcmac41+antiswing", _with_as(_fcmac("fcmac", "weights")),
     "PD + FCMAC with the Theorem 4.1 law (weights only) + anti-swing"),
    ("pd+albus+antiswing", _with_as(_fcmac("albus", "full")),
     "PD + Albus CMAC compensation + anti-swing"),
    ("pd+damper", _with_damper(_pd), "PD with the redesigned swing damper (reference shift)"),
    ("pd+fcmac+damper", _with_damper(_fcmac("fcmac", "full")),
     "PD + FCMAC (4.2) with the redesigned swing damper (reference shift)"),
    ("pd+tiled", _fcmac("tiled", "full"),
     "PD with the tiled FCMAC of Section 4.2 (m=16, p=8, l=8), Theorem 4.2 law"),
    ("pd+tiled+antiswing", _with_as(_fcmac("tiled", "full")),
     "PD + tiled FCMAC (Section 4.2) + anti-swing PID"),
    ("pd+tiled+damper", _with_damper(_fcmac("tiled", "full")),
     "PD + tiled FCMAC (Section 4.2) with the redesigned swing damper"),
    ("pd+switching", _switching,
     "PD with six compensators in parallel (dense 10/20/50, tiled m=16/32, Albus), switched"),
    ("pd+switching+antiswing", _with_as(_switching),
     "PD + switching ensemble of compensators + anti-swing PID"),
    ("pd+vff", lambda o: PDVFF(o["kp"], o["kd"], ts=o["ts"]),
     "PD with velocity feed-forward on the reference (the drive's viscous friction)"),
):
    register(_name, _builder, _doc)
register("lqr+i", _lqi, "LQR with integral action, designed on the linearised crane",
         needs_model=True)


def _baseline(name):
    def f(o):  # built on the nominal model handed in (campaigns.baselines says how)
        from ..campaigns.baselines import build_baseline

        p = o["model"].params
        if o["u_max"] is not None and tuple(o["u_max"]) != tuple(p.limits.u_max):
            p = p.replace(limits=replace(p.limits, u_max=tuple(o["u_max"])))
        return build_baseline(name, p, ts=o["ts"], line=o["R_d"])

    return f


for _name, _doc in (
    ("pid+ff", "PID with the drive's nominal feedforward (the shapers' inner loop)"),
    ("zv+pid+ff", "ZV input shaper on the reference, re-tuned to the line, + PID + feedforward"),
    ("zvd+pid+ff", "ZVD input shaper on the reference, re-tuned to the line, + PID + feedforward"),
    ("ei+pid+ff", "EI input shaper (V = 5 %), re-tuned to the line, + PID + feedforward"),
    ("smc", "hierarchical sliding-mode anti-swing control (Wang et al. 2004)"),
    ("mpc", "nonlinear MPC on the crane model (real-time iterations, CasADi; needs casadi)"),
):
    register(_name, _baseline(_name), _doc, needs_model=True)


#: The registry's entries a config can describe (:data:`cranectl.control.config.KINDS`).
CONFIG_BASELINES = ("lqr+i", "smc", "pid+ff", "zv+pid+ff", "zvd+pid+ff", "ei+pid+ff")


def baseline_config(name: str, params):
    """The config of kind ``name`` that builds what ``build(name, model=CraneModel(params),
    R_d=...)`` builds on the crane ``params`` (a :class:`~cranectl.plant.CraneParams`):
    the crane's limits (drive forces, travel, line range, top speeds); for ``lqr+i`` the
    tolerances of Bryson's rule on them (:func:`lqi_tolerances`), for ``smc`` the gains
    of :data:`~cranectl.control.smc.SMC_GAINS`, for ``pid+ff`` and the shapers the PID's
    gains scaled to the crane (:func:`cranectl.campaigns.baselines.pid_ff_gains`) and
    the EI shaper's V = 5 %. Written to a file (``save``), it is the start to edit."""
    from ..campaigns.baselines import pid_ff_gains
    from .config import ControllerConfig, LimitsConfig, LQRConfig, PositionConfig

    if name not in CONFIG_BASELINES:
        raise ValueError(f"no config kind for controller {name!r}; the baselines written as "
                         f"configs are {', '.join(CONFIG_BASELINES)}")
    limits = LimitsConfig.of_crane(params, v_max=params.limits.v_max)
    extra = {}
    if name == "lqr+i":
        extra["lqr"] = LQRConfig(**lqi_tolerances(params))
    elif name != "smc":
        extra["position"] = PositionConfig(kind="pid", **pid_ff_gains(params))
    return ControllerConfig(name=name, kind=name, limits=limits, **extra)


def names() -> list[str]:
    return list(REGISTRY)


def describe() -> dict[str, str]:
    """name -> one-line description, for help texts."""
    return {n: e.doc for n, e in REGISTRY.items()}


def build(name: str, ts: float = DEFAULT_TS, u_max=None, kp=CHAPTER_KP, kd=CHAPTER_KD,
          ki=CHAPTER_KI, seed: int = 0, antiswing_scale: float = 1.0, n_rules: int = 20,
          k_w: float = 10.0, record: bool = False, model=None, R_d: float | None = None):
    """Build the named controller with position gains (kp, kd, ki) on (x_w, y_w, R)
    [N/m, N s/m, N/(m s)], sample time ``ts`` [s] and force limits ``u_max`` [N].

    ``u_max`` is kept: it is the anti-windup limit of an integrating law (pid, lqr+i,
    the baselines), and where it is tighter than the drives of ``model`` (or no model is
    given) the command is limited to it (:func:`force_limit`); without it the limit is
    the drives of ``model``, where the plant saturates (none without a model). More than
    the drives give is refused. A job builds through
    :func:`cranectl.control.builder.controller_for`, which takes the limits from the crane.

    ``antiswing_scale`` scales the chapter's anti-swing gains; ``n_rules``, ``k_w`` and
    ``record`` configure an FCMAC compensator. A model-based entry needs ``model`` (the
    plant it is designed on) and ``R_d`` [m], the line length it is linearised at.
    """
    try:
        entry = REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(REGISTRY)}") \
            from None
    if entry.needs_model and (model is None or R_d is None):
        raise ValueError(f"controller {name!r} is designed on the plant: pass model= and R_d=")
    drive = None if model is None else tuple(model.params.limits.u_max)
    if u_max is not None:
        u_max = tuple(float(v) for v in np.broadcast_to(np.asarray(u_max, float), 3))
        if not all(math.isfinite(v) and v > 0 for v in u_max):
            raise ValueError(f"u_max must be three finite forces > 0 [N], got {u_max!r}")
        if drive is not None and any(a > b * (1 + 1e-9) for a, b in zip(u_max, drive)):
            raise ValueError(f"u_max {list(u_max)} N asks for more than the drives of "
                             f"{model.params.name!r} give ({list(drive)} N)")
    opts = dict(ts=ts, u_max=drive if u_max is None else u_max, kp=kp, kd=kd, ki=ki,
                seed=seed, antiswing_scale=antiswing_scale, n_rules=n_rules, k_w=k_w,
                record=record, model=model, R_d=R_d)
    ctrl = entry.builder(opts)
    if u_max is not None and (drive is None or u_max != drive):
        ctrl = force_limit(ctrl, u_max)
    return ctrl


def force_limit(ctrl, u_max):
    """``ctrl`` with its command limited to ``|u| <= u_max`` [N] per axis (an actuation
    stage, :class:`~cranectl.control.config.Actuation`, which logs where it acts): a
    limit tighter than the drive's, which the plant's saturation would not keep."""
    from .config import Actuation, LimitsConfig

    u = tuple(float(v) for v in u_max)
    return Actuation(ctrl, LimitsConfig(u_min=tuple(-v for v in u), u_max=u), ts=ctrl.ts)


__all__ = ["CONFIG_BASELINES", "LQI_TOLERANCES", "REGISTRY", "Entry", "baseline_config",
           "build", "describe", "force_limit", "lqi_design", "lqi_tolerances", "names",
           "register"]
