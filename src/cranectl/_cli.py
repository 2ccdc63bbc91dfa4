"""What every command line of cranectl shares: the one-line user error, the parser that
prints it, the names and numbers checks, the interrupts, the crane and controller
options, the progress bar (the commands: :mod:`cranectl.cli`, :mod:`cranectl.tune.cli`,
:mod:`cranectl.campaigns.cli`)."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path


class UserError(Exception):
    """A mistake in what the user asked for."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``cranectl: error: ...``, exit status 2)."""

    def error(self, message):
        print(f"cranectl: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def _int_at_least(lo: int):
    """An argparse type: an integer >= ``lo``, refused in one line otherwise."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or v < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        return v

    return parse


_seed = _int_at_least(0)
_workers = _int_at_least(1)


def check_name(value: str, names, what: str, option: str) -> str:
    """``value`` if it is one of ``names``; else a :class:`UserError` naming it and the
    nearest name (``difflib``, case ignored) instead of the whole list."""
    import difflib

    names = list(names)
    if value in names:
        return value
    lower = {n.lower(): n for n in names}
    close = difflib.get_close_matches(value.lower(), list(lower), n=1, cutoff=0.6)
    if close:
        hint = f"did you mean {lower[close[0]]!r}?"
    elif len(names) <= 6:
        hint = f"choose one of {', '.join(names)}"
    else:
        hint = f"the {len(names)} names are listed by --help"
    raise UserError(f"unknown {what} {value!r} ({option}); {hint}")


class _Interrupts:
    """SIGINT and SIGTERM raise KeyboardInterrupt and are remembered, so that an
    interrupt a library swallows (Numba's first compilation does) still stops the job
    at its next progress step (:meth:`check`), before anything is written."""

    def __init__(self):
        self.signum = None
        self._old = {}

    def _handler(self, signum, frame):
        self.signum = signum
        raise KeyboardInterrupt

    def check(self):
        if self.signum is not None:
            raise KeyboardInterrupt

    def __enter__(self):
        import signal
        import threading

        self.signum = None
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old = signal.getsignal(sig)
                if old is signal.SIG_IGN:  # e.g. nohup or a background job: respect it
                    continue
                self._old[sig] = old
                signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()
        return False


INTERRUPTS = _Interrupts()


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(vals) == 1:
        vals = vals * n
    if len(vals) != n:
        raise UserError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    for v in vals:
        if not math.isfinite(v):
            raise UserError(f"{what} must be finite, got {text!r}")
    return vals


def _param_overrides(params, items):
    changes = {}
    fields = {"M_s", "M_w", "M_c", "g", "J_R"}
    for it in items or []:
        name, sep, val = it.partition("=")
        if not sep or name not in fields:
            raise UserError(f"--param takes NAME=VALUE with NAME one of {sorted(fields)}, got {it!r}")
        try:
            changes[name] = float(val)
        except ValueError:
            raise UserError(f"--param {name} must be a number, got {val!r}") from None
    return replace(params, **changes) if changes else params


def crane_from_text(text: str, option: str):
    """The crane ``text`` names, for the option ``option``: a preset's parameters or a
    validated crane file's (:func:`cranectl.plant.resolve_plant`); a mistake is one line
    naming the option."""
    from .plant import PRESETS, resolve_plant

    try:
        is_file = Path(text).is_file()
    except OSError:  # a name the system refuses as a path (too long): not a file
        is_file = False
    if not text.endswith(".toml") and not is_file:
        check_name(text, PRESETS, "preset", option)
    try:
        return resolve_plant(text)
    except ValueError as e:
        raise UserError(f"{option}: {e}") from None


def plant_from_args(a):
    """The crane of ``--plant FILE|PRESET`` (``--preset`` is the same option)."""
    return crane_from_text(a.plant, "--plant")


def add_plant_option(parser) -> None:
    """``--plant FILE|PRESET``, with ``--preset`` as its alias (one option, one value)."""
    from .plant import PRESETS

    parser.add_argument("--plant", "--preset", dest="plant", default="chapter",
                        metavar="FILE|PRESET",
                        help=f"the crane: a preset ({', '.join(PRESETS)}) or a crane file "
                             "(TOML, every parameter with its unit: start from `cranectl plant "
                             "show PRESET`); default %(default)s")


def prepare_out_dir(path: Path, overwrite: bool = True) -> Path:
    """Create the output folder and check that it can be written."""
    from ._io import OutputError, check_output_dir

    try:
        check_output_dir(path, "simulate", files=())
        Path(path).mkdir(parents=True, exist_ok=True)
    except OutputError as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(f"output folder {str(path)!r} is not writable: {e.strerror or e}") from None
    return Path(path)


def _progress_bar(total_label: str, enabled: bool):
    """A progress callback taking the fraction done: a bar with the time left when
    ``enabled``; in any case it stops the job if an interrupt arrived."""
    if not enabled:
        def check(frac):
            INTERRUPTS.check()

        return check
    from tqdm import tqdm

    bar = tqdm(total=1000, desc=total_label, leave=False, file=sys.stderr,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining} left")

    def update(frac):
        INTERRUPTS.check()
        bar.n = int(frac * 1000)
        bar.refresh()
        if frac >= 1.0:
            bar.close()

    return update


def config_from_arg(text: str, option: str = "--config"):
    """The controller config of ``text``: a TOML file's (a path ending in ``.toml`` or an
    existing file) or a packaged config's, by name (``chapter-tuned``; a mistyped name
    gets the nearest)."""
    from .control.config import CONFIG_DIR, ConfigError, load_config, packaged_config

    if text.endswith(".toml") or Path(text).is_file():
        return load_config(text)
    check_name(text, sorted(p.stem for p in CONFIG_DIR.glob("*.toml")), "packaged config",
               option)
    try:
        return packaged_config(text)
    except ConfigError as e:
        raise UserError(f"{option}: {e}") from None


def check_config_fits(cfg, params, ts: float) -> None:
    """Refuse ``cfg`` on crane ``params`` at sample time ``ts`` when it does not fit (one
    line naming what), print a warning line for each suspicious thing
    (:func:`cranectl.control.fit.check_fit`)."""
    from .control.fit import check_fit, errors, fit_message

    found = check_fit(cfg, params, ts)
    if errors(found):
        raise UserError(fit_message(cfg, params, found))
    for m in found:
        print(f"cranectl: warning: config {cfg.name!r} on crane {params.name!r}: {m}",
              file=sys.stderr)


def _seed_given(a) -> None:
    """Remember whether ``--seed`` was given (``a.seed_given``); 0 when it was not."""
    a.seed_given = a.seed is not None
    if a.seed is None:
        a.seed = 0


_SEED_HELP = ("; with --config it replaces the config's compensator seed (without --seed "
              "the config's own is used)")

#: The forms of a policy by name (:func:`cranectl.interop.policy.load_policy`).
POLICY_HELP = ("a policy obs -> forces: policy:FILE.npz (a network saved by "
               "cranectl.interop.policy.MLPPolicy), policy:MODULE:FACTORY or "
               "policy:FILE.py:FACTORY (FACTORY() returns the policy)")


def _controller_from_args(a, params, gains):
    """The controller of ``--config FILE`` (its warnings printed as one line each) or of
    ``--controller NAME`` with the given gains, at the sample time ``--ts``."""
    import warnings

    from .control import registry
    from .control.builder import controller_for

    if a.config is None and a.controller.startswith("policy:"):  # a policy by name
        from .interop.policy import policy_controller

        return policy_controller(a.controller, ts=a.ts, R=a.R_d)
    if a.config is None:
        check_name(a.controller, registry.names(), "controller", "--controller")
        return controller_for(a.controller, params, a.ts, seed=a.seed, R_d=a.R_d, **gains)
    cfg = config_from_arg(a.config, "--config")
    if getattr(a, "seed_given", False):  # --seed replaces the config's compensator seed
        cfg = replace(cfg, compensator=replace(cfg.compensator, seed=a.seed))
    check_config_fits(cfg, params, a.ts)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl = controller_for(cfg, params, a.ts, R_d=a.R_d)  # R_d: a baseline's design line
    for w in caught:
        print(f"cranectl: warning: {w.message}", file=sys.stderr)
    return ctrl
