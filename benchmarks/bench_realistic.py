"""What a drive sees: the controllers under realistic sensing, delay, wind and uncertainty.

    python benchmarks/bench_realistic.py [--seeds 10] [--out docs/measurements/realistic.md]
    python benchmarks/bench_realistic.py --quick          # 3 scenarios, for a look

Chapter preset. Sensing (``noisy`` conditions, :mod:`cranectl.sim.conditions`): the
rig's encoders + 0.5 mm / 2 mrad Gaussian noise + velocities estimated from the measured
coordinates. Scenarios (seeds 9100 + k, k = 0..N-1, never used in design or tuning;
``--quick`` takes 3 of the design set, seeds 9000 + k): payload x U(0.5, 1.5),
rail/cart friction x U(0.5, 2), line length U(0.3, 1.0) m. Two manoeuvres: the chapter's
circle (3 laps, 10 s ramp to rest, 10 s hold) and a point-to-point move with hoisting
(0.6 m in X, 0.4 m in Y, the line shortened by 0.2 m, over 8 s, 10 s hold). Each
controller runs every scenario and manoeuvre without and with a 20 ms (2-sample) command
delay. Then: a steady wind leaning the payload 1 deg during the point-to-point move, and
the industrial preset with its stated conditions (noise, delay, drive lag, steady wind
with Dryden turbulence; 3 seeds).

Metrics per run: TV = sum over the three axes of sum |F_cmd,k+1 - F_cmd,k| per second;
``at limit`` = the fraction of samples after the first second with a command at (or
beyond) a force limit; ``steps > 5 N`` = the fraction of samples where some axis's command
steps by more than 5 N; ISE = integral of |e|^2 over x_w, y_w, R [m^2 s]; peak swing and
residual swing (from 5 s after the reference stops) [deg]. The table gives the median and
the worst over the scenarios; the targets' verdicts follow it. Nothing is tuned here.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: The controllers compared: the label, how to build it (see :func:`build`).
CONTROLLERS = ("drive", "drive-frozen", "drive-nocomp", "tuned", "lqr+i", "pid+ff", "drive-ind",
               "tuned-ind")
DESCRIPTION = {
    "drive": "chapter-drive config: bandwidth-set PD + FCMAC on positions and errors + adaptive "
             "feed-forward on the manoeuvre + lean-rejecting swing damper",
    "drive-frozen": "the same with its learning off: the feed-forward held at its prior (the "
                    "crane's nominal masses and friction), the FCMAC at its start",
    "drive-nocomp": "the same with the FCMAC and the adaptive feed-forward off",
    "tuned": "chapter-tuned config (tuned on the exact state)",
    "lqr+i": "LQR + integral action on the nominal model",
    "pid+ff": "PID + the nominal drive feed-forward",
    "drive-ind": "industrial-drive config: the same design on the industrial preset",
    "tuned-ind": "industrial-tuned-aff config (tuned on the exact state)",
}


def scenarios(n: int, nominal, first: int = 9100):
    """``n`` scenarios (payload, friction factor, line) drawn from seeds ``first + k``: 9100
    on, the held-out set of the full run; 9000 on, the design set of ``--quick`` (which
    the packaged ``chapter-drive`` config was chosen on)."""
    out = []
    for k in range(n):
        rng = np.random.default_rng(first + k)
        m = float(rng.uniform(0.5, 1.5))
        f = float(rng.uniform(0.5, 2.0))
        R = float(rng.uniform(0.3, 1.0))
        out.append((k, m, f, R))
    return out


def crane(nominal, m: float, f: float):
    fr = nominal.friction  # rail and cart friction scaled, the line's kept
    fr = replace(fr, fc_x=fr.fc_x * f, fv_x=fr.fv_x * f, fc_y=fr.fc_y * f, fv_y=fr.fv_y * f)
    return nominal.replace(M_c=nominal.M_c * m, friction=fr)


def references(R: float):
    from cranectl.reference import Circle, PointToPoint

    circle = Circle(radius=0.5, omega=0.2, R_d=R, laps=3.0, ramp_out=10.0)
    R2 = max(R - 0.2, 0.15)
    p2p = PointToPoint(start=(-0.3, -0.2, R), goal=(0.3, 0.2, R2), duration=8.0, t0=1.0)
    return {"circle": (circle, circle.t_stop + 10.0), "p2p": (p2p, p2p.t_stop + 10.0)}


def build(name: str, params, ts: float, R: float, seed: int):
    from cranectl.control import registry
    from cranectl.control.config import build_controller, load_config
    from cranectl.plant import CraneModel

    if name in ("lqr+i", "pid+ff"):
        model = CraneModel(params_nominal(params))
        return registry.build(name, ts=ts, u_max=params.limits.u_max, model=model, R_d=R)
    cfg_name = {"drive": "chapter-drive", "drive-nocomp": "chapter-drive",
                "drive-frozen": "chapter-drive",
                "tuned": "chapter-tuned", "drive-ind": "industrial-drive",
                "tuned-ind": "industrial-tuned-aff"}[name]
    cfg = load_config(ROOT / "src" / "cranectl" / "configs" / f"{cfg_name}.toml")
    cfg = replace(cfg, compensator=replace(cfg.compensator, seed=int(seed)))
    if name == "drive-nocomp":
        from cranectl.control.config import AdaptiveFFConfig

        # PD in place of PD + FCMAC, the R network's prior weight kept as a constant
        # feed-forward (the same prior knowledge), no adaptive feed-forward
        ff = (0.0, 0.0, -cfg.compensator.R.w_init)
        cfg = replace(cfg, adaptive_ff=AdaptiveFFConfig(),
                      position=replace(cfg.position, kind="pd", feedforward=ff))
    c = build_controller(cfg, ts=ts, warn=False)
    if name == "drive-frozen":
        c.learning = False  # every estimate and weight held where it starts
    return c


_NOMINAL = {}


def params_nominal(params):
    """The nominal crane a model-based baseline is designed on (the preset's)."""
    return _NOMINAL.get(params.name, params)


def metrics(res, t_stop: float) -> dict:
    from cranectl.metrics import drive_metrics, run_metrics, step_fraction

    m = run_metrics(res, t_stop)
    tv, at = drive_metrics(res)
    C = np.column_stack([res[f + "_cmd"] for f in ("F_x", "F_y", "F_R")])[:-1]
    sat = np.column_stack([res["sat_" + a] for a in ("x", "y", "R")]).max(axis=1)[:-1]
    return {"tv": tv, "at_limit": at, "steps5": step_fraction(res, 5.0), "ise": m["ise"],
            "peak": m["peak_swing"], "residual": m["residual_swing"],
            "final": m["final_error"], "diverged": float(not res.ok),
            "hold": _hold_error(res),
            "limit_cycle": float(_limit_cycle(C, sat, np.asarray(res.time)[:-1]))}


def _hold_error(res) -> float:
    """The largest |e| (x_w, y_w, R) over the run's last 10 s [m]."""
    from cranectl.metrics import AXES, tracking_error

    t = np.asarray(res.time)
    e = np.column_stack([tracking_error(res, a) for a in AXES])
    tail = t >= t[-1] - 10.0
    return float(np.sqrt((e[tail] ** 2).sum(axis=1)).max()) if res.ok else math.inf


def _limit_cycle(C, sat, t) -> bool:
    """A sustained oscillation at the limit: in the last 10 s, more than 20 % of samples
    at a limit and the saturated axis's command reversing sign at least 5 times."""
    tail = t >= t[-1] - 10.0
    if sat[tail].mean() <= 0.2:
        return False
    s = np.sign(C[tail])
    return bool((np.abs(np.diff(s, axis=0)) > 1).sum(axis=0).max() >= 5)


def one(args):
    name, label, params, ref, T, R, seed, cond, ts = args
    from cranectl.plant import CraneModel
    from cranectl.sim.loop import simulate

    c = build(name, params, ts, R, seed)
    res = simulate(CraneModel(params), c, ref, T, ts=ts, h=ts / 5, conditions=cond,
                   seed=seed)
    return label, name, metrics(res, ref.t_stop), res.meta.get("engine")


def table(rows, keys, names):
    lines = []
    head = f"{'case':<26}{'controller':<14}" + "".join(f"{k:>20}" for k in keys)
    lines.append(head)
    for case in dict.fromkeys(r[0] for r in rows):
        for n in names:
            vals = [r[2] for r in rows if r[0] == case and r[1] == n]
            if not vals:
                continue
            cells = []
            for k in keys:
                v = np.array([x[k] for x in vals])
                cells.append(f"{np.median(v):9.3g} / {np.max(v):8.3g}")
            lines.append(f"{case:<26}{n:<14}" + "".join(f"{c:>20}" for c in cells))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="3 scenarios, a look only")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=None, help="also write the page (Markdown) here")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS),
                    help="comma-separated labels; those ending in -ind run on the industrial "
                         "preset only (lqr+i and pid+ff run on both)")
    a = ap.parse_args(argv)
    from cranectl.plant import preset
    from cranectl.sim.batch import map_forked
    from cranectl.sim.conditions import PRESETS, Conditions, Sensing, Wind

    names = [n.strip() for n in a.controllers.split(",") if n.strip()]
    ind_only = [n for n in names if n.endswith("-ind")]
    names = [n for n in names if n not in ind_only]
    n = 3 if a.quick else a.seeds
    ts = 0.01
    nominal = preset("chapter")
    _NOMINAL[nominal.name] = nominal
    noisy = PRESETS["noisy"]
    delayed = PRESETS["noisy-delay"]
    jobs = []
    for k, m, f, R in scenarios(n, nominal, 9000 if a.quick else 9100):
        p = crane(nominal, m, f)
        for man, (ref, T) in references(R).items():
            for name in names:
                jobs.append((name, f"{man} noisy", p, ref, T, R, k, noisy, ts))
                jobs.append((name, f"{man} noisy +20ms", p, ref, T, R, k, delayed, ts))
    windy = Conditions("noisy+wind", Sensing(noise_position=5e-4, noise_angle=2e-3),
                       wind=Wind(lean_deg=1.0))
    for k in range(3 if a.quick else 5):  # noise seeds: 0-2 the design set, 100 on held out
        ref, T = references(0.6)["p2p"]
        for name in names:
            jobs.append((name, "p2p wind 1 deg", nominal, ref, T, 0.6,
                         k if a.quick else 100 + k, windy, ts))
    ind = preset("industrial")
    _NOMINAL[ind.name] = ind
    from cranectl.reference import PointToPoint

    ind_ref = PointToPoint(start=(-9.0, -5.4, 7.0), goal=(9.0, 5.4, 5.0), duration=40.0, t0=1.0)
    ind_names = [n for n in ("drive-ind", "tuned-ind", "lqr+i", "pid+ff")
                 if n in ind_only or n.replace("-ind", "") in names]
    for k in range(3):  # wind and noise seeds: 0-2 designed industrial-drive, 100-102 held out
        seed = k if a.quick else 100 + k
        for name in ind_names:
            jobs.append((name, "industrial wind", ind, ind_ref, ind_ref.t_stop + 20.0, 7.0,
                         seed, PRESETS["industrial"], ts))
    t0 = time.perf_counter()
    from contextlib import closing
    from functools import partial

    with closing(map_forked([partial(one, j) for j in jobs], a.workers)) as it:
        rows = [r for _, r in sorted(it, key=lambda ir: ir[0])]
    wall = time.perf_counter() - t0
    engines = sorted({r[3] for r in rows})
    keys = ("tv", "at_limit", "steps5", "ise", "peak", "residual", "final", "diverged",
            "limit_cycle")
    out = [f"cranectl bench_realistic: {len(jobs)} runs in {wall:.1f} s "
           f"({a.workers} workers; engines {', '.join(map(str, engines))}); "
           f"median / worst over {n} scenarios (wind: over seeds)", "",
           table(rows, keys, names + [n for n in ind_names if n not in names]), ""]
    out += verdicts(rows, names)
    mlines, ok = packaged_margins()
    out += ["", *mlines, "",
            f"  [{'met' if ok else 'NOT met'}] every packaged tuned config: gain >= 6 dB, "
            f"phase >= 30 deg, delay >= 3 samples at every line"]
    text = "\n".join(out)
    print(text)
    if a.out:
        page = ["# Realistic conditions: what a drive sees", "",
                "Written by `python benchmarks/bench_realistic.py"
                + (" --quick" if a.quick else f" --seeds {n}") + "`.", "",
                "Controllers:", ""] + [f"- `{k}`: {DESCRIPTION[k]}" for k in
                                       dict.fromkeys(names + ind_names)] + \
               ["", "On the industrial preset the baselines are built as the registry builds "
                "them for any crane: `lqr+i` with Bryson's weights from the crane's limits "
                "(designed on the exact state: behind the industrial sensor it sits at its "
                "limits), `pid+ff` with its PID gains scaled by the moved masses (the lab loop's "
                "bandwidth, `cranectl.campaigns.baselines.pid_ff_gains`; also designed on the "
                "exact state, it too sits at its limits behind the industrial sensor). Its "
                "runs: 18 m x 10.8 m diagonal in 40 s "
                "while hoisting from 7 m to 5 m, 20 s hold, the `industrial` conditions, seeds "
                + ("0-2 (the design set)." if a.quick else "100-102 (held out: "
                   "industrial-drive was designed on seeds 0-2)."), "",
                "The industrial final error is taken at the end of the hold, under the gusts: "
                "the damper moves the bridge to damp the swing they drive.", "",
                "```", text, "```", ""]
        tmp = Path(a.out + ".tmp")
        tmp.write_text("\n".join(page))
        tmp.replace(a.out)
    return 0


def _med(rows, case, name, key):
    v = [r[2][key] for r in rows if r[0] == case and r[1] == name]
    return float(np.median(v)) if v else math.nan


def packaged_margins() -> tuple[list[str], bool]:
    """Every packaged config's smallest gain, phase and delay margin over its axes at the
    tuner's shortest, middle and longest training line of its crane, under the conditions
    this benchmark runs it in with their command delay taken out (the tuner's margins
    term, :func:`cranectl.tune.tuner.margin_setup`): ``noisy`` on the chapter crane,
    ``industrial`` without its 20 ms on the industrial one, where the delay target is one
    sample over that delay. Returns the table's lines and whether every ``*-tuned*``
    config meets 6 dB, 30 deg and 3 samples."""
    from dataclasses import replace as _replace

    from cranectl.control.config import CONFIG_DIR, load_config
    from cranectl.margins import margins
    from cranectl.plant import preset
    from cranectl.sim.conditions import PRESETS
    from cranectl.tune import standard_sets

    lines = ["packaged configs' margins (the smallest over the axes and the three lines: gain "
             "dB, phase deg, delay samples; 'noisy' on chapter, 'industrial' without its delay "
             "on industrial):", "",
             f"{'config':<22}{'crane':<12}{'lines [m]':>16}{'gain':>8}{'phase':>8}{'delay':>8}"
             "  meets"]
    ok_tuned = True
    for path in sorted(CONFIG_DIR.glob("*.toml")):
        crane = "industrial" if path.stem.startswith("industrial") else "chapter"
        params = preset(crane)
        cond = PRESETS["noisy" if crane == "chapter" else "industrial"]
        if cond.drive is not None and cond.drive.delay:
            cond = _replace(cond, drive=_replace(cond.drive, delay=0))
        cfg = load_config(path)
        train, _ = standard_sets(params, full=True)
        Rs = sorted({min(sc.R_d for sc in train), float(np.median([sc.R_d for sc in train])),
                     max(sc.R_d for sc in train)})
        ms = [m for R in Rs for m in margins(cfg, params, R, 0.01, cond, n=1000)]
        g, ph, d = (min(getattr(m, k) for m in ms) for k in ("gain_db", "phase_deg",
                                                              "delay_samples"))
        meets = g >= 6 and ph >= 30 and d >= 3
        if "-tuned" in path.stem:
            ok_tuned &= meets
        where = "/".join(f"{R:.3g}" for R in Rs)
        lines.append(f"{path.stem:<22}{crane:<12}{where:>16}{g:>8.1f}{ph:>8.1f}{d:>8.2f}  "
                     f"{'yes' if meets else 'no'}")
    return lines, ok_tuned


def verdicts(rows, names) -> list[str]:
    if "drive" not in names:
        return []
    out = ["targets (drive):"]

    def say(what, ok, detail):
        out.append(f"  [{'met' if ok else 'NOT met'}] {what}: {detail}")

    for man in ("circle", "p2p"):
        c = f"{man} noisy"
        cd = f"{man} noisy +20ms"
        tv, tvl = _med(rows, c, "drive", "tv"), _med(rows, c, "lqr+i", "tv")
        if "lqr+i" in names:
            say(f"{man}: TV <= 2x lqr+i's", tv <= 2 * tvl, f"{tv:.3g} vs {tvl:.3g} N/s")
        lim = max(r[2]["at_limit"] for r in rows if r[0] == c and r[1] == "drive")
        say(f"{man}: <= 1 % of samples at a limit (worst)", lim <= 0.01, f"{100 * lim:.2f} %")
        st = max(r[2]["steps5"] for r in rows if r[0] == c and r[1] == "drive")
        say(f"{man}: steps > 5 N in <= 5 % of samples (worst)", st <= 0.05, f"{100 * st:.2f} %")
        tvd = _med(rows, cd, "drive", "tv")
        say(f"{man}: TV with 20 ms delay <= 2x without", tvd <= 2 * tv, f"{tvd:.3g} vs {tv:.3g}")
        lc = max(r[2]["limit_cycle"] for r in rows if r[0] == cd and r[1] == "drive")
        say(f"{man}: no sustained oscillation at the limit with 20 ms delay", lc == 0,
            "none" if lc == 0 else "seen")
        ise = _med(rows, c, "drive", "ise")
        if "pid+ff" in names and "lqr+i" in names:
            ip, il = _med(rows, c, "pid+ff", "ise"), _med(rows, c, "lqr+i", "ise")
            say(f"{man}: ISE median <= 1/2 pid+ff's and <= lqr+i's", ise <= ip / 2 and ise <= il,
                f"{ise:.3g} vs pid+ff {ip:.3g}, lqr+i {il:.3g}")
            d = [r[2]["ise"] for r in rows if r[0] == c and r[1] == "drive"]
            p = [r[2]["ise"] for r in rows if r[0] == c and r[1] == "pid+ff"]
            frac = float(np.mean(np.array(d) <= np.array(p)))
            say(f"{man}: ISE <= pid+ff's in >= 90 % of scenarios", frac >= 0.9,
                f"{100 * frac:.0f} %")
            for key in ("peak", "residual"):
                v, vl = _med(rows, c, "drive", key), _med(rows, c, "lqr+i", key)
                say(f"{man}: {key} swing median <= lqr+i's", v <= vl,
                    f"{v:.3g} vs {vl:.3g} deg")
        if "drive-nocomp" in names:
            i0 = _med(rows, c, "drive-nocomp", "ise")
            say(f"{man}: compensator off tracks >= 3x worse", i0 >= 3 * ise,
                f"{i0:.3g} vs {ise:.3g} ({i0 / ise:.2g}x)")
        if "drive-frozen" in names:  # the adaptation's own share, beyond the prior
            i1 = _med(rows, c, "drive-frozen", "ise")
            say(f"{man}: learning off (prior held) tracks >= 3x worse", i1 >= 3 * ise,
                f"{i1:.3g} vs {ise:.3g} ({i1 / ise:.2g}x)")
    w = [r[2]["final"] for r in rows if r[0] == "p2p wind 1 deg" and r[1] == "drive"]
    if w:
        say("wind 1 deg: final position error <= 5 mm (worst)", max(w) <= 0.005,
            f"{1e3 * max(w):.2f} mm")
    c = "industrial wind"
    if any(r[0] == c and r[1] == "drive-ind" for r in rows):
        i, il = _med(rows, c, "drive-ind", "ise"), _med(rows, c, "lqr+i", "ise")
        say("industrial: ISE <= lqr+i's (median)", i <= il, f"{i:.3g} vs {il:.3g} m^2 s")
        f = max(r[2]["final"] for r in rows if r[0] == c and r[1] == "drive-ind")
        h = max(r[2]["hold"] for r in rows if r[0] == c and r[1] == "drive-ind")
        say("industrial: final position error <= 20 mm (worst)", f <= 0.02,
            f"{1e3 * f:.1f} mm (the largest over the hold's last 10 s, where the damper moves "
            f"the bridge against the gusts: {1e3 * h:.0f} mm)")
        v, vl = _med(rows, c, "drive-ind", "residual"), _med(rows, c, "lqr+i", "residual")
        say("industrial: residual swing <= lqr+i's (median)", v <= vl, f"{v:.3g} vs {vl:.3g} deg")
        dv = sum(r[2]["diverged"] for r in rows if r[0] == c and r[1] == "drive-ind")
        say("industrial: no run diverges", dv == 0, f"{dv:.0f} diverged")
    return out


if __name__ == "__main__":
    sys.exit(main())
