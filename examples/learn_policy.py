"""Learn a small policy for ``cranectl/CraneHoist-v0`` and compare it with the tuned FCMAC
controller and PID + anti-swing on the same held-out episodes.

    python examples/learn_policy.py                  # about 2-3 minutes on 2 cores
    python examples/learn_policy.py --generations 5  # a quicker look
    python examples/learn_policy.py --campaign 6 --out camp/   # and a campaign

With ``--campaign N`` the learned policy is registered as a controller
(``learned-linear``, a :class:`cranectl.interop.policy.PolicyController`) and run in a
campaign of ``N`` samples (:func:`cranectl.campaigns.engine.run_campaign`: the
campaign's uncertain cranes, sensor noise, pushes and wind, all three manoeuvres)
beside the ``chapter-tuned`` configuration, the reference of the paired comparison;
the campaign's ``summary.md`` is printed.

The learner is policy search by CMA-ES (the ``cma`` library of the ``tune`` extra; no
deep-learning library is needed): the policy is linear in the observation's tracking
errors and swing, per axis,

    F_x = -(w0 e_x + w1 e_x_dot) + w2 alpha + w3 alpha_dot        (and F_y with beta)
    F_R = -(w8 e_R + w9 e_R_dot) - w10                            (w10: the hold force)

11 weights, scored by the return of ``--train`` episodes of the vectorised environment
(one compiled step for all of them). Each candidate sees the same episodes; the
held-out episodes (seeds from 10 000) are new cranes and moves for all three
controllers. A learned policy of this size is a gain-scheduled-free PD + swing
feedback: the comparison says what the structure and the learned feedback buy, not
what a deep policy could.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


class LinearPolicy:
    """``obs -> forces`` with the 11 weights of the module docstring (any leading batch
    dimensions)."""

    def __init__(self, w):
        self.w = np.asarray(w, dtype=float)

    def __call__(self, obs):
        o = np.asarray(obs, dtype=float)
        w = self.w
        ex, ey, eR = o[..., 0] - o[..., 10], o[..., 1] - o[..., 11], o[..., 4] - o[..., 12]
        vx, vy, vR = o[..., 5] - o[..., 13], o[..., 6] - o[..., 14], o[..., 9] - o[..., 15]
        fx = -(w[0] * ex + w[1] * vx) + w[2] * o[..., 2] + w[3] * o[..., 7]
        fy = -(w[4] * ey + w[5] * vy) + w[6] * o[..., 3] + w[7] * o[..., 8]
        fR = -(w[8] * eR + w[9] * vR) - w[10]
        return np.stack([fx, fy, fR], axis=-1)


#: Scales of the weights (CMA-ES searches w / SCALE around 1): N/m, N s/m, N/rad,
#: N s/rad, and the hold force [N].
SCALE = np.array([200, 50, 20, 5, 200, 50, 20, 5, 200, 50, 12.0])


def episode_returns(venv, policy, seed):
    """The return of each crane's first episode (vectorised environment, one reset)."""
    obs, _ = venv.reset(seed=seed)
    total = np.zeros(venv.num_envs)
    alive = np.ones(venv.num_envs, dtype=bool)
    for _ in range(int(venv.steps.max())):
        obs, r, term, trunc, _ = venv.step(policy(obs))
        total += np.where(alive, r, 0.0)
        alive &= ~(term | trunc)
        if not alive.any():
            break
    return total


def held_out(env, make_policy, seeds):
    """Returns of the single environment under ``make_policy()`` for each seed."""
    from cranectl.interop.gym_env import episode_returns

    return episode_returns(env, make_policy, seeds)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--popsize", type=int, default=10)
    ap.add_argument("--train", type=int, default=16, help="training episodes per candidate")
    ap.add_argument("--test", type=int, default=10, help="held-out episodes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--campaign", type=int, default=0, metavar="N",
                    help="then a campaign of N samples beside chapter-tuned (0: none)")
    ap.add_argument("--out", default=None, help="the campaign's directory (default: a "
                    "temporary one); must not exist yet")
    ap.add_argument("--workers", type=int, default=None, help="campaign workers")
    a = ap.parse_args(argv)
    if min(a.generations, a.popsize, a.train, a.test) < 1 or a.campaign < 0:
        ap.error("--generations, --popsize, --train and --test must be >= 1, --campaign >= 0")
    if a.out is not None and Path(a.out).exists():
        ap.error(f"--out {a.out} exists; give a new directory")
    try:
        import cma
    except ImportError:
        ap.exit(2, "this example needs cma: pip install 'cranectl[tune]'\n")

    from cranectl.control.builder import controller_for
    from cranectl.interop.gym_env import CraneEnv, CraneVectorEnv
    from cranectl.interop.policy import ControllerPolicy

    t0 = time.perf_counter()
    venv = CraneVectorEnv(a.train, task="hoist")
    es = cma.CMAEvolutionStrategy(np.ones(len(SCALE)), 0.3,
                                  {"popsize": a.popsize, "seed": a.seed + 1, "verbose": -9})
    for g in range(a.generations):
        cand = es.ask()
        cost = [-episode_returns(venv, LinearPolicy(np.asarray(c) * SCALE), a.seed).mean()
                for c in cand]
        es.tell(cand, cost)
        print(f"generation {g + 1:2d}: best mean return {-min(cost):9.2f}", flush=True)
    w = np.asarray(es.result.xbest) * SCALE
    t_train = time.perf_counter() - t0
    print(f"\ntrained in {t_train:.1f} s; weights {np.round(w, 2).tolist()}\n")

    env = CraneEnv(task="hoist")
    seeds = range(10_000, 10_000 + a.test)
    rows = [
        ("learned linear policy (CMA-ES)", lambda: LinearPolicy(w)),
        ("chapter-tuned (PD + FCMAC)", lambda: ControllerPolicy(
            controller_for("chapter-tuned", env.params, env.ts))),
        ("pid+antiswing (the chapter's)", lambda: ControllerPolicy(
            controller_for("pid+antiswing", env.params, env.ts))),
    ]
    print(f"held-out episodes of cranectl/CraneHoist-v0 (seeds {seeds.start}-"
          f"{seeds.stop - 1}): return (higher is better)\n")
    print("| controller | mean | worst | best |")
    print("|---|---:|---:|---:|")
    for name, make in rows:
        R = held_out(env, make, seeds)
        print(f"| {name} | {R.mean():.2f} | {R.min():.2f} | {R.max():.2f} |")
    if a.campaign:
        print()
        print(campaign(w, a.campaign, a.out, a.workers, env.ts))
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")
    return 0


def campaign(w, samples, out, workers, ts) -> str:
    """Run the learned policy beside ``chapter-tuned`` in a campaign; its summary."""
    import tempfile
    from importlib.resources import files

    from cranectl.campaigns.engine import CampaignConfig, run_campaign
    from cranectl.control import registry
    from cranectl.interop.policy import PolicyController

    if "learned-linear" not in registry.REGISTRY:
        registry.register("learned-linear", lambda o: PolicyController(
            LinearPolicy(w), ts=o["ts"], name="learned-linear"),
            "the linear policy learned by examples/learn_policy.py")
    toml = (files("cranectl") / "configs" / "chapter-tuned.toml").read_text()
    cfg = CampaignConfig(controllers=("tuned", "learned-linear"), reference="tuned",
                         samples=samples, ts=ts, configs=(("tuned", toml),))
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(out) if out is not None else Path(tmp) / "campaign"
        info = run_campaign(cfg, target, workers=workers, progress=False, plots=False)
        return (target / "summary.md").read_text() if info["complete"] else \
            f"campaign incomplete: {info}"


if __name__ == "__main__":
    raise SystemExit(main())
