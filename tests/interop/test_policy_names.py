"""A policy by name (``policy:FILE.npz``, ``policy:MODULE:FACTORY``,
``policy:FILE.py:FACTORY``) in the campaign and in ``simulate`` / ``run``, and the numpy
network it loads; none of it needs a deep-learning library or Gymnasium."""

import math
import textwrap

import numpy as np
import pytest

from cranectl.cli import main
from cranectl.interop.policy import (N_OBS, MLPPolicy, PolicyController, load_policy,
                                     policy_controller)
from cranectl.plant import CraneModel
from cranectl.reference import TRAJECTORIES
from cranectl.sim import SimResult, simulate

#: A PD with the hold force on the line, written on the observation: a policy module.
PD_MODULE = textwrap.dedent("""
    import numpy as np

    CALLS = []

    def make():
        CALLS.append(1)
        def policy(obs):
            o = np.asarray(obs, dtype=float)
            e = o[[0, 1, 4]] - o[10:13]
            v = o[[5, 6, 9]] - o[13:16]
            return -np.array([300.0, 300.0, 300.0]) * e - 60.0 * v + [0.0, 0.0, -12.0]
        return policy

    not_callable = 3

    def broken():
        raise RuntimeError("no weights here")

    def short():
        return lambda obs: np.zeros(2)
""")


@pytest.fixture
def pd_file(tmp_path):
    f = tmp_path / "pd_policy.py"
    f.write_text(PD_MODULE)
    return f


def _mlp(rng, ts=0.01, hidden=(8, 6), activation="tanh", nf=5):
    T = rng.normal(size=(nf, N_OBS))
    sizes = (nf, *hidden, 3)
    layers = [(rng.normal(size=(b, a)), rng.normal(size=b)) for a, b in zip(sizes, sizes[1:])]
    return MLPPolicy(layers, [40.0, 30.0, 20.0], transform=T, obs_mean=rng.normal(size=nf),
                     obs_std=rng.uniform(0.5, 2.0, nf), obs_clip=1.5, activation=activation,
                     ts=ts)


def test_the_mlp_policy_is_its_formula_and_survives_its_file(tmp_path):
    rng = np.random.default_rng(3)
    for act, f in (("tanh", np.tanh), ("relu", lambda z: np.maximum(z, 0))):
        pol = _mlp(rng, activation=act)
        O = rng.normal(size=(7, N_OBS)) * 3
        A = pol(O)
        for o, a in zip(O, A):  # the formula, one observation at a time
            z = np.clip((pol.transform @ o - pol.obs_mean) / pol.obs_std, -1.5, 1.5)
            for W, b in pol.layers[:-1]:
                z = f(W @ z + b)
            W, b = pol.layers[-1]
            np.testing.assert_allclose(a, np.clip(W @ z + b, -1, 1) * [40, 30, 20],
                                       rtol=1e-12, atol=1e-12)
        assert np.all(np.abs(A) <= [40, 30, 20]) and np.any(np.abs(A) == [40, 30, 20])
        path = pol.save(tmp_path / f"{act}.npz")
        back = load_policy(f"policy:{path}")
        np.testing.assert_array_equal(back(O), A)
        assert back.ts == 0.01 and back.activation == act
    assert MLPPolicy.load(_mlp(rng, ts=None).save(tmp_path / "any.npz")).ts is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["any.npz", "relu.npz", "tanh.npz"]


def test_bad_mlp_policies_and_files_are_refused(tmp_path):
    rng = np.random.default_rng(0)
    good = _mlp(rng)
    with pytest.raises(ValueError, match="3 actions"):
        MLPPolicy(good.layers[:-1], 1.0, transform=good.transform)
    with pytest.raises(ValueError, match="do not take 19"):
        MLPPolicy(good.layers, 1.0)  # the layers take 5 features, not the 19 inputs
    with pytest.raises(ValueError, match="'sigmoid'"):
        MLPPolicy(good.layers, 1.0, transform=good.transform, activation="sigmoid")
    with pytest.raises(ValueError, match="finite"):
        MLPPolicy(good.layers, 1.0, transform=good.transform, obs_std=np.zeros(5))
    with pytest.raises(ValueError, match="as .npz"):
        good.save(tmp_path / "p.pt")
    junk = tmp_path / "junk.npz"
    np.savez(junk, a=np.zeros(3))
    with pytest.raises(ValueError, match="junk.npz' is not a cranectl MLP policy file"):
        load_policy(f"policy:{junk}")


def test_policies_by_module_and_by_file(tmp_path, pd_file, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    o = np.zeros(N_OBS)
    o[4] = o[12] = 0.6
    o[0] = 0.1
    want = [-30.0, 0.0, -12.0]
    np.testing.assert_allclose(load_policy("policy:pd_policy:make")(o), want)
    np.testing.assert_allclose(load_policy(f"policy:{pd_file}:make")(o), want)
    ctrl = policy_controller(f"policy:{pd_file}:make", ts=0.02, R=0.6, u_max=(1, 1, 1))
    assert isinstance(ctrl, PolicyController) and ctrl.ts == 0.02
    assert ctrl.name == f"policy:{pd_file}:make"


@pytest.mark.parametrize("spec, needle", [
    ("policy:{d}/none.npz", "no file '{d}/none.npz'"),
    ("policy:{d}/none.py:make", "no file '{d}/none.py'"),
    ("policy:no_such_module_xyz:make", "cannot import module 'no_such_module_xyz'"),
    ("policy:{f}:nothing", "has no callable 'nothing'"),
    ("policy:{f}:not_callable", "has no callable 'not_callable'"),
    ("policy:{f}:broken", "broken() failed: RuntimeError: no weights here"),
    ("policy:{f}", "give policy:FILE.npz, policy:MODULE:FACTORY or policy:FILE.py:FACTORY"),
    ("policy:{f}:", "give policy:FILE.npz"),
])
def test_bad_policy_names_are_one_line_errors(tmp_path, pd_file, spec, needle):
    spec = spec.format(d=tmp_path, f=pd_file)
    with pytest.raises(ValueError) as e:
        load_policy(spec)
    msg = str(e.value)
    assert needle.format(d=tmp_path, f=pd_file) in msg and "\n" not in msg
    assert spec in msg


def test_a_policy_is_tried_before_a_run(tmp_path, pd_file):
    with pytest.raises(ValueError, match="fails on a crane at rest: ValueError: policy .* "
                                         "returned array"):
        policy_controller(f"policy:{pd_file}:short")
    path = _mlp(np.random.default_rng(1), ts=0.01).save(tmp_path / "p.npz")
    with pytest.raises(ValueError, match="made for a sample time of 0.01 s; the run's is "
                                         "0.005 s"):
        policy_controller(f"policy:{path}", ts=0.005)


def test_simulate_runs_a_policy_by_name_as_python_does(tmp_path, pd_file, capsys):
    spec = f"policy:{pd_file}:make"
    out = tmp_path / "sim"
    assert main(["simulate", "--controller", spec, "--trajectory", "p2p", "--duration", "4",
                 "--conditions", "ideal", "--out", str(out), "--quiet"]) == 0
    got = SimResult.load(out / "run.npz")
    from importlib.util import module_from_spec, spec_from_file_location

    sp = spec_from_file_location("pd_direct", pd_file)
    mod = module_from_spec(sp)
    sp.loader.exec_module(mod)
    want = simulate(CraneModel("chapter"), PolicyController(mod.make(), ts=0.01),
                    TRAJECTORIES["p2p"](0.6), 4.0)
    np.testing.assert_array_equal(got.states, want.states)
    assert got.meta["controller"] == spec


@pytest.mark.parametrize("cmd", [["simulate", "--duration", "1"],
                                 ["run", "--rig", "sim", "--duration", "0.2"]])
def test_a_bad_policy_name_ends_the_command_in_one_line(tmp_path, pd_file, capsys, cmd):
    out = tmp_path / "o"
    rc = main([*cmd, "--controller", f"policy:{pd_file}:broken", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "broken() failed: RuntimeError: no weights here" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_run_takes_a_policy_by_name(tmp_path, pd_file, capsys):
    out = tmp_path / "rt"
    spec = f"policy:{pd_file}:make"
    rc = main(["run", "--rig", "sim", "--controller", spec, "--trajectory", "p2p",
               "--duration", "0.3", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    res = SimResult.load(out / "run.npz")
    assert res.meta["controller"] == spec and len(res.time) > 10
    assert np.all(np.isfinite(res.states))


def test_a_campaign_runs_a_policy_beside_registry_controllers(tmp_path, pd_file):
    from cranectl.campaigns.engine import CampaignConfig, results, run_campaign

    spec = f"policy:{pd_file}:make"
    cfg = CampaignConfig(controllers=("pd", spec), reference="pd", samples=1,
                         manoeuvres=("hoist",), time_scale=0.25)
    assert cfg.is_policy(spec) and not cfg.model_based(spec) and not cfg.is_policy("pd")
    info = run_campaign(cfg, tmp_path / "c", workers=1, progress=False, plots=False,
                        fmt="csv")
    assert info["complete"]
    rows = {r["controller"]: r for r in results(tmp_path / "c")}
    assert set(rows) == {"pd", spec}
    assert rows[spec]["status"] == "ok" and math.isfinite(rows[spec]["ise"])
    assert rows[spec]["ise"] != rows["pd"]["ise"]
    summary = (tmp_path / "c" / "summary.md").read_text()
    assert f"| {spec} | policy, model-free | 1 |" in summary
    with pytest.raises(ValueError, match="unknown controller 'policyx'"):
        CampaignConfig(controllers=("pd", "policyx"), reference="pd")


def test_the_campaign_command_refuses_a_bad_policy_in_one_line(tmp_path, pd_file, capsys):
    out = tmp_path / "c"
    rc = main(["campaign", "--out", str(out), "--quiet", "--controllers",
               f"pd,policy:{pd_file}:short"])
    err = capsys.readouterr().err
    assert rc == 2 and "--controllers: policy" in err and "returned array" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
