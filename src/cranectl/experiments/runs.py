"""The runs of the chapter's experiment: which controllers, built from the one registry,
and running them (in worker processes when the setup asks for more than one).

Controllers: PD + FCMAC (Theorem 4.2 law) with the PID anti-swing, the main run, against
PID + anti-swing, and the ablations PD, PD + anti-swing, PD + FCMAC without anti-swing,
Theorem 4.1 against 4.2, the Albus CMAC in place of the FCMAC, the model-based LQR
baseline, and the anti-swing gains scaled (``antiswing_scales``) to vary the coupling
for claim 4.

Under the ``tuned`` reading the same roles are filled from the committed tuned config
(:func:`tuned_specs`): its PD + FCMAC + swing damper is the main run, and the ablations
switch its parts off (no damper; PD without the compensator; PID in place of PD + FCMAC)
or scale the damper's target damping ratio (the coupling of claim 4). The Albus and LQR
runs are not repeated (the LQR baseline does not depend on the reading).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, replace
from typing import Any

from ..control.builder import controller_for
from ..plant import CraneModel, preset
from ..sim import simulate
from ..sim.batch import pool_map
from .setup import TUNED, ChapterSetup, gains, tuned_config


@dataclass(frozen=True)
class RunSpec:
    key: str  # unique name of the run, "<reading>/<base key>"
    label: str
    controller: str  # registry name
    antiswing: float = 1.0  # scale of the chapter's anti-swing gains (if the controller has it)
    reading: str = "faithful"
    record: bool = False
    config: Any = None  # a ControllerConfig: built from it instead of the registry name

    @property
    def base(self) -> str:
        """The key without its reading."""
        return self.key.split("/", 1)[-1]


#: What each run is for, by base key: the report draws its figures from these.
ROLES = {"main": "fcmac42+as", "pid": "pid+as", "lyapunov": "fcmac41+as",
         "no_antiswing": "fcmac42", "pd": "pd", "pd_antiswing": "pd+as"}

#: The runs compared in the error figure and the metrics table, by base key.
COMPARED = ("pd", "pd+as", "fcmac42", "fcmac42+as", "fcmac41+as", "albus+as", "pid+as", "lqr+i")


def scaled_key(base: str, scale: float) -> str:
    """The base key of ``base`` with the anti-swing gains scaled by ``scale``."""
    return base if scale == 1.0 else f"{base}*{scale:g}"


def tuned_specs(setup: ChapterSetup) -> list[RunSpec]:
    """The runs of the tuned reading, each a variation of the committed tuned config."""
    from ..control.config import AntiSwingConfig

    cfg = tuned_config(setup.tuned_config)
    pos, comp, aws = cfg.position, cfg.compensator, cfg.antiswing
    g = gains(TUNED, setup)
    no_as = AntiSwingConfig(kind="none")
    pd = replace(pos, kind="pd")
    pid = replace(pos, kind="pid", ki=tuple(float(v) for v in g["ki"]))
    w41 = replace(comp, **{a: replace(getattr(comp, a), law="weights") for a in ("x", "y", "R")})

    def c(**kw):
        return cfg.replace(**kw)

    base = [
        RunSpec("pd", "PD (tuned gains)", "config", config=c(position=pd, antiswing=no_as)),
        RunSpec("pd+as", "PD + swing damper (tuned)", "config", config=c(position=pd)),
        RunSpec("fcmac42", "PD + FCMAC (tuned), no swing damper", "config",
                config=c(antiswing=no_as)),
        RunSpec("fcmac42+as", "PD + FCMAC + swing damper (tuned config)", "config", config=cfg),
        RunSpec("fcmac41+as", "tuned config, Thm 4.1 law (weights only)", "config",
                config=c(compensator=w41), record=True),
        RunSpec("pid+as", "PID + swing damper (tuned gains)", "config", config=c(position=pid)),
    ]
    if any(getattr(comp, a).law != "full" for a in ("x", "y", "R")):  # the law it left
        w42 = replace(comp, **{a: replace(getattr(comp, a), law="full") for a in ("x", "y", "R")})
        base.append(RunSpec("fcmac42law+as", "tuned config, Thm 4.2 law (centres, widths learn)",
                            "config", config=c(compensator=w42)))
    for s in setup.antiswing_scales:
        if s == 1.0:
            continue
        z = replace(aws, zeta=tuple(s * v for v in aws.zeta))
        base.append(RunSpec(scaled_key("pid+as", s), f"PID + swing damper, zeta x{s:g}",
                            "config", config=c(position=pid, antiswing=z)))
        base.append(RunSpec(scaled_key("fcmac42+as", s), f"tuned config, zeta x{s:g}",
                            "config", config=c(antiswing=z)))
    return base


def run_specs(setup: ChapterSetup) -> list[RunSpec]:
    specs = []
    for rd in setup.readings:
        if rd == TUNED:
            specs += [replace(b, reading=rd, key=f"{rd}/{b.key}") for b in tuned_specs(setup)]
            continue
        base = [
            RunSpec("pd", "PD", "pd"),
            RunSpec("pd+as", "PD + anti-swing", "pd+antiswing"),
            RunSpec("fcmac42", "PD + FCMAC (Thm 4.2), no anti-swing", "pd+fcmac"),
            RunSpec("fcmac42+as", "PD + FCMAC (Thm 4.2) + anti-swing", "pd+fcmac+antiswing"),
            RunSpec("fcmac41+as", "PD + FCMAC (Thm 4.1) + anti-swing", "pd+fcmac41+antiswing",
                    record=True),
            RunSpec("albus+as", "PD + Albus CMAC + anti-swing", "pd+albus+antiswing"),
            RunSpec("pid+as", "PID + anti-swing", "pid+antiswing"),
            RunSpec("lqr+i", "LQR with integral action (model-based baseline)", "lqr+i"),
        ]
        for s in setup.antiswing_scales:
            if s == 1.0:
                continue
            base.append(RunSpec(scaled_key("pid+as", s), f"PID + anti-swing x{s:g}",
                                "pid+antiswing", antiswing=s))
            base.append(RunSpec(scaled_key("fcmac42+as", s),
                                f"PD + FCMAC (4.2) + anti-swing x{s:g}", "pd+fcmac+antiswing",
                                antiswing=s))
        specs += [replace(b, reading=rd, key=f"{rd}/{b.key}") for b in base]
    if "lambda" not in setup.readings:  # the fixed baselines of the targets run under it
        specs += [RunSpec("lambda/pd+as", "PD + anti-swing", "pd+antiswing", reading="lambda"),
                  RunSpec("lambda/fcmac42", "PD + FCMAC (Thm 4.2), no anti-swing", "pd+fcmac",
                          reading="lambda"),
                  RunSpec("lambda/lqr+i", "LQR with integral action (model-based baseline)",
                          "lqr+i", reading="lambda")]
    return specs


def build_controller(spec: RunSpec, setup: ChapterSetup, params=None):
    """The controller of one run, on the crane ``params`` (default: the setup's preset)."""
    p = params if params is not None else preset(setup.preset)
    if spec.config is not None:
        return controller_for(spec.config, p, setup.ts, warn=False, record=spec.record,
                              R_d=setup.R_d)
    g = gains(spec.reading, setup)
    return controller_for(spec.controller, p, setup.ts, kp=g["kp"], kd=g["kd"], ki=g["ki"],
                          seed=setup.seed, antiswing_scale=spec.antiswing,
                          n_rules=setup.n_rules, k_w=setup.k_w, record=spec.record,
                          R_d=setup.R_d)


def lqi_baseline(setup: ChapterSetup, params=None):
    """The model-based baseline of the experiment (the registry's ``lqr+i``)."""
    p = params if params is not None else preset(setup.preset)
    return controller_for("lqr+i", p, setup.ts, R_d=setup.R_d)


def run_one(spec: RunSpec, setup: ChapterSetup):
    params = preset(setup.preset)
    ctrl = build_controller(spec, setup, params)
    res = simulate(CraneModel(params), ctrl, setup.reference(), setup.duration, ts=setup.ts,
                   h=setup.h, meta={"run": spec.key, "label": spec.label, "seed": setup.seed,
                                    "reading": spec.reading})
    return spec, res


def run_all(setup: ChapterSetup, progress=None) -> dict[str, tuple]:
    """Run every spec, in parallel worker processes when ``setup.workers > 1``. The
    workers die with this process (even on SIGKILL) and are killed at once when it is
    interrupted, not after the runs they hold."""
    specs = run_specs(setup)
    out = {}
    jobs = [(s, setup) for s in specs]
    if setup.workers > 1:
        with contextlib.closing(pool_map(run_one, jobs, setup.workers)) as done:
            for i, (_, (spec, res)) in enumerate(done):
                out[spec.key] = (spec, res)
                if progress:
                    progress((i + 1) / len(jobs))
        out = {s.key: out[s.key] for s in specs}  # in the order of the specs
    else:
        for i, j in enumerate(jobs):
            spec, res = run_one(*j)
            out[spec.key] = (spec, res)
            if progress:
                progress((i + 1) / len(jobs))
    return out


__all__ = ["COMPARED", "ROLES", "RunSpec", "build_controller", "lqi_baseline", "run_all",
           "run_one", "run_specs", "scaled_key", "tuned_specs"]
