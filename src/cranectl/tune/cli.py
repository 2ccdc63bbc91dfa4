"""``cranectl tune``: argument parsing and the call into :func:`cranectl.tune.tune`."""

from __future__ import annotations

import math
import sys


def add_parser(sub, presets) -> None:
    t = sub.add_parser(
        "tune", help="tune a controller's parameters on the simulator, robustly",
        description="Tune a controller configuration with CMA-ES over a stated set of "
                    "scenarios (payload +-50 %, line lengths across the range, FCMAC seeds), "
                    "report it on held-out scenarios, and write the tuned TOML config. "
                    "Resumes from the checkpoint in --out unless --fresh.")
    from .._cli import add_plant_option

    add_plant_option(t)
    t.add_argument("--base", default=None, metavar="FILE",
                   help="TOML config (or the name of a packaged one) to start from "
                        "(default: one scaled to the crane's limits)")
    t.add_argument("--manoeuvre", default=None, choices=("circle", "p2p"),
                   help="the training runs' reference: the chapter's circle (--laps) or a "
                        "point-to-point transfer (--move-time, --hold); default circle")
    t.add_argument("--reference", default=None, metavar="FILE",
                   help="train on your own recorded reference instead: a CSV (header row "
                        "time,x_w,y_w,R; s and m) or .npz with those arrays, e.g. a run.csv "
                        "of cranectl run or simulate; its line is moved to each training "
                        "line, then --hold s at rest")
    t.add_argument("--laps", type=float, default=1.0, help="circle laps before the stop")
    t.add_argument("--move-time", type=float, default=20.0, help="p2p move time [s]")
    t.add_argument("--hold", type=float, default=6.0, help="seconds at rest after the stop")
    t.add_argument("--axes", default="xy", choices=("xy", "x", "y"),
                   help="p2p: the axes that move (xy: both, diagonally); default %(default)s")
    t.add_argument("--distance", type=float, default=0.0,
                   help="p2p: the move on each moved axis [m], centred in the travel (default "
                        "0: 60 %% of the travel)")
    t.add_argument("--hoist", type=float, default=0.0,
                   help="p2p: change of the line during the move [m], negative hoists up "
                        "(default %(default)s)")
    t.add_argument("--start", type=float, default=1.0,
                   help="p2p: time the move starts [s] (default %(default)s)")
    t.add_argument("--payload-range", type=_pair, default=(0.5, 1.5), metavar="LO,HI",
                   help="training payloads as factors of the crane's (default 0.5,1.5; held "
                        "out at a quarter and three quarters of the range)")
    t.add_argument("--line-range", type=_pair, default=(0.15, 0.85), metavar="LO,HI",
                   help="training line lengths as fractions of the line range (default "
                        "0.15,0.85; lines under 2 m: of the first metre)")
    t.add_argument("--lean-filter", type=float, default=None, metavar="SECONDS",
                   help="turn on the swing damper's lean estimate with this time constant "
                        "(a steady wind then leaves no drift; default: as the base config)")
    t.add_argument("--no-feedforward", action="store_true",
                   help="turn off the base's adaptive feed-forward (tune the rest of it "
                        "without one)")
    t.add_argument("--gain-range", type=float, default=10.0, metavar="FACTOR",
                   help="search the gains from base / FACTOR to base x FACTOR (default "
                        "%(default)s)")
    t.add_argument("--zeta-range", type=_pair, default=(0.2, 4.0), metavar="LO,HI",
                   help="search range of the swing damper's damping ratios (default 0.2,4)")
    t.add_argument("--t-return-range", type=_pair, default=(2.0, 60.0), metavar="LO,HI",
                   help="search range of the damper's return time [s] (default 2,60)")
    t.add_argument("--generations", type=int, default=6,
                   help="CMA-ES generations; each runs --popsize candidates on every training "
                        "scenario (default %(default)s)")
    t.add_argument("--popsize", type=int, default=6,
                   help="candidates per generation (default %(default)s)")
    t.add_argument("--seeds", type=int, default=1, help="FCMAC seeds of the nominal scenario")
    t.add_argument("--full", action="store_true", help="two more training lines at nominal payload")
    t.add_argument("--sigma0", type=float, default=0.2, help="initial CMA-ES step (unit cube)")
    t.add_argument("--seed", type=int, default=1, help="optimiser seed")
    t.add_argument("--gravity-prior", action="store_true",
                   help="start the line network's weights at the nominal payload's weight")
    t.add_argument("--peak-ref", type=float, default=1.0,
                   help="peak swing [deg] that costs as much as --e-ref of tracking error")
    t.add_argument("--residual-ref", type=float, default=0.5,
                   help="residual swing [deg] that costs as much as --e-ref of tracking error")
    t.add_argument("--e-ref", type=_e_ref, default=(5.0, 5.0, 5.0), metavar="MM[,MM,MM]",
                   help="tracking RMS error [mm] that costs one unit: one value for every "
                        "axis, or x_w,y_w,R")
    t.add_argument("--miss-weight", type=float, default=0.0,
                   help="weight of a missed reference: each metric over its reference "
                        "(--e-ref, --peak-ref, --residual-ref) above 1 adds this times its "
                        "squared excess (0: the plain sum)")
    t.add_argument("--sensor", default="ideal", choices=("ideal", "encoders"),
                   help="what the controller measures in the training runs: the state, or "
                        "the rig's encoder quantisation (10 um, 1.5 mrad; slower: these runs "
                        "take the per-sample loop)")
    from ..sim.conditions import PRESETS as _CONDITIONS

    t.add_argument("--conditions", default="noisy-delay",
                   help="what the training and held-out runs' controller measures, what the "
                        f"drive does, the wind: {', '.join(_CONDITIONS)} (default %(default)s;"
                        " 'ideal' with --sensor for the exact state or the encoders alone)")
    t.add_argument("--tv-ref", type=float, default=None, metavar="N/S",
                   help="scale of the command's total variation in the cost [N/s]; inf: not "
                        "scored (default: 25 per second of the mean of the crane's three "
                        "drive limits, 1000 N/s on the lab's 40 N drives)")
    t.add_argument("--sat-ref", type=float, default=0.01, metavar="FRACTION",
                   help="scale of the fraction of samples at a force limit in the cost; inf: "
                        "not scored (default %(default)s)")
    t.add_argument("--margins", type=_margins, default=(6.0, 30.0, 3.0), metavar="DB,DEG,SAMPLES",
                   help="targets for every candidate's gain, phase and delay margins (its "
                        "loop linearised at the middle of the training lines, under the "
                        "conditions without their delay; the delay target is at least one "
                        "sample over the conditions' delay); a miss costs in proportion; "
                        "none: not scored (default 6,30,3)")
    t.add_argument("--margin-weight", type=float, default=100.0,
                   help="cost of missing one margin entirely (default %(default)s)")
    t.add_argument("--h", type=float, default=2e-3, help="integration step [s]")
    t.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    t.add_argument("--out", default="cranectl-out/tune",
                   help="output folder, resumable (default %(default)s)")
    t.add_argument("--fresh", action="store_true", help="ignore a checkpoint in --out")
    t.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier tuning in --out (files cranectl "
                        "did not write are never replaced)")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=run)


def _e_ref(text: str) -> tuple[float, float, float]:
    """``--e-ref``: one value [mm] for the three axes, or three (x_w, y_w, R) separated by
    commas; each finite and > 0."""
    import argparse

    try:
        v = [float(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be one or three numbers [mm], got {text!r}") \
            from None
    if len(v) not in (1, 3) or not all(math.isfinite(e) and e > 0 for e in v):
        raise argparse.ArgumentTypeError(f"must be one or three numbers > 0 [mm], got {text!r}")
    return tuple(v * 3) if len(v) == 1 else tuple(v)


def _margins(text: str):
    """``--margins``: ``none``, or three finite numbers > 0 (dB, deg, samples)."""
    import argparse

    if text.strip().lower() == "none":
        return None
    try:
        v = [float(p) for p in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(e) and e > 0 for e in v):
        raise argparse.ArgumentTypeError(f"must be three numbers > 0 (gain dB, phase deg, "
                                         f"delay samples) or none, got {text!r}")
    return tuple(v)


def _pair(text: str) -> tuple[float, float]:
    """``LO,HI``: two finite numbers with LO <= HI."""
    import argparse

    try:
        v = [float(p) for p in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 2 or not all(math.isfinite(e) for e in v) or v[0] > v[1]:
        raise argparse.ArgumentTypeError(f"must be two numbers LO,HI with LO <= HI, got {text!r}")
    return v[0], v[1]


def _pair_text(p) -> str:
    return f"{p[0]:g},{p[1]:g}"


def _e_ref_text(e) -> str:
    return f"{e[0]:g}" if len(set(e)) == 1 else ",".join(f"{v:g}" for v in e)


def _command(a) -> str:
    """The command line that reproduces this tuning (every option that shapes it)."""
    parts = ["cranectl", "tune", "--plant", a.plant]
    parts += (["--reference", a.reference] if a.manoeuvre == "reference"
              else ["--manoeuvre", a.manoeuvre])
    if a.base:
        parts += ["--base", a.base]
    if a.manoeuvre == "circle":
        parts += ["--laps", f"{a.laps:g}"]
    elif a.manoeuvre == "p2p":
        parts += ["--move-time", f"{a.move_time:g}"]
        for opt, v, default in (("--axes", a.axes, "xy"), ("--distance", a.distance, 0.0),
                                ("--hoist", a.hoist, 0.0), ("--start", a.start, 1.0)):
            if v != default:
                parts += [opt, v if isinstance(v, str) else f"{v:g}"]
    if a.lean_filter is not None:
        parts += ["--lean-filter", f"{a.lean_filter:g}"]
    if a.no_feedforward:
        parts.append("--no-feedforward")
    for opt, v, default in (("--payload-range", a.payload_range, (0.5, 1.5)),
                            ("--line-range", a.line_range, (0.15, 0.85)),
                            ("--gain-range", a.gain_range, 10.0),
                            ("--zeta-range", a.zeta_range, (0.2, 4.0)),
                            ("--t-return-range", a.t_return_range, (2.0, 60.0))):
        if v != default:
            parts += [opt, _pair_text(v) if isinstance(v, tuple) else f"{v:g}"]
    parts += ["--hold", f"{a.hold:g}", "--generations", str(a.generations), "--popsize",
              str(a.popsize), "--seeds", str(a.seeds), "--sigma0", f"{a.sigma0:g}", "--seed",
              str(a.seed), "--e-ref", _e_ref_text(a.e_ref), "--peak-ref", f"{a.peak_ref:g}",
              "--residual-ref", f"{a.residual_ref:g}", "--h", f"{a.h:g}"]
    if a.miss_weight:
        parts += ["--miss-weight", f"{a.miss_weight:g}"]
    if a.sensor != "ideal":
        parts += ["--sensor", a.sensor]
    parts += ["--conditions", a.conditions, "--tv-ref", f"{a.tv_ref:g}", "--sat-ref",
              f"{a.sat_ref:g}"]
    parts += ["--margins", "none" if a.margins is None else ",".join(f"{v:g}" for v in a.margins)]
    if a.margins is not None and a.margin_weight != 100.0:
        parts += ["--margin-weight", f"{a.margin_weight:g}"]
    if a.full:
        parts.append("--full")
    if a.gravity_prior:
        parts.append("--gravity-prior")
    return " ".join(parts) + " --out DIR"


def run(a) -> int:
    from .._cli import UserError, plant_from_args
    from ..control.config import load_config, packaged_config
    from . import Manoeuvre, TuneSpec, default_space, standard_sets, tune
    from .base import base_config
    from .tuner import CostWeights

    try:
        import cma  # noqa: F401  (the optimiser is an extra)
    except ImportError:
        raise UserError("cranectl tune needs the cma package: pip install 'cranectl[tune]'") \
            from None
    params = plant_from_args(a)
    for n in ("generations", "popsize", "seeds"):
        if getattr(a, n) < 1:
            raise UserError(f"--{n} must be >= 1, got {getattr(a, n)!r}")
    if not (math.isfinite(a.sigma0) and 0 < a.sigma0 <= 1):
        raise UserError(f"--sigma0 must be in (0, 1], got {a.sigma0!r}")
    if not (math.isfinite(a.miss_weight) and a.miss_weight >= 0):
        raise UserError(f"--miss-weight must be >= 0, got {a.miss_weight!r}")
    for n in ("peak_ref", "residual_ref"):
        v = getattr(a, n)
        if not (math.isfinite(v) and v > 0):
            raise UserError(f"--{n.replace('_', '-')} must be > 0, got {v!r}")
    if not (math.isfinite(a.margin_weight) and a.margin_weight >= 0):
        raise UserError(f"--margin-weight must be a finite number >= 0, got {a.margin_weight!r}")
    if a.tv_ref is None:  # the crane's force scale: 25 / s x the mean drive limit
        a.tv_ref = float(f"{25.0 * sum(params.limits.u_max) / 3:.4g}")
    for n in ("tv_ref", "sat_ref"):
        v = getattr(a, n)
        if not (v > 0) or math.isnan(v):
            raise UserError(f"--{n.replace('_', '-')} must be > 0 (inf: not scored), got {v!r}")
    from ..sim.conditions import conditions as _conditions

    try:
        cond = _conditions(a.conditions).name
    except ValueError as e:
        raise UserError(f"--conditions: {e}") from None
    if cond != "ideal" and a.sensor != "ideal":
        raise UserError(f"--sensor {a.sensor} goes with --conditions ideal; --conditions "
                        f"{cond} has its own sensor")
    if a.workers is not None and a.workers < 1:
        raise UserError(f"--workers must be >= 1, got {a.workers!r}")
    from ..sim.checks import check_steps

    try:  # here, not in a worker process after the folder is made
        check_steps(TuneSpec.ts, a.h)
    except ValueError as e:
        raise UserError(f"--h: {e}") from None
    if a.base:
        base = load_config(a.base) if a.base.endswith(".toml") else packaged_config(a.base)
        if base.is_baseline:
            raise UserError(f"--base: the tuner tunes a composite config; {base.name!r} is of "
                            f"kind {base.kind!r}")
        from .._cli import check_config_fits

        check_config_fits(base, params, TuneSpec.ts)  # a base for another crane: adapt it
    else:
        base = base_config(params)
    if a.lean_filter is not None:
        from dataclasses import replace

        from ..control.config import ConfigError

        if not (math.isfinite(a.lean_filter) and a.lean_filter > 0):
            raise UserError(f"--lean-filter must be a time > 0 s, got {a.lean_filter!r}")
        if base.antiswing.kind != "damper":
            raise UserError(f"--lean-filter needs a base with the swing damper; {base.name!r} "
                            f"has antiswing kind {base.antiswing.kind!r}")
        try:
            base = replace(base, antiswing=replace(base.antiswing, lean_filter=a.lean_filter))
        except ConfigError as e:
            raise UserError(f"--lean-filter: {e}") from None
    if a.no_feedforward:
        from dataclasses import replace

        from ..control.config import AdaptiveFFConfig

        if not base.adaptive_ff.active:
            raise UserError(f"--no-feedforward: the base {base.name!r} has no adaptive "
                            "feed-forward to turn off")
        base = replace(base, adaptive_ff=AdaptiveFFConfig())
    if not (a.payload_range[0] > 0 and 0 <= a.line_range[0] and a.line_range[1] <= 1):
        raise UserError(f"--payload-range must be factors > 0 and --line-range fractions in "
                        f"[0, 1], got {_pair_text(a.payload_range)} and "
                        f"{_pair_text(a.line_range)}")
    if not (math.isfinite(a.gain_range) and a.gain_range > 1):
        raise UserError(f"--gain-range must be a factor > 1, got {a.gain_range!r}")
    if not (a.zeta_range[0] >= 0 and a.zeta_range[0] < a.zeta_range[1]):
        raise UserError(f"--zeta-range must be 0 <= LO < HI, got {_pair_text(a.zeta_range)}")
    if not (a.t_return_range[0] > 0 and a.t_return_range[0] < a.t_return_range[1]):
        raise UserError(f"--t-return-range must be 0 < LO < HI [s], got "
                        f"{_pair_text(a.t_return_range)}")
    recorded = ()
    if a.reference is not None:
        if a.manoeuvre is not None:
            raise UserError(f"--reference is the manoeuvre; leave out --manoeuvre "
                            f"{a.manoeuvre}")
        moved = [o for o, v, d in (("--axes", a.axes, "xy"), ("--distance", a.distance, 0.0),
                                   ("--hoist", a.hoist, 0.0), ("--start", a.start, 1.0),
                                   ("--move-time", a.move_time, 20.0), ("--laps", a.laps, 1.0))
                 if v != d]
        if moved:
            raise UserError(f"{', '.join(moved)} shape the p2p and circle manoeuvres; the "
                            f"recorded --reference is run as it is")
        from ..reference import load_recorded

        try:
            rec = load_recorded(a.reference)
        except ValueError as e:
            raise UserError(f"--reference: {e}") from None
        recorded = tuple(zip(rec.times.tolist(), *rec.positions.T.tolist()))
        a.manoeuvre = "reference"
    a.manoeuvre = a.manoeuvre or "circle"
    try:
        man = Manoeuvre(kind=a.manoeuvre, laps=a.laps, duration=a.move_time, hold=a.hold,
                        axes=a.axes, distance=a.distance, hoist=a.hoist, t0=a.start,
                        recorded=recorded, source=a.reference or "")
    except ValueError as e:
        raise UserError(f"the manoeuvre: {e}") from None
    train, held = standard_sets(params, n_seeds=a.seeds, full=a.full,
                                payloads=a.payload_range, lines=a.line_range)
    bad = man.check(params, [sc.R_d for sc in train + held])
    if bad:
        raise UserError(f"{'--reference' if recorded else '--distance / --hoist'}: {bad} of "
                        f"crane {params.name!r}")
    space = default_space(base, factor=a.gain_range, zeta=a.zeta_range,
                          t_return=a.t_return_range)
    spec = TuneSpec(params=params, base=base, space=space, train=tuple(train),
                    held_out=tuple(held), manoeuvre=man, generations=a.generations,
                    popsize=a.popsize, sigma0=a.sigma0, seed=a.seed, h=a.h,
                    gravity_prior=a.gravity_prior, sensor=a.sensor,
                    conditions=None if cond == "ideal" else cond,
                    weights=CostWeights(e_ref=tuple(1e-3 * e for e in a.e_ref), peak_ref=a.peak_ref,
                                        residual_ref=a.residual_ref,
                                        miss_weight=a.miss_weight, tv_ref=a.tv_ref,
                                        sat_ref=a.sat_ref, margins=a.margins,
                                        margin_weight=a.margin_weight))
    from .._io import OutputError, claim_output_dir
    from .tuner import CHECKPOINT, TUNE_FILES

    try:  # an unfinished tuning (its checkpoint alone) is continued without --overwrite
        out = claim_output_dir(a.out, "tune", TUNE_FILES, overwrite=a.overwrite,
                               resume=(CHECKPOINT,))
    except OutputError as e:
        raise UserError(str(e)) from None
    if a.fresh and (out / CHECKPOINT).exists():
        (out / CHECKPOINT).unlink()
    elif (out / CHECKPOINT).exists():
        from .tuner import _load_checkpoint

        _load_checkpoint(out / CHECKPOINT, spec)  # a bad one refused before anything else
    print(f"tuning {len(spec.space)} parameters of {base.name} on {params.name}: "
          f"{a.generations} generations x {a.popsize} candidates x {len(train)} scenarios",
          file=sys.stderr)
    res = tune(spec, out, workers=a.workers, progress=not a.quiet, command=_command(a))
    print(f"robust cost: base {res['base_cost']:.3f} -> tuned {res['best_cost']:.3f}")
    print(f"wrote {out}/tuned.toml, REPORT.md, scenarios.csv, history.csv, cost_history.png")
    return 0
