"""The command line: argument parsing only; the work is done by the modules it calls.

    cranectl simulate [--preset chapter] [--controller NAME] [--trajectory circle] ...
    cranectl chapter  [--out DIR] [--quick]
    cranectl tune     [--preset chapter] [--generations N] [--out DIR] ...
    cranectl campaign [--out DIR] [--samples N] [--controllers a,b] [--scheduler tcp://H:P]

A user's mistake (bad value, unknown name, unwritable folder) ends with a one-line
message naming the bad value and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import replace
from pathlib import Path

from ._cli import (  # noqa: F401 (check_name, INTERRUPTS, UserError: offered here too)
    _SEED_HELP,
    INTERRUPTS,
    POLICY_HELP,
    UserError,
    _controller_from_args,
    _floats,
    _param_overrides,
    _Parser,
    _progress_bar,
    _seed,
    _seed_given,
    _workers,
    add_plant_option,
    check_config_fits,
    check_name,
    config_from_arg,
    crane_from_text,
    plant_from_args,
)


def cmd_simulate(a) -> int:
    """One closed-loop simulation (``cranectl simulate``; the job:
    :func:`cranectl.jobs.simulate.simulate_job`)."""
    from ._io import OutputError, check_output_dir
    from .control import chapter_gains
    from .jobs.simulate import SIMULATE_FILES, simulate_job
    from .reference import TRAJECTORIES
    from .sim.checks import plan_run, reference_out_of_range

    _seed_given(a)
    params = _param_overrides(plant_from_args(a), a.param)
    check_name(a.trajectory, TRAJECTORIES, "trajectory", "--trajectory")
    if not (math.isfinite(a.R_d) and a.R_d > 0):
        raise UserError(f"--R-d (line length) must be > 0, got {a.R_d!r}")
    lo, hi = params.limits.R
    if not lo <= a.R_d <= hi:
        raise UserError(f"--R-d {a.R_d:g} m is outside the line range [{lo:g}, {hi:g}] m of the "
                        f"{params.name!r} crane")
    if not (math.isfinite(a.duration) and a.duration > 0):
        raise UserError(f"--duration must be a positive number of seconds, got {a.duration!r}")
    plan = plan_run(a.duration, a.ts, a.h)
    ref = TRAJECTORIES[a.trajectory](a.R_d)
    bad = reference_out_of_range(ref, a.duration, params.limits)
    if bad:
        raise UserError(f"--trajectory {a.trajectory} with --R-d {a.R_d:g}: {bad}")
    try:
        out = check_output_dir(a.out, "simulate", files=SIMULATE_FILES)
    except OutputError as e:
        raise UserError(str(e)) from None
    base = chapter_gains(a.gains)
    gains = {}
    for name in ("kp", "kd", "ki"):
        text = getattr(a, name)
        gains[name] = (_floats(text, 3, "--" + name) if text is not None
                       else tuple(float(v) for v in base[name]))
    ctrl = _controller_from_args(a, params, gains)
    cond = _conditions_for(a.conditions, params)
    return simulate_job(params, ctrl, ref, out, duration=a.duration, ts=a.ts, h=a.h, plan=plan,
                        conditions=cond, seed=a.seed, trajectory=a.trajectory,
                        meta={"trajectory": a.trajectory, "R_d": a.R_d, "seed": a.seed,
                              "gains": {k: list(v) for k, v in gains.items()}},
                        progress=_progress_bar("simulate", not a.quiet),
                        interrupted=INTERRUPTS.check, quiet=a.quiet)


def cmd_margins(a) -> int:
    """Gain, phase and delay margins of a config on a crane (cranectl.margins)."""
    from .margins import margins, meets, table
    from .sim.conditions import conditions as _conditions

    params = plant_from_args(a)
    try:
        cond = _conditions(a.conditions)
    except ValueError as e:
        raise UserError(f"--conditions: {e}") from None
    lo, hi = params.limits.R
    if a.R_d is None:  # the middle of the crane's line range
        a.R_d = 0.5 * (lo + hi)
    for name, v in (("--R-d", a.R_d), ("--ts", a.ts)):
        if not (math.isfinite(v) and v > 0):
            raise UserError(f"{name} must be a finite number > 0, got {v!r}")
    if not lo <= a.R_d <= hi:
        raise UserError(f"--R-d {a.R_d:g} m is outside crane {params.name!r}'s line range "
                        f"[{lo:g}, {hi:g}] m")
    cfg = config_from_arg(a.config)
    ms = margins(cfg, params, a.R_d, a.ts, cond)
    print(f"{cfg.name} on {params.name}, line {a.R_d:g} m, ts {a.ts:g} s, conditions "
          f"{cond.name} ({cond.summary()}); linearised at the hanging payload, adaptation "
          f"frozen at its start")
    print(table(ms))
    ok = meets(ms)
    print(f"gain >= 6 dB, phase >= 30 deg, delay >= 3 samples on every axis: "
          f"{'yes' if ok else 'no'}")
    return 0


def cmd_chapter(a) -> int:
    from ._io import OutputError, check_output_dir
    from .experiments import chapter
    from .plant import preset

    try:
        check_output_dir(a.out, "chapter", overwrite=a.overwrite)
    except OutputError as e:
        raise UserError(str(e)) from None
    from .plant import PRESETS

    check_name(a.preset, PRESETS, "preset", "--preset")
    try:
        preset(a.preset)
        setup = (chapter.quick_setup if a.quick else chapter.ChapterSetup)(preset=a.preset,
                                                                            seed=a.seed)
        workers = a.workers if a.workers is not None else (
            None if a.quick else os.cpu_count() or 1)  # every core, as tune and campaign
        if workers is not None:
            setup = replace(setup, workers=workers)
    except ValueError as e:
        raise UserError(str(e)) from None
    out = Path(a.out)
    s = chapter.run_job(setup, out, overwrite=a.overwrite, animation=not a.no_animation,
                        progress=_progress_bar("chapter", not a.quiet))
    print(s["headline"])
    print(f"wrote {out}/REPORT.md ({s['wall_time_s']:.1f} s)")
    return 0


def cmd_run(a) -> int:
    """Run a controller in real time against a rig (``cranectl run``; the job:
    :func:`cranectl.jobs.run.run_job`)."""
    from .control import chapter_gains
    from .jobs.run import run_job
    from .reference import TRAJECTORIES

    _seed_given(a)
    params = plant_from_args(a)
    check_name(a.trajectory, TRAJECTORIES, "trajectory", "--trajectory")
    for name in ("duration", "ts", "R_d"):
        v = getattr(a, name)
        if not (math.isfinite(v) and v > 0):
            raise UserError(f"--{name.replace('_', '-')} must be a finite number > 0, got {v!r}")

    base = chapter_gains(a.gains)
    ctrl = _controller_from_args(a, params, {k: tuple(float(v) for v in base[k])
                                             for k in ("kp", "kd", "ki")})
    return run_job(params, ctrl, TRAJECTORIES[a.trajectory](a.R_d), a.out, rig=a.rig, ts=a.ts,
                   duration=a.duration, overwrite=a.overwrite, load_state=a.load_state,
                   save_state=a.save_state, fifo=a.fifo, cpu=a.cpu, quiet=a.quiet,
                   plot=not a.no_plot, meta={"trajectory": a.trajectory, "R_d": a.R_d,
                                             "gains": a.gains, "seed": a.seed})


def cmd_rig_serve(a) -> int:
    """Serve a simulated rig over Modbus TCP (``cranectl rig serve``)."""
    from .realtime.server import serve

    params = plant_from_args(a)
    if not (math.isfinite(a.ts) and 0 < a.ts <= 10):
        raise UserError(f"--ts must be a sample time in (0, 10] s, got {a.ts!r}")
    if not (math.isfinite(a.watchdog) and a.watchdog > 0):
        raise UserError(f"--watchdog must be a finite number of seconds > 0, got {a.watchdog!r}")
    if not (math.isfinite(a.h) and 0 < a.h <= 0.01):
        raise UserError(f"--h must be an integration step in (0, 0.01] s, got {a.h!r}")
    if not 0 <= a.port < 65536:
        raise UserError(f"--port must be in 0..65535 (0: any free port), got {a.port}")
    lim = params.limits
    if a.home is None:  # the chapter's circle starts at (0, 0.5 m); else the middle
        y0 = 0.5 if lim.y[0] <= 0.5 <= lim.y[1] else 0.0
        home = (0.0, y0, min(0.6, (lim.R[0] + lim.R[1]) / 2))
    else:
        home = _floats(a.home, 3, "--home")
    if not (lim.x[0] <= home[0] <= lim.x[1] and lim.y[0] <= home[1] <= lim.y[1]
            and lim.R[0] <= home[2] <= lim.R[1]):
        raise UserError(f"--home {a.home} is outside the travel of crane {params.name}")
    import socket

    try:
        socket.getaddrinfo(a.host, a.port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError, OverflowError) as e:
        raise UserError(f"--host {a.host!r} is not an address this machine can bind "
                        f"({getattr(e, 'strerror', None) or e})") from None
    allow = tuple(x.strip() for x in (a.allow or "").split(",") if x.strip())
    if a.host not in ("127.0.0.1", "localhost", "::1"):
        if not allow:
            raise UserError(f"--host {a.host} makes the rig reachable from the network; name "
                            f"the client addresses allowed to connect with --allow A,B "
                            f"(or --allow any)")
        print(f"cranectl rig: binding to {a.host}: the rig is reachable from "
              f"{'the network' if 'any' in allow else ', '.join(allow)}", file=sys.stderr)
    if a.max_connections < 1:
        raise UserError(f"--max-connections must be >= 1, got {a.max_connections}")
    if not (math.isfinite(a.idle_timeout) and a.idle_timeout > 0):
        raise UserError(f"--idle-timeout must be a finite number of seconds > 0, got "
                        f"{a.idle_timeout!r}")
    try:
        serve(params, ts=a.ts, host=a.host, port=a.port, faults=a.faults, home=home,
              watchdog=a.watchdog, h=a.h, allow=allow, max_connections=a.max_connections,
              idle_timeout=a.idle_timeout, reset_on_control=a.reset_on_control)
    except RuntimeError as e:
        raise UserError(str(e) if "pymodbus" in str(e) else
                        f"cannot serve on {a.host}:{a.port}: {e}") from None
    except OSError as e:
        raise UserError(f"cannot serve on {a.host}:{a.port}: {e.strerror or e}") from None
    return 0


def _add_realtime_commands(sub, names, ctrl_help) -> None:
    from .reference import TRAJECTORIES

    r = sub.add_parser("run", help="run a controller in real time against a rig",
                       description="Run a controller at a fixed rate against the simulated crane "
                                   "(--rig sim) or a rig server (--rig tcp://127.0.0.1:PORT), "
                                   f"under the safety supervisor. Controllers: {ctrl_help}.")
    r.add_argument("--rig", default="sim", help="sim, or tcp://HOST:PORT of `cranectl rig serve`")
    r.add_argument("--controller", default="pid+antiswing",
                   help=f"one of: {', '.join(names)} (default %(default)s); or "
                        f"{POLICY_HELP}")
    r.add_argument("--config", default=None, metavar="FILE|NAME",
                   help="build the controller from a TOML controller configuration, a file or "
                        "a packaged config's name (e.g. chapter-tuned; overrides --controller "
                        "and --gains)")
    add_plant_option(r)
    r.add_argument("--trajectory", default="circle", help=f"one of: {', '.join(TRAJECTORIES)}")
    r.add_argument("--duration", type=float, default=30.0, help="seconds (default %(default)s)")
    r.add_argument("--ts", type=float, default=0.01, help="sample time [s] (default %(default)s)")
    r.add_argument("--R-d", dest="R_d", type=float, default=0.6, help="line length [m]")
    r.add_argument("--gains", default="lambda", help="reading of the chapter's gains (faithful, "
                                                     "lambda, pwm); default %(default)s")
    r.add_argument("--seed", type=_seed, default=None,
                   help="random seed of the controller's initial weights, an integer >= 0 "
                        "(default 0)" + _SEED_HELP)
    r.add_argument("--load-state", default=None, metavar="FILE",
                   help="start the controller from a learned state (.npz)")
    r.add_argument("--save-state", default=None, metavar="FILE",
                   help="save the controller's learned state at the end (.npz)")
    r.add_argument("--fifo", action="store_true", help="ask for SCHED_FIFO real-time scheduling")
    r.add_argument("--cpu", type=int, default=None, help="pin the loop to this CPU")
    r.add_argument("--out", default="cranectl-out/run", help="output folder (default %(default)s)")
    r.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier run in --out (files cranectl did "
                        "not write are never replaced)")
    r.add_argument("--no-plot", action="store_true", help="skip run.png")
    r.add_argument("--quiet", action="store_true", help="no status line")
    r.set_defaults(func=cmd_run)

    g = sub.add_parser("rig", help="a simulated rig in its own process",
                       description="A simulated rig in its own process, for `cranectl run "
                                   "--rig tcp://HOST:PORT` (see `cranectl rig serve --help`).")
    gs = g.add_subparsers(dest="rig_command", metavar="RIGCOMMAND")
    sv = gs.add_parser("serve", help="serve the simulated crane over Modbus TCP",
                       description="Serve the simulated crane over Modbus TCP (register map: "
                                   "cranectl.realtime.server). Binds 127.0.0.1 unless --host says "
                                   "otherwise. Stops on Ctrl-C or SIGTERM.")
    sv.add_argument("--host", default="127.0.0.1", help="address to bind (default %(default)s)")
    sv.add_argument("--port", type=int, default=5020, help="TCP port; 0 picks a free one")
    add_plant_option(sv)
    sv.add_argument("--ts", type=float, default=0.01, help="sample time the rig reports [s]")
    sv.add_argument("--home", default=None,
                    help="x_w,y_w,R where the crane starts at rest [m] (default: the start of "
                         "the circle, 0,0.5,0.6, where the travel allows)")
    sv.add_argument("--watchdog", type=float, default=1.0,
                    help="seconds without a command before the drives stop and the hoist holds")
    sv.add_argument("--h", type=float, default=1e-3, help="integration step [s] (default %(default)s)")
    sv.add_argument("--allow", default=None, metavar="A,B",
                    help="client addresses allowed to connect besides this host's own "
                         "(any: every address); needed with a non-loopback --host")
    sv.add_argument("--max-connections", type=int, default=8,
                    help="connections served at once (default %(default)s)")
    sv.add_argument("--idle-timeout", type=float, default=60.0,
                    help="seconds without a request before a connection is closed "
                         "(default %(default)s)")
    sv.add_argument("--reset-on-control", action="store_true",
                    help="bring the crane to rest at --home whenever a client takes control "
                         "after none held it for --watchdog seconds (default: it stays where "
                         "the last run left it)")
    sv.add_argument("--faults", action="store_true",
                    help="enable the fault-injection registers (testing only)")
    sv.set_defaults(func=cmd_rig_serve)
    g.set_defaults(func=lambda a: (g.print_help(), 2)[1])


def _out_file(a) -> Path:
    """``--out FILE`` of a command that writes one file: refused if it exists, unless
    ``--overwrite``."""
    out = Path(a.out)
    if out.exists() and not a.overwrite:
        raise UserError(f"--out {str(out)!r} exists; pass --overwrite to replace it")
    if not out.parent.is_dir():  # said before any work, not after it
        raise UserError(f"cannot write {str(out)!r}: folder {str(out.parent)!r} does not exist")
    return out


def _write_out(out: Path, write) -> None:
    """``write()`` (which writes ``out``), a system's refusal one line naming the file."""
    try:
        write()
    except OSError as e:
        raise UserError(f"cannot write {str(out)!r}: {e.strerror or e}") from None


def _add_out_file(parser, default: str, what: str) -> None:
    parser.add_argument("--out", default=default,
                        help=f"{what}, never over an existing file unless --overwrite "
                             "(default %(default)s)")
    parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists")


def cmd_plant_show(a) -> int:
    """Print a crane as a crane file (``cranectl plant show PRESET|FILE``)."""
    from .plant import PRESETS, dumps_plant, resolve_plant

    if not a.crane.endswith(".toml") and not Path(a.crane).is_file():
        check_name(a.crane, PRESETS, "preset", "plant show")
    try:
        params = resolve_plant(a.crane)
    except ValueError as e:
        raise UserError(str(e)) from None
    header = (f"the {params.name!r} preset of cranectl (cranectl.plant.PRESETS); where each "
              f"number comes from: cranectl.plant.{params.name.upper().replace('-', '_')}"
              if a.crane in PRESETS else f"read from {a.crane}")
    text = dumps_plant(params, header=header + "\nrun it: cranectl simulate --plant FILE")
    if a.out != "-":
        from ._io import atomic_write

        out = _out_file(a)
        _write_out(out, lambda: atomic_write(out, lambda fh: fh.write(text)))
        print(f"wrote {out}")
    else:
        sys.stdout.write(text)
    return 0


def _check_ts(ts: float) -> None:
    if not (math.isfinite(ts) and ts > 0):
        raise UserError(f"--ts must be a sample time > 0 s, got {ts!r}")


def _conditions_for(text: str, params):
    """The conditions ``--conditions`` names, ``auto`` the crane's default
    (:func:`cranectl.sim.conditions.default_for`)."""
    from .sim.conditions import conditions as _conditions
    from .sim.conditions import default_for

    try:
        return _conditions(default_for(params) if text == "auto" else text)
    except ValueError as e:
        raise UserError(f"--conditions: {e}") from None


def _margin_warnings(cfg, params, ts, cond) -> list[str]:
    """The margins ``cfg`` misses on ``params`` under ``cond`` as warning lines (none for
    a baseline kind, whose margins are not worked out)."""
    from .margins import TARGETS, shortfalls

    if cfg.is_baseline:
        return []
    miss = shortfalls(cfg, params, ts, cond)
    if not miss:
        return []
    g, p, d = TARGETS
    return [f"margins under the {cond.name} conditions ({g:g} dB, {p:g} deg, {d:g} samples "
            f"of delay over the conditions' own, at the shortest, middle and longest line; "
            f"small-signal, adaptation frozen) missed {len(miss)} times: "
            + "; ".join(miss[:3]) + ("; ..." if len(miss) > 3 else "")
            + f" (each line: cranectl margins --config CONFIG --plant {params.name} --R-d LINE)"]


def cmd_config_check(a) -> int:
    """Say whether a config fits a crane (``cranectl config check``)."""
    from .control.fit import check_fit, errors

    _check_ts(a.ts)
    cfg = config_from_arg(a.config, "CONFIG")
    params = plant_from_args(a)
    found = check_fit(cfg, params, a.ts)
    for m in found:
        print(f"{m.level}: {m}")
    cond = _conditions_for(a.conditions, params)
    margin = _margin_warnings(cfg, params, a.ts, cond)
    for w in margin:
        print(f"warning: {w}")
    n = len(errors(found))
    print(f"config {cfg.name!r} on crane {params.name!r} at ts = {a.ts:g} s: "
          + ("fits" if not found and not margin else f"{n} errors, "
             f"{len(found) - n + len(margin)} warnings"
             + ("; refused by simulate and run" if n else "")))
    return 1 if n else 0


def config_source(config_name: str):
    """The preset a packaged config (``chapter-tuned``, ``industrial-base``) was made for:
    the one its name begins with, or None."""
    from .plant import PRESETS

    return PRESETS.get(config_name.split("-")[0])


def cmd_config_adapt(a) -> int:
    """Carry a config onto another crane (``cranectl config adapt``)."""
    from .control.fit import adapt_config, check_fit, errors

    _check_ts(a.ts)
    cfg = config_from_arg(a.config, "CONFIG")
    target = plant_from_args(a)
    if a.source is not None:
        source = crane_from_text(a.source, "--from")
    else:
        source = None if (a.config.endswith(".toml") or Path(a.config).is_file()) \
            else config_source(a.config)
        if source is None:
            raise UserError(f"say which crane config {a.config!r} was made for: --from "
                            "PRESET|FILE")
    out = _out_file(a)
    cond = _conditions_for(a.conditions, target)
    new = adapt_config(cfg, source, target)
    found = check_fit(new, target, a.ts)
    if errors(found):
        from .control.fit import fit_message

        raise UserError("the adapted config still does not fit: "
                        + fit_message(new, target, found))
    changes = []
    if not a.keep_gains and not new.is_baseline:
        from .margins import stabilise

        if not a.quiet:
            print(f"cranectl: reading the adapted loops' margins on crane {target.name!r} "
                  f"under the {cond.name} conditions (lowering an unstable one's gains)",
                  file=sys.stderr)
        new, changes = stabilise(new, target, a.ts, cond)
    header = (f"adapted by cranectl config adapt from {a.config} (made for crane {source.name!r}) "
              f"onto crane {target.name!r}:\nforces and limits scaled with the drives, gains "
              f"with the moved mass, ranges with the travel, the line prior with the payload's "
              f"weight\n(the rule: cranectl.control.fit.adapt_config)"
              + "".join(f"\nlowered where unstable (cranectl.margins.stabilise): {c}"
                        for c in changes))
    _write_out(out, lambda: new.save(out, header=header))
    for m in found:
        print(f"cranectl: warning: {m}", file=sys.stderr)
    for c in changes:
        print(f"cranectl: lowered {c}", file=sys.stderr)
    margin = _margin_warnings(new, target, a.ts, cond)
    for w in margin:
        print(f"cranectl: warning: the adapted config's {w}; a stable start, not a tuned "
              f"one: tune it from here with cranectl tune --plant {a.plant or target.name} "
              f"--base {out}", file=sys.stderr)
    print(f"wrote {out}: {new.name}, for crane {target.name!r}"
          + ("" if cfg.is_baseline else f"; margins under {cond.name}: "
             + ("missed" if margin else "kept")))
    return 0


def cmd_config_baseline(a) -> int:
    """Write a baseline as a config for a crane (``cranectl config baseline``)."""
    from .control import registry

    check_name(a.name, list(registry.CONFIG_BASELINES), "baseline", "NAME")
    params = plant_from_args(a)
    out = _out_file(a)
    cfg = registry.baseline_config(a.name, params)
    header = (f"the registry's {a.name} on crane {params.name!r}, written by cranectl config "
              f"baseline\n(cranectl.control.registry.baseline_config); edit it, then "
              f"simulate --config FILE")
    _write_out(out, lambda: cfg.save(out, header=header))
    print(f"wrote {out}: {a.name} for crane {params.name!r}")
    return 0


def _add_config_commands(sub) -> None:
    g = sub.add_parser("config", help="controller configs: check one against a crane, adapt "
                                      "one to another crane",
                       description="A controller config (TOML) is made for one crane: check "
                                   "whether it fits another, or carry it over by a stated "
                                   "rule (cranectl.control.fit).")
    gs = g.add_subparsers(dest="config_command", metavar="CONFIGCOMMAND")
    ck = gs.add_parser("check", help="what of a config does not fit a crane",
                       description="List what of CONFIG does not fit the crane: errors (simulate "
                                   "and run refuse it) and warnings. Exit status 1 on errors.")
    ad = gs.add_parser("adapt", help="carry a config onto another crane",
                       description="Carry CONFIG, made for the crane --from, onto the crane "
                                   "--plant: force limits the same fraction of the drives, "
                                   "gains scaled with the moved mass (the same bandwidth and "
                                   "damping, then lowered on a loop that is unstable on the "
                                   "crane under --conditions), "
                                   "input ranges from the travel, line range and speeds, the "
                                   "line network's prior from the payload's weight. The rule "
                                   "in full: the guide 'Configs and tuning'.")
    for q in (ck, ad):
        q.add_argument("config", metavar="CONFIG", help="a config file or a packaged config's "
                                                        "name (e.g. industrial-tuned)")
        add_plant_option(q)
        q.add_argument("--ts", type=float, default=0.01,
                       help="sample time it will run at [s] (default %(default)s)")
        q.add_argument("--conditions", default="auto",
                       help="the conditions the margins are read under (cranectl margins; "
                            "default auto: the crane's default, as simulate takes it); a "
                            "config that misses 6 dB, 30 deg or 3 samples of delay margin at "
                            "the crane's shortest, middle or longest line is warned about")
    ad.add_argument("--keep-gains", action="store_true",
                    help="carry the gains by the rule only: do not lower the gains of a loop "
                         "that is unstable on the crane under --conditions "
                         "(cranectl.margins.stabilise)")
    ad.add_argument("--quiet", action="store_true", help="no progress message")
    ad.add_argument("--from", dest="source", default=None, metavar="PRESET|FILE",
                    help="the crane the config was made for (default: for a packaged config, "
                         "the preset its name begins with)")
    _add_out_file(ad, "adapted.toml", "the adapted config")
    from .control.registry import CONFIG_BASELINES

    bl = gs.add_parser("baseline", help="write a baseline as a config for a crane",
                       description="Write the registry's baseline NAME, as it is built for "
                                   "the crane --plant, as a config file to edit and run with "
                                   "--config (kinds: " + ", ".join(CONFIG_BASELINES) + ").")
    bl.add_argument("name", metavar="NAME", help=", ".join(CONFIG_BASELINES))
    add_plant_option(bl)
    _add_out_file(bl, "baseline.toml", "the config")
    ck.set_defaults(func=cmd_config_check)
    ad.set_defaults(func=cmd_config_adapt)
    bl.set_defaults(func=cmd_config_baseline)
    g.set_defaults(func=lambda a: (g.print_help(), 2)[1])


def _add_plant_commands(sub) -> None:
    from .plant import PRESETS

    g = sub.add_parser("plant", help="crane files: show a preset as a file to start from",
                       description="Crane files hold every parameter of the crane (masses, "
                                   "gravity, friction, travel, drive limits, speeds) with its "
                                   "unit; --plant FILE runs a command on one.")
    gs = g.add_subparsers(dest="plant_command", metavar="PLANTCOMMAND")
    sh = gs.add_parser("show", help="print a preset (or a crane file, checked) as a crane file",
                       description="Print a preset, or a crane file after checking it, as a "
                                   "crane file (TOML, each key with its unit).")
    sh.add_argument("crane", metavar="PRESET|FILE", help=f"a preset ({', '.join(PRESETS)}) or a "
                                                         "crane file")
    sh.add_argument("--out", default="-", metavar="FILE",
                    help="write the file here, never over an existing file unless --overwrite "
                         "(default %(default)s: print it)")
    sh.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    sh.set_defaults(func=cmd_plant_show)
    g.set_defaults(func=lambda a: (g.print_help(), 2)[1])


def build_parser() -> argparse.ArgumentParser:
    from .control import chapter_gains, registry
    from .plant import PRESETS
    from .reference import TRAJECTORIES

    docs = registry.describe()
    gtext = {rd: ",".join(f"{v:g}" for v in chapter_gains(rd)["kp"]) for rd in ("faithful", "lambda")}
    names = list(docs)
    ctrl_help = "; ".join(f"{n}: {d}" for n, d in docs.items())
    p = _Parser(
        prog="cranectl",
        description="Adaptive anti-swing control of 3D overhead cranes.",
        epilog=f"presets: {', '.join(PRESETS)}.  controllers: {', '.join(names)}.",
    )
    from . import __version__

    p.add_argument("--version", action="version", version=f"cranectl {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    s = sub.add_parser("simulate", help="one closed-loop simulation with a plot and a log",
                       description=f"Closed-loop simulation. Controllers: {ctrl_help}.")
    add_plant_option(s)
    s.add_argument("--controller", default="pid+antiswing",
                   help=f"one of: {', '.join(names)} (default %(default)s); or "
                        f"{POLICY_HELP}")
    s.add_argument("--trajectory", default="circle", help=f"one of: {', '.join(TRAJECTORIES)}")
    s.add_argument("--duration", type=float, default=60.0, help="seconds (default %(default)s)")
    s.add_argument("--ts", type=float, default=0.01, help="controller sample time [s]")
    s.add_argument("--h", type=float, default=1e-3, help="integration step [s], divides ts")
    s.add_argument("--R-d", dest="R_d", type=float, default=0.6, help="line length [m]")
    s.add_argument("--gains", default="lambda",
                   help=f"reading of the chapter's gains: faithful (K_p={gtext['faithful']} N/m), "
                        f"lambda (K_p = K_d1 K_p1 = {gtext['lambda']} N/m) or pwm; "
                        "default %(default)s")
    s.add_argument("--kp", default=None, help="K_p on x_w,y_w,R [N/m] (overrides --gains)")
    s.add_argument("--kd", default=None, help="K_d on x_w,y_w,R [N s/m] (overrides --gains)")
    s.add_argument("--ki", default=None, help="K_i on x_w,y_w,R [N/(m s)], PID only")
    s.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="override a crane parameter: M_s, M_w, M_c, J_R [kg], g [m/s^2]")
    s.add_argument("--config", default=None, metavar="FILE|NAME",
                   help="build the controller from a TOML controller configuration, a file or "
                        "a packaged config's name (e.g. chapter-tuned; overrides --controller "
                        "and the gains)")
    from .sim.conditions import PRESETS as _CONDITIONS

    s.add_argument("--conditions", default="auto",
                   help="what the controller measures and the drive does, and the wind: "
                        + "; ".join(f"{k} ({c.description})" for k, c in _CONDITIONS.items())
                        + " (default auto: lab on a crane whose line is under 2 m, "
                          "industrial on a bigger one; noise and gusts drawn from --seed)")
    s.add_argument("--seed", type=_seed, default=None,
                   help="random seed, an integer >= 0 (default 0)" + _SEED_HELP)
    s.add_argument("--out", default="cranectl-out/simulate",
                   help="output folder (default %(default)s; its run.* and summary.json are "
                        "replaced; files cranectl did not write are never touched)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_simulate)

    c = sub.add_parser(
        "chapter", help="reproduce the chapter's experiment and judge its claims",
        description="Reproduce the experiment of the chapter 'Stable Adaptive Compensation with "
                    "Fuzzy CMAC for Overhead Cranes' on the simulated crane: its controllers "
                    "under three readings of its gains, model-based baselines, the tuned "
                    "controller and a comparison of compensator structures. Writes REPORT.md "
                    "(a verdict on each of the chapter's claims first), the figures, an "
                    "animation, metrics.csv / .json and the runs' archives (runs/*.npz).")
    c.add_argument("--out", default="cranectl-out/chapter",
                   help="output folder (default %(default)s)")
    c.add_argument("--quick", action="store_true",
                   help="a short smoke run (shorter runs, fewer frames): checks that the job "
                        "works; its numbers and verdicts are not the reproduction's")
    c.add_argument("--overwrite", action="store_true",
                   help="replace a report this command wrote before (a folder holding "
                        "anything else is refused)")
    c.add_argument("--preset", default="chapter", help=f"crane parameters: {', '.join(PRESETS)}")
    c.add_argument("--seed", type=_seed, default=0, help="random seed, an integer >= 0")
    c.add_argument("--workers", type=_workers, default=None,
                   help="worker processes for the runs (default: every core, or 1 with --quick)")
    c.add_argument("--no-animation", action="store_true", help="skip the GIF")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_chapter)

    from .sim.conditions import PRESETS as _CONDITIONS

    mg = sub.add_parser("margins", help="stability margins of a controller config, per axis",
                        description="Gain, phase and delay margins of a controller config on "
                                    "a crane, per drive with the other two loops closed: the "
                                    "loop linearised at the hanging payload, the adaptation "
                                    "frozen at its start, the sensor's rate estimate and the "
                                    "drive's delay and lag in the loop.")
    mg.add_argument("--config", required=True, metavar="FILE|NAME",
                    help="a controller config: a TOML file or a packaged config's name "
                         "(e.g. chapter-drive)")
    add_plant_option(mg)
    mg.add_argument("--R-d", dest="R_d", type=float, default=None,
                    help="line length of the operating point [m] (default: the middle of "
                         "the crane's line range)")
    mg.add_argument("--ts", type=float, default=0.01,
                    help="controller sample time [s] (default %(default)s)")
    mg.add_argument("--conditions", default="lab",
                    help=f"sensing and drive in the loop: {', '.join(_CONDITIONS)} "
                         "(default %(default)s: the rig's encoders with estimated rates)")
    mg.set_defaults(func=cmd_margins)

    from .tune.cli import add_parser as add_tune_parser

    add_tune_parser(sub, PRESETS)
    from .campaigns.cli import add_parser as add_campaign_parser

    add_campaign_parser(sub, PRESETS)
    _add_realtime_commands(sub, names, ctrl_help)
    _add_plant_commands(sub)
    _add_config_commands(sub)
    return p


def _install_hint(msg: str) -> str:
    """An install hint that works: the extras are installed from a source checkout
    (``pip install ".[tune]"``), or by name where an index serves cranectl."""
    import re

    return re.sub(r"""pip install ['"]?cranectl\[(\w+)\]['"]?""",
                  r"""pip install ".[\1]" from a cranectl checkout (or "cranectl[\1]" """
                  r"""where an index serves it)""", msg)


def _quiet_stdout() -> None:
    """The reader of our output has gone (``| head``): send the rest nowhere."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def main(argv=None) -> int:
    with INTERRUPTS:  # from the start: building the parser imports the compiled parts
        try:
            from .sim.checks import RunTooLarge

            p = build_parser()
            a = p.parse_args(argv)
            if not getattr(a, "func", None):
                p.print_help()
                return 2
            try:
                code = a.func(a)
                sys.stdout.flush()  # here, not at exit, so that a closed pipe is seen below
                return code
            except (UserError, ValueError, RunTooLarge) as e:
                print(f"cranectl: error: {_install_hint(str(e))}", file=sys.stderr)
                return 2
            except ImportError as e:  # an optional dependency missing
                print(f"cranectl: error: {_install_hint(str(e))}", file=sys.stderr)
                return 2
            except BrokenPipeError:  # only our closing lines print, after the work is written
                _quiet_stdout()
                return 0
        except KeyboardInterrupt:
            return _interrupted()
        except Exception:
            # after an interrupt, an error is the interrupt's: a library that swallowed it
            # can be left broken (Numba, stopped inside a compile, fails the next one with
            # "no compiled object yet")
            if INTERRUPTS.signum is None:
                raise
            return _interrupted()


def _interrupted() -> int:
    """The one line and the exit status of a job stopped by SIGINT (130) or SIGTERM
    (143)."""
    import signal

    term = INTERRUPTS.signum == signal.SIGTERM
    # a KeyboardInterrupt raised inside exec() of a string (scipy runs one while
    # importing) leaves CPython < 3.12 flagged as if it went unhandled, and under
    # ``python -m`` it would then end itself by SIGINT instead of our exit status;
    # a clean exec() of a string clears that flag
    exec("None")
    print(f"cranectl: {'terminated' if term else 'interrupted'}; nothing "
          f"half-written was left behind", file=sys.stderr)
    return 143 if term else 130


if __name__ == "__main__":
    sys.exit(main())
