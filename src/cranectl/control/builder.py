"""The one way a job builds a controller: a name or a config, plus the crane it runs on.

:func:`controller_for` takes what the user named (a registry name, a
:class:`~cranectl.control.config.ControllerConfig`, a TOML path or a packaged config's
name) and the crane (:class:`~cranectl.plant.CraneParams`), and builds the controller
at the sample time ``ts``. The crane's limits are the one source of its forces:

- a registry controller keeps to the crane's drives, ``params.limits.u_max`` (the
  anti-windup limit of its integrating laws; the plant saturates there), or to a
  tighter ``u_max`` when one is asked for;
- a config may only tighten the drives: a force limit beyond the crane's is limited to
  the drive and said so (a :class:`DriveLimitWarning` naming the value). The command
  line refuses such a config before it gets here
  (:func:`cranectl.control.fit.check_fit`); a batch, a campaign or the tuner builds it
  within the drive.

A model-based controller (``lqr+i``, the baselines) is designed on the crane itself, or
on ``nominal`` when the run's crane is a perturbed sample of it (a campaign).

>>> from cranectl.plant import preset
>>> controller_for("pid+antiswing", preset("chapter")).name
'pid+antiswing'
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

from .._layout import DEFAULT_TS

AXES = ("x", "y", "R")


class DriveLimitWarning(UserWarning):
    """A controller asked for more force than the crane's drive gives."""


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


def within_drive(u_max, drive, what: str, crane: str = "the crane") -> tuple[tuple, list[str]]:
    """``u_max`` [N] per axis limited to ``drive`` [N], and one line if it asked for more
    than a drive gives (``what`` names the asking value, e.g. ``u_max``)."""
    u = tuple(float(v) for v in u_max)
    d = tuple(float(v) for v in drive)
    if len(u) != 3:
        raise ValueError(f"{what} must be three forces [N], got {u_max!r}")
    over = [k for k, (a, b) in enumerate(zip(u, d)) if abs(a) > b * (1 + 1e-9)]
    if not over:
        return u, []
    return (tuple(b if k in over else a for k, (a, b) in enumerate(zip(u, d))),
            [f"{what} = {_fmt(u)} N asks for more than the drives of {crane} give "
             f"({_fmt(d)} N) on {', '.join(AXES[k] for k in over)}: limited to the drives"])


def config_within_drive(cfg, params):
    """``cfg`` with its force limits inside the drives of crane ``params`` (a drive's
    ``u_max`` bounds both ``u_max`` and ``-u_min``), and one line if it asked for more."""
    lim, drive = cfg.limits, params.limits.u_max
    over = [k for k in range(3)
            if max(lim.u_max[k], -lim.u_min[k]) > drive[k] * (1 + 1e-9)]
    if not over:
        return cfg, []
    hi = tuple(min(a, b) for a, b in zip(lim.u_max, drive))
    lo = tuple(max(a, -b) for a, b in zip(lim.u_min, drive))
    note = (f"config {cfg.name!r} asks for more force than the drives of crane "
            f"{params.name!r} give ({_fmt(drive)} N) on {', '.join(AXES[k] for k in over)}: "
            f"limits.u_min = {_fmt(lim.u_min)}, limits.u_max = {_fmt(lim.u_max)} N are "
            f"limited to the drives")
    return replace(cfg, limits=replace(lim, u_min=lo, u_max=hi)), [note]


def as_config(what):
    """The :class:`~cranectl.control.config.ControllerConfig` of ``what``: itself, a TOML
    file's (a path ending in ``.toml``) or a packaged config's (by name)."""
    from .config import CONFIG_DIR, ControllerConfig, load_config, packaged_config

    if isinstance(what, ControllerConfig):
        return what
    if not isinstance(what, (str, Path)):
        raise TypeError(f"a controller is a registry name or a config, got "
                        f"{type(what).__name__}")
    text = str(what)
    if text.endswith(".toml"):
        return load_config(text)
    if not (CONFIG_DIR / f"{text}.toml").exists():
        from .registry import names

        raise ValueError(f"unknown controller {text!r}; choose one of {', '.join(names())} "
                         f"or a config (a .toml file, or a packaged one: "
                         f"{', '.join(sorted(p.stem for p in CONFIG_DIR.glob('*.toml')))})")
    return packaged_config(text)


def controller_for(what, params, ts: float = DEFAULT_TS, *, u_max=None, R_d: float = 0.6,
                   seed: int | None = None, nominal=None, warn: bool = True,
                   record: bool = False, **options):
    """The controller ``what`` on the crane ``params`` at sample time ``ts`` [s].

    ``what``: a registry name (:mod:`cranectl.control.registry`, built with the keyword
    ``options``: gains ``kp``, ``kd``, ``ki``, ``antiswing_scale``, ``n_rules``,
    ``k_w``), a :class:`~cranectl.control.config.ControllerConfig`, a TOML path or a
    packaged config's name. ``u_max`` [N]: force limits tighter than the crane's drives
    (default: the drives; more than a drive gives is limited to it, with a
    :class:`DriveLimitWarning`). ``seed``: the compensator's initial weights (for a
    config, it replaces the config's own; None keeps it). ``nominal``: the crane a
    model-based controller is designed on (default ``params``), ``R_d`` [m] the line
    length it is linearised at. ``warn``: a config's inert-compensator warnings
    (:func:`~cranectl.control.config.check_effect`); ``record``: an FCMAC compensator
    keeps its activations for the figures.
    """
    from ..plant import CraneParams

    if not isinstance(params, CraneParams):
        raise TypeError(f"controller_for needs the crane's CraneParams, got {type(params).__name__}")
    drive = params.limits.u_max
    from . import registry

    if isinstance(what, str) and what in registry.REGISTRY:
        lim, notes = (drive, []) if u_max is None else within_drive(
            u_max, drive, "u_max", f"crane {params.name!r}")
        for n in notes:
            warnings.warn(n, DriveLimitWarning, stacklevel=2)
        from ..plant import CraneModel

        design = CraneModel(nominal if nominal is not None else params)
        return registry.build(what, ts=ts, u_max=lim, seed=0 if seed is None else seed,
                              record=record, model=design, R_d=R_d, **options)
    if options:
        raise TypeError(f"a config carries its own gains and options; got {sorted(options)}")
    from .config import build_controller

    cfg = as_config(what)
    if seed is not None:
        cfg = replace(cfg, compensator=replace(cfg.compensator, seed=int(seed)))
    if u_max is not None:
        lim = cfg.limits
        hi = tuple(min(a, float(b)) for a, b in zip(lim.u_max, u_max))
        lo = tuple(max(a, -float(b)) for a, b in zip(lim.u_min, u_max))
        cfg = replace(cfg, limits=replace(lim, u_min=lo, u_max=hi))
    cfg, notes = config_within_drive(cfg, params)
    for n in notes:
        warnings.warn(n, DriveLimitWarning, stacklevel=2)
    if cfg.is_baseline:  # a baseline's config: designed on the (nominal) crane as well
        from ..plant import CraneModel

        return build_controller(cfg, ts=ts, warn=warn, record=record,
                                model=CraneModel(nominal if nominal is not None else params),
                                R_d=R_d)
    return build_controller(cfg, ts=ts, warn=warn, record=record)


__all__ = ["DriveLimitWarning", "as_config", "config_within_drive", "controller_for",
           "within_drive"]
