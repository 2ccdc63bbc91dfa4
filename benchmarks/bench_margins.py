"""The margins of the packaged configs' loops, read by python-control and by
``cranectl.margins.frd_margins``, in the same run.

    python benchmarks/bench_margins.py [--page docs/measurements/margins.md]

Every packaged composite config on every preset, at the preset's shortest, middle and
longest line, under ideal, ``noisy-delay`` and ``industrial`` conditions (the delay taken
out as the margins commands do), at 300 and 1000 frequencies: each axis's broken loop
(``cranectl.margins.loop_responses``) read by ``control.stability_margins`` on
``control.frd(L, w, dt=ts)`` (the baseline) and by ``frd_margins``. One table: the loops
read, how many gave other gain or phase margins or crossover frequencies (compared
exactly, NaN equal to NaN), the time of each reader, and their ratio. Under a minute.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from pathlib import Path


def main(argv=None) -> int:
    import control

    from cranectl.control.config import CONFIG_DIR, packaged_config
    from cranectl.margins import frd_margins, loop_responses, operating_lines, split_delay
    from cranectl.plant import PRESETS, preset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--page", default=None, help="also write the page (Markdown) here")
    a = ap.parse_args(argv)

    names = sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))
    by_n = {}
    for name, crane, cond_name in itertools.product(names, sorted(PRESETS),
                                                   [None, "noisy-delay", "industrial"]):
        cfg = packaged_config(name)
        if getattr(cfg, "is_baseline", False):
            continue
        p = preset(crane)
        cond, _ = split_delay(cond_name)
        for R, n in itertools.product(operating_lines(p), (300, 1000)):
            w, L = loop_responses(cfg, p, R, 0.01, cond, n=n)
            row = by_n.setdefault(n, [0, 0, 0.0, 0.0])
            for i in range(3):
                t0 = time.perf_counter()
                gm, pm, _sm, wpc, wgc, _ws = control.stability_margins(
                    control.frd(L[:, i], w, dt=0.01))
                t1 = time.perf_counter()
                ours = frd_margins(L[:, i], w)
                t2 = time.perf_counter()
                theirs = tuple(float(v) for v in (gm, pm, wpc, wgc))
                row[0] += 1
                row[1] += not all((math.isnan(x) and math.isnan(y)) or x == y
                                  for x, y in zip(ours, theirs))
                row[2] += t1 - t0
                row[3] += t2 - t1
    head = (f"{'frequencies':>11} {'loops':>6} {'different':>9} {'python-control [s]':>18} "
            f"{'frd_margins [s]':>15} {'ratio':>6}")
    lines = [head]
    md = ["| frequencies | loops | different | python-control [s] | frd_margins [s] | ratio |",
          "|---|---|---|---|---|---|"]
    for n, (k, bad, t_pc, t_us) in sorted(by_n.items()):
        lines.append(f"{n:>11} {k:>6} {bad:>9} {t_pc:>18.2f} {t_us:>15.2f} {t_pc / t_us:>6.1f}")
        md.append(f"| {n} | {k} | {bad} | {t_pc:.2f} | {t_us:.2f} | {t_pc / t_us:.1f} |")
    print("\n".join(lines))
    if a.page:
        page = ["# Reading the margins", "",
                "Written by `python benchmarks/bench_margins.py --page "
                "docs/measurements/margins.md`.", "",
                "Every packaged composite config on every preset, at the shortest, middle and "
                "longest line, under ideal, noisy-delay and industrial conditions: each "
                "axis's broken loop read by python-control's `stability_margins` (on an "
                "interpolating FRD, which it evaluates one frequency at a time) and by "
                "`cranectl.margins.frd_margins` (the same spline, brackets and root "
                "finding, the grid evaluated at once). `different`: loops whose gain or "
                "phase margin or crossover frequency differ at all (exact comparison). "
                "The ratio is python-control's time over frd_margins', measured in the "
                "same run.", "", *md, ""]
        from cranectl._io import atomic_write

        atomic_write(Path(a.page), lambda fh: fh.write("\n".join(page)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
