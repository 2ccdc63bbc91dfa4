"""The chapter job's look at realistic conditions: the tuned reading's config and the
drive-friendly one (``chapter-drive``) beside the nominal-model baselines, on the job's
circle, measured through the noisy sensor (encoders + 0.5 mm / 2 mrad + estimated rates)
with and without a 20 ms command delay, and each config's stability margins.

It is not part of the reproduction (the chapter's rig measured what it measured): it says
how the controllers the job judges would fare on a drive. The metrics are those of
``benchmarks/bench_realistic.py`` (which runs the held-out scenarios): the command's total
variation [N/s], the fraction of samples at a force limit after the first second, the
fraction with a force step above 5 N, the tracking ISE [m^2 s] and the peak and residual
swing [deg].
"""

from __future__ import annotations

from dataclasses import asdict

#: (label, packaged config name or registry name) of the controllers compared.
CONTROLLERS = (("tuned", None), ("drive", "chapter-drive"), ("lqr+i", "lqr+i"),
               ("pid+ff", "pid+ff"))
CONDITIONS = ("noisy", "noisy-delay")
#: The configs whose margins the report gives (the tuned reading's is added).
MARGIN_CONFIGS = ("chapter-drive",)


def realistic_jobs(setup) -> list[tuple[str, str]]:
    """(label, conditions) of every run; none where the preset is not the chapter's (the
    configs were made for it)."""
    if setup.preset != "chapter":
        return []
    return [(label, cond) for cond in CONDITIONS for label, _ in CONTROLLERS]


def _controller(label: str, setup, params):
    from ..control.builder import controller_for
    from .setup import tuned_config

    name = dict(CONTROLLERS)[label]
    what = tuned_config(setup.tuned_config) if label == "tuned" else name
    return controller_for(what, params, setup.ts, R_d=setup.R_d, warn=False)


def run_realistic(label: str, cond: str, setup) -> dict:
    """One run's row."""
    from ..metrics import drive_metrics, run_metrics, step_fraction
    from ..plant import CraneModel, preset
    from ..sim.loop import simulate

    params = preset(setup.preset)
    ref = setup.reference()
    T = ref.t_stop + setup.hold
    res = simulate(CraneModel(params), _controller(label, setup, params), ref, T, ts=setup.ts,
                   h=setup.h, conditions=cond, seed=setup.seed)
    tv, at = drive_metrics(res)
    steps = step_fraction(res, 5.0)
    m = run_metrics(res, ref.t_stop)
    return {"controller": label, "conditions": cond, "status": res.status, "tv": tv,
            "at_limit": at, "steps5": steps, "ise": m["ise"], "peak": m["peak_swing"],
            "residual": m["residual_swing"], "engine": res.meta.get("engine")}


def margin_rows(setup) -> dict:
    """Config name -> its margins per axis (dicts) under the lab rig's sensing."""
    if setup.preset != "chapter":
        return {}
    from ..control.config import packaged_config
    from ..margins import margins
    from ..plant import preset
    from .setup import tuned_config

    cfgs = {setup.tuned_config: tuned_config(setup.tuned_config)}
    cfgs.update((n, packaged_config(n)) for n in MARGIN_CONFIGS)
    return {n: [asdict(m) for m in margins(c, preset(setup.preset), setup.R_d, setup.ts, "lab")]
            for n, c in cfgs.items()}


__all__ = ["CONDITIONS", "CONTROLLERS", "margin_rows", "realistic_jobs", "run_realistic"]
