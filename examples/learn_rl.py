"""Train a small policy with stable-baselines3 (PPO) for ``cranectl/CraneHoist-v0`` and run
it in a campaign beside the tuned FCMAC controller, the drive-friendly config and the
baselines.

    pip install 'cranectl[rl]'                 # stable-baselines3 and torch (see below)
    python examples/learn_rl.py --out rl-out   # training: 3-6 minutes on 2 cores (below)
    python examples/learn_rl.py --out rl-out --campaign 10 \\
        --page docs/measurements/learned.md    # and the campaign, and its page

Measured (``docs/measurements/learned.md``): the default 600 000 steps took 312 s on
2 cores shared at a load of 9-11, the first 300 000 of them 81 s at a load of about 2;
the held-out episodes and the campaign of 10 samples about a minute more.

Needs the ``rl`` extra. PyPI's ``torch`` for Linux brings the CUDA libraries (several
GB); the CPU-only wheel (about 190 MB) is enough here:
``pip install torch --index-url https://download.pytorch.org/whl/cpu`` first.

What it writes to ``--out`` (a new directory):

- ``ppo_policy.npz``: the trained policy as a :class:`cranectl.interop.policy.MLPPolicy`,
  which numpy alone runs (no torch): ``cranectl simulate --controller
  policy:rl-out/ppo_policy.npz``, or in any campaign ``--controllers ...,policy:...``;
- ``ppo_model.zip``, ``vecnormalize.pkl``: stable-baselines3's own files (to go on
  training);
- ``training.json``: the settings, the wall time and the held-out returns;
- with ``--campaign N``: ``campaign/``, a campaign of ``N`` samples (the campaign's
  uncertain cranes, sensor noise, pushes and wind on all three manoeuvres) of the policy
  beside :data:`CAMPAIGN_CONTROLLERS`, against ``chapter-tuned``; its summary is printed,
  and with ``--page FILE`` written with the training's figures as a measurement page.

The learning setup: PPO's default MLP (two hidden layers of 64, tanh) on 8 copies of the
environment; the observation is reduced to 14 features (:data:`FEATURES`: the tracking
errors and their rates, the swing and its rates, the reference's accelerations and the
line length) and normalised by running statistics (``VecNormalize``); the action is the
rig's PWM in [-1, 1] (:class:`cranectl.interop.gym_env.PWMAction`); the reward is the
environment's own (tracking, swing, effort), normalised for training only. Nothing
else of the crane is given to the learner. For the same task without a deep-learning
library, see ``examples/learn_policy.py`` (CMA-ES, an 11-weight linear policy).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

#: The features the policy sees, rows of a 14 x 19 map of the observation
#: (:data:`cranectl.interop.control_sys.CONTROLLER_INPUTS`).
FEATURE_NAMES = ("e_x", "e_y", "e_R", "e_x_dot", "e_y_dot", "e_R_dot", "alpha", "beta",
                 "alpha_dot", "beta_dot", "x_w_ddot_ref", "y_w_ddot_ref", "R_ddot_ref", "R")


def _features() -> np.ndarray:
    T = np.zeros((len(FEATURE_NAMES), 19))
    for a, (i, r) in enumerate(((0, 10), (1, 11), (4, 12), (5, 13), (6, 14), (9, 15))):
        T[a, i], T[a, r] = 1.0, -1.0  # position and rate errors on x_w, y_w, R
    for a, i in enumerate((2, 3, 7, 8, 16, 17, 18, 4)):
        T[6 + a, i] = 1.0
    return T


FEATURES = _features()

#: The controllers beside the learned policy in the campaign (the first is the reference
#: of the paired comparison).
CAMPAIGN_CONTROLLERS = ("chapter-tuned", "chapter-drive", "pid+antiswing",
                        "pd+fcmac+antiswing", "pid+ff", "zvd+pid+ff", "lqr+i", "smc")

#: PPO's settings (stable-baselines3's names); the rest are its defaults.
PPO_SETTINGS = dict(n_steps=256, batch_size=256, n_epochs=5, gamma=0.995,
                    learning_rate=3e-4)
N_ENVS = 8
LOG_STD_INIT = -1.0  # exploration: a standard deviation of 0.37 in PWM units (15 N)
HELD_OUT = range(10_000, 10_010)  # the held-out episodes' seeds


def _need_rl():
    """stable-baselines3, or a one-line reason it is missing (None, reason)."""
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as e:
        return None, (f"this example needs stable-baselines3 and torch ({e.name} is "
                      "missing): pip install 'cranectl[rl]'")
    return stable_baselines3, ""


def make_env(seed: int):
    """One training environment: ``CraneHoist``'s crane, PWM actions, the features."""
    import gymnasium as gym

    from cranectl.interop.gym_env import CraneEnv, PWMAction

    class Features(gym.ObservationWrapper):
        def __init__(self, env):
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (len(FEATURES),),
                                                    np.float64)

        def observation(self, observation):
            return FEATURES @ observation

    env = Features(PWMAction(CraneEnv(task="hoist")))
    env.reset(seed=seed)
    return env


def export_policy(model, vecnorm, u_max, ts: float):
    """The trained PPO policy (deterministic: the Gaussian's mean) with its observation
    normalisation as an :class:`~cranectl.interop.policy.MLPPolicy` of the raw
    observation, forces in [N]."""
    import torch

    from cranectl.interop.policy import MLPPolicy

    pol = model.policy
    mods = list(pol.mlp_extractor.policy_net) + [pol.action_net]
    linears = [m for m in mods if isinstance(m, torch.nn.Linear)]
    acts = {type(m) for m in mods if not isinstance(m, torch.nn.Linear)}
    if acts != {torch.nn.Tanh}:
        raise ValueError(f"expected tanh hidden layers, got {acts}")
    layers = [(m.weight.detach().double().numpy(), m.bias.detach().double().numpy())
              for m in linears]
    rms = vecnorm.obs_rms
    return MLPPolicy(layers, u_max, transform=FEATURES, obs_mean=np.asarray(rms.mean),
                     obs_std=np.sqrt(np.asarray(rms.var) + vecnorm.epsilon),
                     obs_clip=vecnorm.clip_obs, activation="tanh", ts=ts)


def train(timesteps: int, seed: int, out: Path, log=print) -> dict:
    """Train PPO, save its files and the exported policy to ``out``; the figures."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    torch.set_num_threads(1)  # one core: the machine is shared
    venv = VecNormalize(VecMonitor(DummyVecEnv([
        (lambda i=i: make_env(seed * 1000 + i)) for i in range(N_ENVS)])),
        gamma=PPO_SETTINGS["gamma"], clip_obs=10.0)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                policy_kwargs=dict(log_std_init=LOG_STD_INIT), **PPO_SETTINGS)
    t0 = time.perf_counter()
    every = max(1, timesteps // 10)
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def _on_step(self):
            if self.num_timesteps % every < N_ENVS:
                eps = [e["r"] for e in self.model.ep_info_buffer]
                log(f"{self.num_timesteps:8d} steps, {time.perf_counter() - t0:6.1f} s: "
                    f"mean training return {np.mean(eps) if eps else math.nan:9.2f}")
            return True

    model.learn(timesteps, callback=Progress())
    wall = time.perf_counter() - t0
    model.save(out / "ppo_model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    base = venv.venv.venv.envs[0].unwrapped
    policy = export_policy(model, venv, base.u_max, base.ts)
    policy.save(out / "ppo_policy.npz")
    return {"timesteps": int(model.num_timesteps), "train_s": wall, "seed": seed,
            "n_envs": N_ENVS, "ppo": PPO_SETTINGS, "log_std_init": LOG_STD_INIT,
            "torch": torch.__version__, "threads": torch.get_num_threads()}


def held_out(make_policy, seeds=None) -> np.ndarray:
    """Returns of ``cranectl/CraneHoist-v0`` under ``make_policy()`` for each seed (None:
    :data:`HELD_OUT`)."""
    from cranectl.interop.gym_env import CraneEnv, episode_returns

    env = CraneEnv(task="hoist")
    return episode_returns(env, make_policy, HELD_OUT if seeds is None else seeds)


def held_out_rows(policy_path: Path) -> list[tuple[str, list[float]]]:
    """(name, returns) of the learned policy and the tuned and chapter controllers."""
    from cranectl.control import registry
    from cranectl.control.builder import controller_for
    from cranectl.interop.policy import ControllerPolicy, MLPPolicy
    from cranectl.plant import preset

    pol = MLPPolicy.load(policy_path)
    rows = [("learned policy (PPO)", lambda: pol)]
    for cfg in ("chapter-tuned", "chapter-drive"):
        rows.append((f"{cfg} (config)", lambda cfg=cfg: ControllerPolicy(
            controller_for(cfg, preset("chapter"), 0.01))))
    rows.append(("pid+antiswing", lambda: ControllerPolicy(
        registry.build("pid+antiswing", ts=0.01, u_max=(40.0, 40.0, 40.0)))))
    return [(name, held_out(make).tolist()) for name, make in rows]


def policy_label(policy_path: Path) -> str:
    """The policy's name in the campaign: ``policy:`` and its path, relative to the
    working directory where it lies below it."""
    p = Path(policy_path).resolve()
    try:
        p = p.relative_to(Path.cwd())
    except ValueError:
        pass
    return f"policy:{p}"


def campaign(policy_path: Path, samples: int, out: Path, workers=None,
             controllers=CAMPAIGN_CONTROLLERS, time_scale: float = 1.0,
             manoeuvres=None) -> tuple[str, str]:
    """Run the policy beside ``controllers`` (the first the reference) in a campaign of
    ``samples`` samples in ``out``; its label and the summary's text."""
    from cranectl.campaigns.cli import resolve_controllers
    from cranectl.campaigns.design import MANOEUVRES
    from cranectl.campaigns.engine import CampaignConfig, run_campaign

    label = policy_label(policy_path)
    labels, configs = resolve_controllers(",".join((*controllers, label)), "chapter")
    cfg = CampaignConfig(controllers=labels, reference=labels[0], samples=samples,
                         configs=configs, time_scale=time_scale,
                         manoeuvres=tuple(manoeuvres or MANOEUVRES))
    info = run_campaign(cfg, out, workers=workers, progress=False, plots=False)
    if not info["complete"]:
        raise RuntimeError(f"the campaign did not complete: {info}")
    return label, (out / "summary.md").read_text()


# ---------------------------------------------------------------------- the page


def _section(summary: str, heading: str) -> list[str]:
    """The lines of ``summary`` under ``heading`` (a line), up to the next heading of
    the same or a higher level."""
    lines = summary.splitlines()
    level = len(heading) - len(heading.lstrip("#"))
    try:
        i = lines.index(heading)
    except ValueError:
        return []
    out = []
    for line in lines[i + 1:]:
        if line.startswith("#") and len(line) - len(line.lstrip("#")) <= level:
            break
        out.append(line)
    return out


def medians(rows, label, manoeuvre, metric) -> float:
    """The median of ``metric`` as the campaign's tables take it (an empirical quantile:
    a value that occurred)."""
    from cranectl.campaigns.stats import quantiles

    v = [r[metric] for r in rows if r["controller"] == label and r["manoeuvre"] == manoeuvre]
    return quantiles(v, (50,))[0] if v else math.nan


def verdict(rows, label: str, reference: str, manoeuvres) -> list[str]:
    """Sentences of fact on the policy against the reference, from the campaign's rows."""
    out = []
    for m in manoeuvres:
        div = sum(r["diverged"] for r in rows if r["controller"] == label
                  and r["manoeuvre"] == m)
        n = sum(1 for r in rows if r["controller"] == label and r["manoeuvre"] == m)
        parts = []
        for metric, unit in (("ise", "m^2 s"), ("residual_swing", "deg"),
                             ("final_error", "m")):
            a, b = medians(rows, label, m, metric), medians(rows, reference, m, metric)
            ratio = a / b if b and math.isfinite(a) and math.isfinite(b) else math.nan
            parts.append(f"median {metric} {a:.4g} {unit} against {b:.4g}"
                         + (f" ({ratio:.3g} x)" if math.isfinite(ratio) else ""))
        better = [r for r in rows if r["controller"] == label and r["manoeuvre"] == m]
        ref = {r["sample"]: r["ise"] for r in rows if r["controller"] == reference
               and r["manoeuvre"] == m}
        wins = sum(1 for r in better if r["sample"] in ref and r["ise"] < ref[r["sample"]])
        names = list(dict.fromkeys(r["controller"] for r in rows))
        ise = sorted(medians(rows, c, m, "ise") for c in names)
        rank = ise.index(medians(rows, label, m, "ise")) + 1
        out.append(f"- **{m}**: " + "; ".join(parts) + f"; a lower ISE than {reference} in "
                   f"{wins} of {len(better)} samples; diverged in {div:g} of {n}; its median "
                   f"ISE ranks {rank} of the {len(names)} controllers (1: the smallest).")
    return out


def write_page(path: Path, info: dict, summary: str, rows, label: str, reference: str,
               command: str) -> Path:
    """The measurement page: the training, the held-out returns, the campaign's tables
    (the policy's paired rows only) and the facts of the comparison; written whole or
    not at all."""
    from cranectl.campaigns.design import MANOEUVRES

    mans = [m for m in MANOEUVRES if any(r["manoeuvre"] == m for r in rows)]
    L = ["# A learned policy (PPO) beside the tuned FCMAC controller", "",
         f"- **Written by**: `{command}` (`examples/learn_rl.py`)"
         + (f"; the page rendered again from that run's files by `--from-run "
            f"{info['from_run']}`." if info.get("from_run") else "."),
         *([f"- **Evaluated again**: `{info['eval_command']}` on {info['evaluated']} "
            f"({info['eval_machine']}): the policy trained by the run above, its held-out "
            "episodes and campaign rerun with today's controllers."]
           if info.get("eval_command") else []),
         f"- **Machine**: {info['machine']}.",
         f"- **When**: {info['when']}.", "",
         "## Training", "",
         f"stable-baselines3 {info['sb3']} PPO (torch {info['torch']}, CPU, "
         f"{info['threads']} thread), {info['timesteps']} steps of `cranectl/CraneHoist-v0` "
         f"(point-to-point with hoisting, the chapter's crane, ideal conditions, payload "
         f"and friction drawn per episode) on {info['n_envs']} environments, seed "
         f"{info['seed']}: **{info['train_s']:.0f} s** of training. Settings: "
         + ", ".join(f"{k} {v}" for k, v in info["ppo"].items())
         + f", log_std_init {info['log_std_init']}; the default MLP (64, 64, tanh) on 14 "
           "features of the observation (tracking errors and rates, swing and rates, the "
           "reference's accelerations, the line length), normalised by running statistics; "
           "actions as PWM in [-1, 1]. The policy is exported to numpy "
           "(`cranectl.interop.policy.MLPPolicy`) and runs in the campaign by name, "
           f"`{label}`.", "",
         "## Held-out episodes", "",
         f"Return of `cranectl/CraneHoist-v0` (higher is better) on {len(HELD_OUT)} new "
         f"episodes (seeds {HELD_OUT.start}-{HELD_OUT.stop - 1}), each controller through "
         "`ControllerPolicy`:", "",
         "| controller | mean | worst | best |", "|---|---:|---:|---:|"]
    for name, R in info["held_out"]:
        R = np.asarray(R)
        L.append(f"| {name} | {R.mean():.2f} | {R.min():.2f} | {R.max():.2f} |")
    n = max((r["sample"] for r in rows), default=-1) + 1
    L += ["", "## The campaign", "",
          f"{n} samples of the campaign's uncertain crane (payload, line, friction, its "
          "sensor noise and quantisation, a push, wind-like force noise) on "
          f"{', '.join(mans)}; `{reference}` is the reference of the paired comparison. "
          "The policy never saw the campaign's sensor, its pushes, the circle or the "
          "campaign's manoeuvre durations in training.", "",
          "### What the numbers say", ""]
    L += verdict(rows, label, reference, mans)
    for m in mans:
        L += ["", f"### {m} (median / p90)", ""]
        L += [x for x in _section(summary, f"## {m}") if x.strip()]
    L += ["", f"### Paired differences of the policy against `{reference}`", "",
          "d = policy - reference per sample (negative: the policy did better); median "
          "with a 95 % bootstrap interval, share of samples where the policy did better, "
          "Wilcoxon p (as the campaign's summary).", ""]
    for m in mans:
        sec = _section(summary, f"### {m}")
        table = [x for x in sec if x.startswith("| controller") or x.startswith("|---")]
        body = [x for x in sec if x.startswith(f"| {label} |")]
        if body:
            L += [f"**{m}**", "", *table[:2], *body, ""]
    L += ["## What this does and does not say", "",
          "One training seed and a budget of minutes: a small policy-gradient learner on "
          "the environment's reward, compared with controllers whose structure (PD, "
          "anti-swing, the FCMAC's learned compensation) encodes what is known of the "
          "crane. The campaign runs the policy off the task it was trained on (other "
          "manoeuvres, a noisy and quantised sensor, pushes); a longer budget, training "
          "under the campaign's conditions, or a reward weighted as the campaign's metrics "
          "would each change its numbers. The figures above are measured, not "
          "extrapolated."]
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text("\n".join(L) + "\n")
    os.replace(tmp, path)
    return path


def page_from_run(run: Path, page: Path) -> Path:
    """:func:`write_page` from the files of a finished run in ``run``."""
    from cranectl.campaigns.engine import load_config, results

    info = json.loads((run / "training.json").read_text())
    info["from_run"] = str(run)
    cfg = load_config(run / "campaign")
    label = next(c for c in cfg.controllers if c.startswith("policy:"))
    return write_page(page, info, (run / "campaign" / "summary.md").read_text(),
                      results(run / "campaign"), label, cfg.reference,
                      info.get("command", "python examples/learn_rl.py"))


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} logical cores shared, load {load:.1f} at the start, "
            f"{platform.system()}, Python {platform.python_version()}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="a new directory for the model, the "
                    "policy and the campaign")
    ap.add_argument("--timesteps", type=int, default=600_000,
                    help="training steps (default %(default)s: 312 s measured on 2 busy cores)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--campaign", type=int, default=0, metavar="N",
                    help="then a campaign of N samples (0: none)")
    ap.add_argument("--workers", type=int, default=1, help="campaign workers (default 1)")
    ap.add_argument("--time-scale", type=float, default=1.0,
                    help="scale the campaign's manoeuvres (< 1: faster, a quick look)")
    ap.add_argument("--page", default=None, metavar="FILE.md",
                    help="write the measurement page (needs --campaign)")
    ap.add_argument("--from-run", default=None, metavar="DIR",
                    help="write --page from the files of an earlier run in DIR (its "
                         "training.json and campaign/; no training, no torch)")
    ap.add_argument("--policy", default=None, metavar="DIR",
                    help="no training: the policy an earlier run trained (DIR's "
                         "ppo_policy.npz and training.json), evaluated again into --out with "
                         "today's controllers (held-out episodes and --campaign; no torch)")
    a = ap.parse_args(argv)
    if a.from_run is not None:
        if a.page is None or not a.page.endswith(".md"):
            ap.error("--from-run DIR needs --page FILE.md")
        try:
            page_from_run(Path(a.from_run), Path(a.page))
        except (OSError, ValueError, KeyError, StopIteration) as e:
            ap.exit(2, f"--from-run {a.from_run}: not a finished run with a campaign ({e})\n")
        print(f"wrote {a.page}")
        return 0
    if a.out is None:
        ap.error("--out DIR is needed (a new directory)")
    out = Path(a.out)
    if a.timesteps < 1 or a.campaign < 0 or a.workers < 1 or a.seed < 0 \
            or not (math.isfinite(a.time_scale) and a.time_scale > 0):
        ap.error("--timesteps and --workers must be >= 1, --campaign and --seed >= 0, "
                 "--time-scale > 0")
    if out.exists():
        ap.error(f"--out {a.out} exists; give a new directory")
    if a.page is not None and (not a.campaign or not a.page.endswith(".md")):
        ap.error("--page FILE.md needs --campaign N")
    t0 = time.perf_counter()
    load = machine()
    cmd = "python examples/learn_rl.py " + " ".join(sys.argv[1:] if argv is None else argv)
    if a.policy is not None:  # an earlier run's policy, evaluated again
        src = Path(a.policy)
        try:
            info = json.loads((src / "training.json").read_text())
            policy = (src / "ppo_policy.npz").read_bytes()
        except (OSError, ValueError) as e:
            ap.exit(2, f"--policy {a.policy}: not a finished training run ({e})\n")
        out.mkdir(parents=True)
        (out / "ppo_policy.npz").write_bytes(policy)
        info.update(evaluated=time.strftime("%Y-%m-%d", time.gmtime()), eval_machine=load,
                    eval_command=cmd, trained_in=str(src))
        print(f"the policy trained in {src} ({info['timesteps']} steps), evaluated again\n")
    else:
        sb3, why = _need_rl()
        if sb3 is None:
            ap.exit(2, why + "\n")
        import torch

        out.mkdir(parents=True)
        info = train(a.timesteps, a.seed, out)
        info.update(sb3=sb3.__version__, torch=torch.__version__, machine=load,
                    when=time.strftime("%Y-%m-%d", time.gmtime()), command=cmd)
        print(f"\ntrained {info['timesteps']} steps in {info['train_s']:.1f} s; "
              f"policy: {out / 'ppo_policy.npz'}\n")
    info["held_out"] = held_out_rows(out / "ppo_policy.npz")
    print(f"held-out episodes (seeds {HELD_OUT.start}-{HELD_OUT.stop - 1}): return "
          "(higher is better)\n\n| controller | mean | worst | best |\n|---|---:|---:|---:|")
    for name, R in info["held_out"]:
        print(f"| {name} | {np.mean(R):.2f} | {np.min(R):.2f} | {np.max(R):.2f} |")
    (out / "training.json").write_text(json.dumps(info, indent=1))
    if a.campaign:
        label, summary = campaign(out / "ppo_policy.npz", a.campaign, out / "campaign",
                                  a.workers, controllers=CAMPAIGN_CONTROLLERS,
                                  time_scale=a.time_scale)
        print("\n" + summary)
        if a.page:
            from cranectl.campaigns.engine import results

            write_page(Path(a.page), info, summary, results(out / "campaign"), label,
                       CAMPAIGN_CONTROLLERS[0], info.get("command", cmd))
            print(f"wrote {a.page}")
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
