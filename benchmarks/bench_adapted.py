"""Every packaged config carried onto a crane none of them was made for.

    python benchmarks/bench_adapted.py [--plant workshop] [--conditions industrial,noisy-delay]
        [--page docs/measurements/adapted.md]

For each packaged config: whether, run on ``--plant`` as it is, it is refused or warned
about before it runs (``cranectl.control.fit.check_fit``); then the config carried over
by the rule alone (``adapt_config``, what ``cranectl config adapt --keep-gains`` writes)
and by the rule with the gains of an unstable loop lowered (``stabilise`` under each
``--conditions``, what ``cranectl config adapt`` writes by default), each run on the
tuner's held-out scenarios of the "Your crane" guide's job (a 10 m diagonal move in 20 s
hoisting 2 m, held 12 s; lines 30-85 % of the line range, payloads 0.5-1.5 times the
crane's, seeds never trained on) under those conditions. One row per config, variant and
conditions: how many of the runs diverged, the mean and worst ISE of the tracking error
(x_w, y_w, R) over the whole run [m^2 s] of those that did not, and the mean residual
swing from 5 s after the move [deg]. A few minutes on two cores.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    from cranectl._cli import plant_from_args
    from cranectl.cli import config_source
    from cranectl.control.builder import controller_for
    from cranectl.control.config import CONFIG_DIR, packaged_config
    from cranectl.control.fit import adapt_config, check_fit, errors
    from cranectl.margins import stabilise
    from cranectl.metrics import residual_swing
    from cranectl.plant import CraneModel
    from cranectl.sim import simulate
    from cranectl.sim.conditions import conditions as _conditions
    from cranectl.tune import Manoeuvre, standard_sets

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plant", default="workshop")
    ap.add_argument("--conditions", default="industrial,noisy-delay")
    ap.add_argument("--page", default=None, help="also write the page (Markdown) here")
    a = ap.parse_args(argv)
    params = plant_from_args(a)
    conds = [_conditions(c) for c in a.conditions.split(",")]
    man = Manoeuvre(kind="p2p", duration=20.0, hold=12.0, distance=10.0, hoist=-2.0)
    _, held = standard_sets(params, lines=(0.3, 0.85))
    ts = 0.01
    head = (f"crane {params.name}: p2p 10 m diagonal in 20 s, hoist -2 m, hold 12 s; "
            f"{len(held)} held-out scenarios per row")
    rows = ["| config | unadapted | variant | conditions | diverged | ISE mean [m^2 s] | "
            "ISE worst | residual mean [deg] |", "|---|---|---|---|---|---|---|---|"]
    print(head)
    print("\n".join(rows))
    t0 = time.perf_counter()
    total = {}
    for path in sorted(CONFIG_DIR.glob("*.toml")):
        name = path.stem
        cfg = packaged_config(name)
        found = check_fit(cfg, params, ts)
        verdict = "refused" if errors(found) else ("warned" if found else "runs silently")
        rule = adapt_config(cfg, config_source(name), params)
        for cond in conds:
            variants = [("rule", rule), ("rule + stabilise", stabilise(rule, params, ts, cond)[0])]
            for label, c in variants:
                ise, resid, bad = [], [], 0
                for sc in held:
                    r = simulate(CraneModel(sc.crane(params)),
                                 controller_for(c, params, ts, seed=sc.seed, warn=False),
                                 man.reference(params, sc.R_d), man.length(params, sc.R_d),
                                 ts=ts, h=2e-3, conditions=cond, seed=sc.seed)
                    if not r.ok:
                        bad += 1
                        continue
                    e = np.array([r[k] - r[k + "_ref"] for k in ("x_w", "y_w", "R")])
                    ise.append(float(np.sum(e ** 2) * ts))
                    resid.append(residual_swing(r, man.reference(params, sc.R_d).t_stop
                                                + man.residual_after))
                key = (label, cond.name)
                total[key] = total.get(key, 0) + bad
                f = (lambda v, fn: f"{fn(v):.3g}" if v else "-")
                row = (f"| {name} | {verdict} | {label} | {cond.name} | {bad} of {len(held)} | "
                       f"{f(ise, np.mean)} | {f(ise, np.max)} | {f(resid, np.mean)} |")
                rows.append(row)
                print(row, flush=True)
    n = len(list(CONFIG_DIR.glob("*.toml"))) * len(held)
    summary = [f"- {label} under {c}: {k} of {n} runs diverged" for (label, c), k in total.items()]
    print("\n".join(summary))
    print(f"({time.perf_counter() - t0:.0f} s)")
    if a.page:
        page = ["# Packaged configs on another crane", "",
                f"Written by `python benchmarks/bench_adapted.py --plant {a.plant} "
                f"--conditions {a.conditions}`.", "",
                "Each packaged config on a crane none of them was made for: refused or warned "
                "about as it is; carried over by the rule alone (`cranectl config adapt "
                "--keep-gains`), and by the rule with an unstable loop's gains lowered "
                "(`cranectl config adapt`, `cranectl.margins.stabilise`) under the row's "
                "conditions. " + head + ". ISE and residual swing over the runs that did "
                "not diverge.", ""] + rows + ["", *summary, ""]
        from cranectl._io import atomic_write

        atomic_write(Path(a.page), lambda fh: fh.write("\n".join(page)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
