"""Your crane: a tuned config against the baselines built for the same crane.

    python benchmarks/bench_your_crane.py --plant workshop --config DIR/tuned.toml \
        [--config OTHER.toml ...] --distance 10 --move-time 20 --hoist -2 --hold 12 \
        --line-range 0.3,0.85

Runs each config and the registry's ``lqr+i`` and ``pid+ff`` (as built for the crane by
default: designed on its nominal model at each scenario's line) on the tuner's held-out
scenarios (payload and line inside the training ranges, seeds never trained on) of the
point-to-point move with hoisting, once in still air and once with a steady wind leaning
the payload ``--wind`` degrees, behind the ``--conditions``' sensing and drive (default
``noisy-delay``, what the tuner trains through), and prints one table row per controller and condition:
the mean and worst ISE of the tracking error (x_w, y_w, R) over the whole run [m^2 s],
the mean and worst residual swing from 5 s after the move [deg], and how many runs did
not finish. Nothing is written. A few minutes on two cores.
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv=None) -> int:
    from cranectl._cli import config_from_arg, plant_from_args
    from cranectl.control.builder import controller_for
    from cranectl.metrics import residual_swing
    from cranectl.plant import CraneModel
    from cranectl.sim import simulate
    from cranectl.sim.conditions import Conditions, Wind
    from cranectl.tune import Manoeuvre, standard_sets
    from cranectl.tune.cli import _pair

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plant", default="workshop")
    ap.add_argument("--config", action="append", default=[])
    ap.add_argument("--distance", type=float, default=10.0)
    ap.add_argument("--move-time", type=float, default=20.0)
    ap.add_argument("--hoist", type=float, default=-2.0)
    ap.add_argument("--hold", type=float, default=12.0)
    ap.add_argument("--axes", default="xy")
    ap.add_argument("--line-range", type=_pair, default=(0.3, 0.85))
    ap.add_argument("--payload-range", type=_pair, default=(0.5, 1.5))
    ap.add_argument("--wind", type=float, default=1.0, help="steady wind's lean [deg]")
    ap.add_argument("--conditions", default="noisy-delay",
                    help="the sensing and drive of every run (a preset of "
                         "cranectl.sim.conditions; default %(default)s, the tuner's), with "
                         "still air and then the steady wind")
    ap.add_argument("--h", type=float, default=2e-3)
    a = ap.parse_args(argv)
    params = plant_from_args(a)
    man = Manoeuvre(kind="p2p", duration=a.move_time, hold=a.hold, axes=a.axes,
                    distance=a.distance, hoist=a.hoist)
    _, held = standard_sets(params, payloads=a.payload_range, lines=a.line_range)
    ts = 0.01
    entries = [(c, config_from_arg(c)) for c in a.config] + [("lqr+i", None), ("pid+ff", None)]
    from cranectl.sim.conditions import conditions as _conditions

    base = _conditions(a.conditions)
    still = Conditions("still", base.sensing, base.drive)
    windy = Conditions("wind", base.sensing, base.drive,
                       Wind(lean_deg=a.wind, direction_deg=45.0))
    print(f"crane {params.name}: p2p {a.distance:g} m on {a.axes} in {a.move_time:g} s, hoist "
          f"{a.hoist:g} m, hold {a.hold:g} s; {len(held)} held-out scenarios; sensing and "
          f"drive: {base.name} ({base.summary()})")
    print("| controller | air | ISE mean [m^2 s] | ISE worst | residual mean [deg] | "
          "residual worst | not finished |")
    print("|---|---|---|---|---|---|---|")
    for label, cfg in entries:
        for cond in (still, windy):
            ise, resid, bad = [], [], 0
            for sc in held:
                crane = sc.crane(params)
                ref = man.reference(params, sc.R_d)
                if cfg is None:
                    ctrl = controller_for(label, params, ts, R_d=sc.R_d)
                else:
                    ctrl = controller_for(cfg, params, ts, seed=sc.seed, warn=False)
                r = simulate(CraneModel(crane), ctrl, ref, man.length(params, sc.R_d), ts=ts,
                             h=a.h, conditions=cond, seed=sc.seed)
                if not r.ok:
                    bad += 1
                    continue
                e = np.array([r[k] - r[k + "_ref"] for k in ("x_w", "y_w", "R")])
                ise.append(float(np.sum(e ** 2) * ts))
                resid.append(residual_swing(r, ref.t_stop + man.residual_after))
            f = (lambda v, fn: f"{fn(v):.4g}" if v else "-")
            print(f"| {label} | {cond.name} | {f(ise, np.mean)} | {f(ise, np.max)} | "
                  f"{f(resid, np.mean)} | {f(resid, np.max)} | {bad} of {len(held)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
