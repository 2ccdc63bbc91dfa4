"""examples/learn_rl.py: its glue (the features, the campaign entry of a saved policy, the
page) runs without torch; the training and the export, only with the ``rl`` extra."""

import math
import sys

import numpy as np
import pytest

from tests.interop.examples import load_example

pytest.importorskip("gymnasium")



def _example():
    return load_example("learn_rl")


def _sb3():
    return pytest.importorskip(
        "stable_baselines3", reason="the rl extra (stable-baselines3, torch) is not "
                                    "installed: pip install 'cranectl[rl]'")


def test_the_features_are_the_tracking_errors_the_swing_and_the_line():
    ex = _example()
    o = np.random.default_rng(0).normal(size=19)
    f = dict(zip(ex.FEATURE_NAMES, ex.FEATURES @ o))
    assert f["e_x"] == o[0] - o[10] and f["e_y"] == o[1] - o[11] and f["e_R"] == o[4] - o[12]
    assert f["e_x_dot"] == o[5] - o[13] and f["e_R_dot"] == o[9] - o[15]
    assert [f[k] for k in ("alpha", "beta", "alpha_dot", "beta_dot")] == [o[2], o[3], o[7],
                                                                          o[8]]
    assert [f[k] for k in ("x_w_ddot_ref", "y_w_ddot_ref", "R_ddot_ref", "R")] == \
        [o[16], o[17], o[18], o[4]]


def test_without_the_extra_the_example_says_what_to_install(tmp_path, monkeypatch, capsys):
    ex = _example()
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(SystemExit) as e:
        ex.main(["--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "pip install 'cranectl[rl]'" in err
    assert "stable_baselines3" in err and not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [["--timesteps", "0"], ["--campaign", "-1"],
                                  ["--page", "x.md"], ["--campaign", "1", "--page", "x.txt"]])
def test_bad_arguments_are_refused(tmp_path, argv):
    ex = _example()
    with pytest.raises(SystemExit) as e:
        ex.main(["--out", str(tmp_path / "o"), *argv])
    assert e.value.code == 2 and not (tmp_path / "o").exists()
    with pytest.raises(SystemExit) as e:
        ex.main(["--out", str(tmp_path)])  # exists
    assert e.value.code == 2


def _pd_mlp(ex):
    """A PD on the features as a one-layer network (identity): a saved policy to run."""
    from cranectl.interop.policy import MLPPolicy

    W = np.zeros((3, len(ex.FEATURE_NAMES)))
    W[0, 0] = W[1, 1] = W[2, 2] = -300.0 / 40
    W[0, 3] = W[1, 4] = W[2, 5] = -60.0 / 40
    return MLPPolicy([(W, np.array([0.0, 0.0, -12.0 / 40]))], 40.0, transform=ex.FEATURES,
                     activation="identity", ts=0.01)


def test_a_saved_policy_runs_in_the_campaign_and_on_the_page(tmp_path, monkeypatch):
    ex = _example()
    monkeypatch.chdir(tmp_path)
    path = _pd_mlp(ex).save(tmp_path / "pd.npz")
    label, summary = ex.campaign(path, 2, tmp_path / "c", workers=1,
                                 controllers=("chapter-tuned", "pd"), time_scale=0.25,
                                 manoeuvres=("hoist",))
    assert label == "policy:pd.npz"  # relative to the working directory
    assert "| policy:pd.npz | policy, model-free | 2 |" in summary
    assert "| chapter-tuned | config, model-free | 2 |" in summary
    from cranectl.campaigns.engine import results

    rows = results(tmp_path / "c")
    assert {r["controller"] for r in rows} == {"chapter-tuned", "pd", label}
    info = dict(machine="m", when="today", sb3="2", torch="2", threads=1, timesteps=10,
                n_envs=8, seed=0, train_s=1.0, ppo={"gamma": 0.99}, log_std_init=-1.0,
                held_out=[("learned policy (PPO)", [-1.0, -2.0]), ("chapter-tuned", [-0.5])])
    page = ex.write_page(tmp_path / "page.md", info, summary, rows, label, "chapter-tuned",
                         "python examples/learn_rl.py ...")
    text = page.read_text()
    assert "| learned policy (PPO) | -1.50 | -2.00 | -1.00 |" in text
    assert "| policy:pd.npz | policy, model-free | 2 |" in text  # the campaign's table
    paired = text[text.index("### Paired differences"):]
    assert "| policy:pd.npz | ise [m^2 s] | 2 |" in paired and "| pd |" not in paired
    from cranectl.campaigns.stats import quantiles

    ise = quantiles([r["ise"] for r in rows if r["controller"] == label], (50,))[0]
    ref = quantiles([r["ise"] for r in rows if r["controller"] == "chapter-tuned"], (50,))[0]
    assert f"median ise {ise:.4g} m^2 s against {ref:.4g}" in text
    assert f"| {label} | policy, model-free | 2 | {ise:.4g} / " in text  # as the table
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c", "page.md", "pd.npz"]
    # the page again from the run's files: the same but the line that says so
    (tmp_path / "run").mkdir()
    (tmp_path / "c").rename(tmp_path / "run" / "campaign")
    import json

    (tmp_path / "run" / "training.json").write_text(json.dumps(
        {**info, "command": "python examples/learn_rl.py ..."}))
    assert ex.main(["--from-run", "run", "--page", "again.md"]) == 0
    again = (tmp_path / "again.md").read_text().splitlines()
    first = text.splitlines()
    diff = [(x, y) for x, y in zip(first, again) if x != y]
    assert len(first) == len(again) and len(diff) == 1 and "--from-run run" in diff[0][1]
    with pytest.raises(SystemExit) as e:
        ex.main(["--from-run", "pd.npz", "--page", "x.md"])
    assert e.value.code == 2 and not (tmp_path / "x.md").exists()


def test_the_verdict_counts_the_samples_the_policy_wins():
    ex = _example()
    rows = [dict(controller=c, manoeuvre="hoist", sample=i, ise=v, residual_swing=1.0,
                 final_error=0.1, diverged=float(c == "p" and i == 2))
            for c, vals in (("p", (1.0, 5.0, 2.0)), ("ref", (2.0, 4.0, 3.0)))
            for i, v in enumerate(vals)]
    (line,) = ex.verdict(rows, "p", "ref", ["hoist"])
    assert "median ise 2 m^2 s against 3 (0.667 x)" in line
    assert "lower ISE than ref in 2 of 3 samples; diverged in 1 of 3" in line
    assert math.isnan(ex.medians(rows, "p", "circle", "ise"))


# ---------------------------------------------------------------------- with the extra


def test_the_exported_policy_is_the_trained_one(tmp_path):
    _sb3()
    ex = _example()
    info = ex.train(2 * 256 * ex.N_ENVS, 0, tmp_path, log=lambda s: None)
    assert info["timesteps"] >= 2 * 256 * ex.N_ENVS
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from cranectl.interop.policy import MLPPolicy

    model = PPO.load(tmp_path / "ppo_model.zip", device="cpu")
    vn = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"),
                           DummyVecEnv([lambda: ex.make_env(0)]))
    vn.training = False
    pol = MLPPolicy.load(tmp_path / "ppo_policy.npz")
    env = ex.make_env(5).unwrapped
    rng = np.random.default_rng(1)
    obs = np.array([env.reset(seed=int(s))[0] for s in range(6)])
    obs[:, [0, 1, 2, 3]] += rng.normal(0, 0.05, (6, 4))
    want, _ = model.predict(vn.normalize_obs(obs @ ex.FEATURES.T), deterministic=True)
    np.testing.assert_allclose(pol(obs), want * env.u_max, rtol=1e-5, atol=1e-4)


@pytest.mark.slow
def test_the_example_trains_compares_and_writes_its_page(tmp_path, capsys, monkeypatch):
    _sb3()
    ex = _example()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(ex, "CAMPAIGN_CONTROLLERS", ("chapter-tuned", "pd"))
    monkeypatch.setattr(ex, "HELD_OUT", range(10_000, 10_001))
    assert ex.main(["--out", "o", "--timesteps", "2048", "--campaign", "1", "--time-scale",
                    "0.25", "--page", "page.md"]) == 0
    out = capsys.readouterr().out
    assert "| learned policy (PPO) |" in out and "policy:o/ppo_policy.npz" in out
    text = (tmp_path / "page.md").read_text()
    assert "A learned policy (PPO)" in text and "| policy:o/ppo_policy.npz |" in text
    assert (tmp_path / "o" / "training.json").exists()


def test_an_earlier_runs_policy_is_evaluated_again_without_torch(tmp_path, monkeypatch):
    """--policy DIR: no training (stable-baselines3 made unimportable), the held-out
    episodes run again with the saved policy, and the page says it was evaluated again."""
    import json

    ex = _example()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    run = tmp_path / "run"
    run.mkdir()
    _pd_mlp(ex).save(run / "ppo_policy.npz")
    info = dict(machine="m", when="then", sb3="2", torch="2", threads=1, timesteps=10,
                n_envs=8, seed=0, train_s=1.0, ppo={"gamma": 0.99}, log_std_init=-1.0,
                command="python examples/learn_rl.py --out run")
    (run / "training.json").write_text(json.dumps(info))
    monkeypatch.setattr(ex, "HELD_OUT", range(3000, 3002))
    assert ex.main(["--out", "again", "--policy", "run"]) == 0
    got = json.loads((tmp_path / "again" / "training.json").read_text())
    assert got["trained_in"] == "run" and got["timesteps"] == 10
    names = [n for n, _ in got["held_out"]]
    assert "chapter-tuned" in " ".join(names) and len(got["held_out"][0][1]) == 2
    assert (tmp_path / "again" / "ppo_policy.npz").read_bytes() == \
        (run / "ppo_policy.npz").read_bytes()
    with pytest.raises(SystemExit) as e:
        ex.main(["--out", "again2", "--policy", "nowhere"])
    assert e.value.code == 2 and not (tmp_path / "again2").exists()
