"""The one tuning of the sliding-mode baseline, on the nominal crane, by a stated grid.

    python benchmarks/tune_baselines.py [--workers 2]

Procedure: every combination of the grid below for the hierarchical sliding-mode
controller (other gains as in ``SMC_GAINS``) runs two transfers on the nominal
``chapter`` preset at two line lengths: (0, 0, 0.6) -> (0.4, 0.3, 0.6) m and
(0, 0, 1.0) -> (-0.3, 0.4, 1.0) m, 4 s each, 14 s runs. The cost of a combination is
the sum over both runs of

    J = int (e_x^2 + e_y^2) dt [m^2 s]  +  int (alpha^2 + beta^2) dt [rad^2 s]

(a diverged run costs infinity). A combination is admissible only if it slides: in
the last 3 s of both runs the hierarchical surfaces S_x, S_y stay inside the boundary
layer |S| < phi (the sliding-mode premise; gains outside it chatter in the sampled
loop). The best admissible combination wins. The table of the best ten is printed, best first. The
chosen gains are committed in ``cranectl.control.smc.SMC_GAINS``; this script never
sees a campaign. The input-shaper baselines have nothing to tune (their frequency comes
from the measured line length; their PID is the chapter's lambda reading), and the MPC
uses Bryson's rule from stated tolerances.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import math

import numpy as np

GRID = {"a": (-1.0, -2.0, -4.0, -8.0), "c1": (0.25, 0.5, 1.0, 2.0),
        "c2": (3.0, 6.0, 12.0, 24.0), "kappa": (1.0, 2.0, 4.0, 8.0)}
TRANSFERS = (((0.0, 0.0, 0.6), (0.4, 0.3, 0.6)), ((0.0, 0.0, 1.0), (-0.3, 0.4, 1.0)))


def smc_factory(gains, ts, u_max=None):
    from cranectl.campaigns.baselines import build_baseline
    from cranectl.control.smc import HierarchicalSMC
    from cranectl.plant import CHAPTER

    base = build_baseline("smc", CHAPTER, ts=ts)
    return HierarchicalSMC(base.m[0], base.m[1], base.M_c, fv=base.fv, fc=base.fc, g=base.g,
                           ts=ts, **gains)


def cost(res) -> float:
    from cranectl.control.smc import SMC_GAINS

    if not res.ok:
        return math.inf
    late = res.time > res.time[-1] - 3.0
    for ax in ("x", "y"):
        if np.abs(res[f"ctrl.S_{ax}"][late]).max() >= SMC_GAINS["phi"]:
            return math.inf  # does not slide
    dt = np.diff(res.time, append=res.time[-1])
    e2 = (res["x_w"] - res["x_w_ref"]) ** 2 + (res["y_w"] - res["y_w_ref"]) ** 2
    s2 = res["alpha"] ** 2 + res["beta"] ** 2
    return float(np.sum((e2 + s2) * dt))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    from cranectl.reference import PointToPoint
    from cranectl.sim.batch import RunSpec, run_batch

    combos = [dict(zip(GRID, v)) for v in itertools.product(*GRID.values())]
    specs = [RunSpec(functools.partial(smc_factory, g),
                     reference=PointToPoint(start=s, goal=e, duration=4.0, t0=0.5),
                     params="chapter", duration=14.0)
             for g in combos for s, e in TRANSFERS]
    costs = run_batch(specs, workers=a.workers, metrics=cost)
    per = [sum(costs[2 * i:2 * i + 2]) for i in range(len(combos))]
    order = np.argsort(per)
    print("| rank | " + " | ".join(GRID) + " | J [m^2 s + rad^2 s] |")
    print("|---|" + "---|" * len(GRID) + "---|")
    for r, i in enumerate(order[:10]):
        print(f"| {r + 1} | " + " | ".join(f"{combos[i][k]:g}" for k in GRID)
              + f" | {per[i]:.5f} |")


if __name__ == "__main__":
    main()
