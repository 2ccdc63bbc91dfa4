"""Campaign timing and a paired comparison, measured in one run.

    python benchmarks/bench_campaign.py --samples 2 --out /tmp/bench-campaign [--dask]
        [--stats-samples 12]

1. Timing: every registry controller but the MPC (timed on its own: its compute per
   sample is printed) on the three manoeuvres, ``--samples`` samples, on a local process
   pool of ``--workers`` (default 2); with ``--dask`` the same campaign again on a Dask
   LocalCluster of as many single-threaded worker processes, and the ratio. The wall time
   per cell is extrapolated to 500 samples (stated as an extrapolation: the cells are
   independent, so the time scales with their number at the measured throughput).
   Run once with the sensor factor and once without (``--no-sensor-run``: the compiled
   loop takes no sensor, so only without it can it run).
2. Statistics: ``--stats-samples`` samples of the controllers in STATS on all three
   manoeuvres; per controller the median and 90th percentile of each metric, and the
   paired comparison of the best model-free cranectl controller (lowest mean rank of the
   median ISE and median residual swing over the manoeuvres) against each baseline.

Both take part with the committed tuned configuration of the preset
(``src/cranectl/configs/chapter-tuned.toml``, labelled ``chapter-tuned``), a model-free
cranectl controller like the registry's PD/PID/FCMAC entries.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

STATS = ("pid+antiswing", "pd+fcmac+antiswing", "pd+damper", "pd+fcmac+damper",
         "pd+tiled+damper", "pid+ff", "zv+pid+ff", "zvd+pid+ff", "ei+pid+ff", "smc", "lqr+i")
BASELINES = ("pid+ff", "zv+pid+ff", "zvd+pid+ff", "ei+pid+ff", "smc", "lqr+i", "mpc")


def tuned():
    """(label, TOML) of the committed tuned config of the chapter preset and of the
    drive-friendly one (``chapter-drive``)."""
    from cranectl.campaigns.cli import resolve_controllers
    from cranectl.control.config import packaged_config_path

    labels, configs = resolve_controllers("tuned", "chapter")
    return tuple(configs) + (("chapter-drive", packaged_config_path("chapter-drive").read_text()),)


def timed(cfg, out, executor=None, workers=2):
    from cranectl.campaigns import run_campaign

    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    info = run_campaign(cfg, out, executor=executor, workers=workers, progress=True,
                        plots=False)
    return time.perf_counter() - t, info


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2)
    ap.add_argument("--stats-samples", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="/tmp/bench-campaign")
    ap.add_argument("--dask", action="store_true")
    ap.add_argument("--sensor", choices=("on", "off"), default="on")
    ap.add_argument("--skip-timing", action="store_true")
    ap.add_argument("--skip-stats", action="store_true")
    ap.add_argument("--conditions", default="",
                    help="the statistics campaign under these conditions (campaign "
                         "--conditions: their sensing, drive delay and wind on every sample)")
    ap.add_argument("--page", default=None, metavar="FILE.md",
                    help="write the statistics part as a measurement page")
    a = ap.parse_args(argv)
    from cranectl.campaigns import CampaignConfig, results
    from cranectl.control import registry

    out = Path(a.out)
    rows_out = {}
    if not a.skip_timing:
        configs = tuned()
        ctrls = tuple(n for n in registry.names() if n != "mpc") + tuple(dict(configs))
        cfg = CampaignConfig(controllers=ctrls, reference="pid+antiswing", samples=a.samples,
                             seed=11, sensor=a.sensor == "on", configs=configs)
        wall, info = timed(cfg, out / f"pool-{a.sensor}", workers=a.workers)
        cells = info["total"]
        per = wall / cells
        print("| executor | sensor | cells | wall [s] | s per cell | 500-sample extrapolation [min] |")
        print("|---|---|---|---|---|---|")
        ext = per * 500 * len(ctrls) * 3 / 60
        print(f"| local pool ({a.workers}) | {a.sensor} | {cells} | {wall:.1f} | {per:.2f} | "
              f"{ext:.0f} (all controllers but the MPC) |")
        rows_out["pool"] = {"wall": wall, "cells": cells}
        if a.dask:
            import distributed

            with distributed.LocalCluster(n_workers=a.workers, threads_per_worker=1,
                                          processes=True, dashboard_address=None) as cl, \
                    distributed.Client(cl) as client:
                wall_d, info_d = timed(cfg, out / f"dask-{a.sensor}",
                                       executor=client.get_executor(pure=False),
                                       workers=a.workers)
            print(f"| Dask LocalCluster ({a.workers}) | {a.sensor} | {info_d['total']} | "
                  f"{wall_d:.1f} | {wall_d / info_d['total']:.2f} | ratio to the pool "
                  f"{wall_d / wall:.2f} |")
            same = ([{k: v for k, v in r.items() if k not in ("wall_s",)}
                     for r in results(out / f"pool-{a.sensor}")]
                    == [{k: v for k, v in r.items() if k not in ("wall_s",)}
                        for r in results(out / f"dask-{a.sensor}")])
            print(f"identical rows on both executors: {same}")
            rows_out["dask"] = {"wall": wall_d}
        rs = results(out / f"pool-{a.sensor}")
        by = {}
        for r in rs:
            by.setdefault(r["controller"], []).append(r["wall_s"])
        print("\n| controller | median wall per run [s] | compiled runs |")
        print("|---|---|---|")
        for c in ctrls:
            comp = sum(r["compiled"] for r in rs if r["controller"] == c)
            n = len(by[c])
            print(f"| {c} | {sorted(by[c])[n // 2]:.2f} | {int(comp)} of {n} |")
    if not a.skip_stats:
        from cranectl.campaigns.report import paired_table, quantile_table

        configs = tuned()
        stats = STATS + tuple(dict(configs))
        cfg = CampaignConfig(controllers=stats, reference="pid+antiswing",
                             samples=a.stats_samples, seed=2027, configs=configs,
                             conditions=a.conditions)
        wall, info = timed(cfg, out / "stats", workers=a.workers)
        page = []

        def say(text=""):
            print(text)
            page.append(text)

        say(f"\nstatistics campaign: {info['total']} runs in {wall:.0f} s")
        rows = results(out / "stats")
        for m in cfg.manoeuvres:
            say(f"\n### {m} (median / p90)\n")
            say("\n".join(quantile_table(rows, cfg, m)))
        import numpy as np

        free = [c for c in stats if not cfg.model_based(c)]
        score = {}
        for c in free:
            rk = []
            for m in cfg.manoeuvres:
                for met in ("ise", "residual_swing"):
                    med = {cc: np.median([r[met] for r in rows
                                          if r["controller"] == cc and r["manoeuvre"] == m])
                           for cc in free}
                    order = sorted(free, key=lambda cc: med[cc])
                    rk.append(order.index(c))
            score[c] = float(np.mean(rk))
        best = min(score, key=score.get)
        say(f"\nbest model-free cranectl controller (mean rank over median ISE and residual "
            f"swing): {best}  ({json.dumps(score)})")
        for m in cfg.manoeuvres:
            say(f"\n### {m}: baseline - {best} (negative: the baseline did better)\n")
            say("\n".join(paired_table(rows, cfg, m, best,
                                       metrics=("ise", "settling_time", "residual_swing",
                                                "peak_swing", "effort", "command_tv"),
                                       controllers=[c for c in BASELINES if c in stats])))
        if a.page:
            import platform
            import sys

            from cranectl.sim.conditions import conditions as _conditions

            cmd = "python benchmarks/bench_campaign.py " + " ".join(
                sys.argv[1:] if argv is None else argv)
            cond = _conditions(a.conditions) if a.conditions else None
            head = ["# Campaigns: the tuned and the drive-friendly controllers against the "
                    "baselines" + (f", under the `{cond.name}` conditions" if cond else ""), "",
                    f"- **Written by**: `{cmd}`.",
                    f"- **Machine**: {platform.machine()}, Python "
                    f"{platform.python_version()}, {a.workers} workers.",
                    f"- **When**: {time.strftime('%Y-%m-%d', time.gmtime())}.", "",
                    "The campaign's uncertain crane (payload, line, friction, a push, wind on "
                    "the payload) and "
                    + (f"the `{cond.name}` conditions ({cond.summary()}) in place of its own "
                       "sensor" if cond else "its own sensor (noise and encoder "
                       "quantisation, true rates)")
                    + f"; {len(stats)} controllers x {len(cfg.manoeuvres)} manoeuvres x "
                    f"{a.stats_samples} samples. `chapter-tuned` and `chapter-drive` are the "
                    "packaged configs; nothing was tuned on this campaign. The paired tables "
                    f"compare each baseline with `{best}`, the best model-free cranectl "
                    "controller here.", ""]
            path = Path(a.page)
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text("\n".join(head + page) + "\n")
            tmp.replace(path)
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
