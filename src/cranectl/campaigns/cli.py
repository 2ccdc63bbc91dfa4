"""``cranectl campaign``: the command line of the campaigns (parsing only; the work is
done by :mod:`cranectl.campaigns.engine`)."""

from __future__ import annotations

from pathlib import Path

from .._cli import UserError, _seed, _workers
from .._layout import DEFAULT_TS
from .design import MANOEUVRES


def _names(text: str, what: str) -> tuple[str, ...]:
    items = tuple(t.strip() for t in text.split(",") if t.strip())
    if not items:
        raise UserError(f"{what} must name at least one, got {text!r}")
    return items


def _limits(items) -> tuple[tuple[str, int], ...]:
    out = []
    for it in items or []:
        name, sep, val = it.partition("=")
        try:
            n = int(val)
        except ValueError:
            n = None
        if not sep or n is None:
            raise UserError(f"--limit takes CONTROLLER=SAMPLES, got {it!r}")
        out.append((name, n))
    return tuple(out)


DEFAULT_CONTROLLERS = "pid+antiswing,pd+fcmac+antiswing,tuned,zvd+pid+ff,smc"


def _config(entry: str, preset: str) -> tuple[str, str]:
    """(label, TOML text) of a controller entry that is not a registry name: ``tuned``
    (the packaged tuned config of the preset, ``<preset>-tuned``), the name of a packaged
    config, or a path to a TOML file (labelled by its stem)."""
    from ..control.config import ConfigError, loads, packaged_config_path

    if entry.endswith(".toml"):
        path, label = Path(entry), Path(entry).stem
    else:
        name = f"{preset}-tuned" if entry == "tuned" else entry
        try:
            path = packaged_config_path(name)
        except ConfigError as e:
            from ..control import registry

            if entry == "tuned":
                raise UserError(f"--controllers: 'tuned' names the preset's tuned config, and "
                                f"preset {preset!r} has none ({e}); tune one with cranectl "
                                "tune and pass its FILE.toml") from None
            raise UserError(f"unknown controller {entry!r}: neither a registry name "
                            f"({', '.join(registry.names())}) nor a config ({e}) nor a "
                            "FILE.toml") from None
        label = name
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"--controllers: cannot read config {str(path)!r}: "
                        f"{getattr(e, 'strerror', None) or e}") from None
    try:
        loads(text)
    except ConfigError as e:
        raise UserError(f"--controllers: config {str(path)!r}: {e}") from None
    return label, text


def resolve_controllers(text: str, preset: str, from_file: bool = False,
                        ts: float = DEFAULT_TS):
    """The campaign's controller labels and its ``(label, TOML)`` configs from the
    ``--controllers`` text. ``all``: every registry controller and the preset's packaged
    tuned config, if it has one. ``from_file``: ``preset`` is the name of a crane file's
    crane (its tuned config is ``<name>-tuned``, if packaged), not checked as a preset."""
    from ..control import registry
    from ..control.config import CONFIG_DIR
    from ..plant import preset as known_preset

    if not from_file:
        try:
            known_preset(preset)
        except ValueError as e:
            raise UserError(f"--preset: {e}") from None
    if text is None:  # the default: the preset's tuned config where it has one
        have = (CONFIG_DIR / f"{preset}-tuned.toml").exists()
        text = DEFAULT_CONTROLLERS if have else DEFAULT_CONTROLLERS.replace(",tuned", "")
    if text == "all":
        entries = list(registry.names())
        if (CONFIG_DIR / f"{preset}-tuned.toml").exists():
            entries.append("tuned")
    else:
        entries = list(_names(text, "--controllers"))
    labels, configs = [], []
    for e in entries:
        if e in registry.REGISTRY:
            labels.append(e)
        elif e.startswith("policy:"):  # a policy by name, tried once here
            from ..interop.policy import policy_controller

            try:
                policy_controller(e, ts=ts)
            except ValueError as err:
                raise UserError(f"--controllers: {err}") from None
            labels.append(e)
        else:
            label, toml = _config(e, preset)
            if label in registry.REGISTRY:
                raise UserError(f"--controllers: config {e!r} has the name of a registry "
                                "controller; rename the file")
            labels.append(label)
            if label not in dict(configs):
                configs.append((label, toml))
    return tuple(labels), tuple(configs)


def cmd_campaign(a) -> int:
    from . import CampaignConfig, run_campaign
    from .engine import dask_executor

    from .._cli import plant_from_args
    from ..plant import PRESETS, dumps_plant

    params = plant_from_args(a)
    from_file = a.plant not in PRESETS
    controllers, configs = resolve_controllers(a.controllers, params.name, from_file, a.ts)
    from .._cli import check_config_fits
    from ..control.config import loads

    for _, toml in configs:  # every config checked against the nominal crane before any run
        check_config_fits(loads(toml), params, a.ts)
    limits = _limits(a.limit)
    if a.conditions:
        from ..sim.conditions import conditions as _conditions

        try:
            _conditions(a.conditions)
        except ValueError as e:
            raise UserError(f"--conditions: {e}") from None
    if a.controllers == "all" and "mpc" in controllers and not any(n == "mpc" for n, _ in limits):
        limits += (("mpc", min(a.samples, 10)),)  # stated in the help and the summary
    cfg = CampaignConfig(controllers=controllers, reference=a.reference or controllers[0],
                         samples=a.samples, seed=a.seed, manoeuvres=_names(a.manoeuvres,
                                                                           "--manoeuvres"),
                         preset=params.name, plant=dumps_plant(params) if from_file else "",
                         ts=a.ts, time_scale=a.time_scale, limits=limits,
                         gains=a.gains, configs=configs, conditions=a.conditions or "")
    from .report import FORMATS

    if a.format not in FORMATS:
        raise UserError(f"--format must be one of {', '.join(FORMATS)}, got {a.format!r}")
    if a.format == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise UserError("--format parquet needs pyarrow: pip install 'cranectl[campaign]'") \
                from None
    client = None
    executor = None
    if a.scheduler:
        try:
            executor, client = dask_executor(a.scheduler)
        except ImportError as e:
            raise UserError(str(e)) from None
    try:
        info = run_campaign(cfg, Path(a.out), executor=executor, workers=a.workers,
                            progress=not a.quiet, fmt=a.format, plots=not a.no_plots)
    finally:
        if client is not None:
            client.close()
    print(f"{info['run_now']} runs now, {info['found_done']} found done, of {info['total']} "
          f"({info['wall_s']:.1f} s)")
    print(f"wrote {a.out}/summary.md, {Path(info['paths']['results']).name}"
          + (", box_*.png" if not a.no_plots else ""))
    return 0


def add_parser(sub, presets) -> None:
    m = sub.add_parser(
        "campaign", help="paired Monte Carlo campaign of controllers over an uncertain crane",
        description="Every controller over the same samples of payload, line length, friction, "
                    "sensor noise, a push and wind, on each manoeuvre; paired comparisons "
                    "against a reference controller. Run the same command again to resume.")
    m.add_argument("--out", default="cranectl-out/campaign",
                   help="output folder, resumable (default %(default)s)")
    m.add_argument("--controllers", default=None,
                   help="comma-separated registry names or configs ('tuned': the preset's "
                        "packaged tuned config; a packaged config's name; a FILE.toml), or "
                        "'all' (every registry controller and 'tuned'; mpc runs on the first "
                        "10 samples unless --limit says otherwise); default "
                        f"{DEFAULT_CONTROLLERS} ('tuned' where the preset has one). A policy "
                        "obs -> forces: policy:FILE.npz, policy:MODULE:FACTORY or "
                        "policy:FILE.py:FACTORY (see cranectl simulate --help)")
    m.add_argument("--reference", default=None,
                   help="controller the paired differences are taken against (default: the first)")
    m.add_argument("--samples", type=int, default=20, help="number of samples (default %(default)s)")
    m.add_argument("--seed", type=_seed, default=0, help="random seed, an integer >= 0")
    m.add_argument("--manoeuvres", default=",".join(MANOEUVRES),
                   help=f"comma-separated, of {', '.join(MANOEUVRES)} (default all)")
    m.add_argument("--limit", action="append", metavar="CONTROLLER=SAMPLES",
                   help="run CONTROLLER on the first SAMPLES samples only (a slow baseline)")
    m.add_argument("--time-scale", type=float, default=1.0,
                   help="scale every manoeuvre's durations (< 1: faster, a quick look)")
    m.add_argument("--gains", default="lambda", help="reading of the chapter's PD/PID gains")
    from .._cli import add_plant_option

    add_plant_option(m)
    m.add_argument("--ts", type=float, default=0.01, help="controller sample time [s]")
    from ..sim.conditions import PRESETS as _CONDITIONS

    m.add_argument("--conditions", default=None, metavar="NAME",
                   help=f"realistic conditions on top of every sample ({', '.join(_CONDITIONS)}): "
                        "their sensing replaces the sampled sensor noise, their drive delay "
                        "and lag are added, their wind adds to the sampled push and wind "
                        "(default: none)")
    m.add_argument("--workers", type=_workers, default=None,
                   help="local worker processes (default: the cores)")
    m.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this Dask scheduler instead (needs cranectl[campaign])")
    m.add_argument("--format", default="auto", help="results: auto (Parquet if pyarrow), "
                                                    "parquet or csv")
    m.add_argument("--no-plots", action="store_true", help="skip the box plots")
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.set_defaults(func=cmd_campaign)
