"""The baselines written as configs (kind lqr+i, smc, pid+ff and the shapers): a config
built on a crane is the registry's entry on that crane, run for run; bad keys and
sections are refused in one line naming them; check and adapt take them by the stated
rule."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from cranectl.cli import main
from cranectl.control import registry
from cranectl.control.builder import controller_for
from cranectl.control.config import (ConfigError, ControllerConfig, LimitsConfig, LQRConfig,
                                     build_controller,
                                     dumps, load_config, loads)
from cranectl.control.fit import adapt_config, check_fit, errors
from cranectl.plant import PRESETS, CraneModel
from cranectl.reference import PointToPoint
from cranectl.sim import simulate
from cranectl.sim.batch import RunSpec, build_run
from cranectl.sim.result import SimResult

WORKSHOP = PRESETS["workshop"]
MOVE = PointToPoint(start=(-3.0, -2.0, 5.0), goal=(3.0, 2.0, 4.0), duration=8.0, t0=1.0)


def _run(ctrl, params=WORKSHOP):
    return simulate(CraneModel(params), ctrl, MOVE, 12.0, h=2e-3)


@pytest.mark.parametrize("name", registry.CONFIG_BASELINES)
def test_a_config_built_baseline_is_the_registrys_on_the_same_crane(name, tmp_path):
    path = tmp_path / f"my-{name}.toml"
    registry.baseline_config(name, WORKSHOP).save(path)
    cfg = load_config(path)
    assert cfg.kind == name
    model = CraneModel(WORKSHOP)
    a = _run(registry.build(name, ts=0.01, u_max=WORKSHOP.limits.u_max, model=model, R_d=5.0))
    b = _run(controller_for(cfg, WORKSHOP, 0.01, R_d=5.0))  # the one builder
    assert a.ok and b.ok
    assert np.array_equal(a.states, b.states) and np.array_equal(a.inputs, b.inputs)


def test_a_config_with_other_weights_is_another_controller():
    cfg = registry.baseline_config("lqr+i", WORKSHOP)
    soft = replace(cfg, lqr=replace(cfg.lqr, force=tuple(4 * f for f in cfg.lqr.force)))
    a = _run(controller_for(cfg, WORKSHOP, R_d=5.0))
    b = _run(controller_for(soft, WORKSHOP, R_d=5.0))
    assert not np.allclose(a.inputs, b.inputs)


def test_tolerances_left_out_are_brysons_rule_on_the_configs_limits():
    lim = LimitsConfig.of_crane(WORKSHOP, v_max=WORKSHOP.limits.v_max)
    cfg = loads(dumps(ControllerConfig(kind="lqr+i", limits=lim)))
    assert cfg.lqr == LQRConfig(**registry.lqi_tolerances(WORKSHOP))
    # one given, the others by the rule
    part = loads('kind = "lqr+i"\n[lqr]\nforce = [1.0, 2.0, 3.0]\n')
    assert part.lqr.force == (1.0, 2.0, 3.0)
    assert part.lqr.state == registry.LQI_TOLERANCES["state"]


def test_a_baseline_kind_is_built_only_on_a_crane():
    cfg = registry.baseline_config("smc", WORKSHOP)
    with pytest.raises(ConfigError, match="designed on the crane it runs on"):
        build_controller(cfg)


def test_a_batch_run_designs_a_baseline_config_on_its_crane():
    cfg = registry.baseline_config("pid+ff", WORKSHOP)
    _, ctrl, _ = build_run(RunSpec(controller=cfg, params=WORKSHOP, reference=MOVE, R_d=5.0))
    direct = registry.build("pid+ff", model=CraneModel(WORKSHOP), R_d=5.0)
    assert np.array_equal(_run(ctrl).states, _run(direct).states)


BAD = [
    ('kind = "lqr"\n', "kind must be one of"),
    ('kind = "lqr+i"\n[lqr]\nforce = [1.0, 2.0]\n', "lqr.force must be 3 numbers"),
    ('kind = "lqr+i"\n[lqr]\nstate = [0.01, 0.01, 0.02, 0.02, 0.01, 0.1, 0.1, 0.1, 0.1, -1]\n',
     r"lqr.state\[9\] must be > 0"),
    ('kind = "lqr+i"\n[lqr]\nQ = [1.0]\n', "[lqr] has an unknown key 'Q'"),
    ('kind = "smc"\n[smc]\nc9 = 1.0\n', "[smc] has an unknown key 'c9'"),
    ('kind = "smc"\n[smc]\nkappa = 0\n', "smc.kappa must be > 0"),
    ('kind = "smc"\n[smc]\na = 0\n', "smc.a must not be 0"),
    ('kind = "smc"\n[smc]\nphi = "wide"\n', "smc.phi must be a number"),
    ('kind = "ei+pid+ff"\n[shaper]\nV = 1.5\n', r"shaper.V must be in \[0, 1\)"),
    ('kind = "pid+ff"\n[position]\nkind = "pd"\n', 'needs position.kind = "pid"'),
    ('kind = "pid+ff"\n[position]\nkp = [1.0, -2.0, 3.0]\n', r"position.kp\[1\] must be >= 0"),
    ('kind = "smc"\n[compensator]\nseed = 1\n', "[compensator] has no meaning for kind = 'smc'"),
    ('kind = "lqr+i"\n[position]\nkp = 1.0\n', "[position] has no meaning for kind = 'lqr+i'"),
    ('kind = "pid+ff"\n[shaper]\nV = 0.1\n', "[shaper] has no meaning for kind = 'pid+ff'"),
]


@pytest.mark.parametrize("text,msg", BAD)
def test_bad_keys_are_refused_in_one_line_naming_them(text, msg):
    with pytest.raises(ConfigError) as e:
        loads(text)
    assert "\n" not in str(e.value)
    import re

    assert re.search(msg if "\\" in msg else re.escape(msg), str(e.value)), str(e.value)


def test_simulate_refuses_a_bad_baseline_config_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "smc"\n[smc]\nkapa = 4.0\n')
    out = tmp_path / "run"
    assert main(["simulate", "--plant", "workshop", "--config", str(bad), "--R-d", "5",
                 "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'kapa'" in err
    assert not out.exists()


def test_simulate_runs_a_baseline_config_as_the_registry_entry(tmp_path):
    path = tmp_path / "my-lqr.toml"
    registry.baseline_config("lqr+i", WORKSHOP).save(path)
    common = ["simulate", "--plant", "workshop", "--trajectory", "p2p", "--R-d", "5",
              "--duration", "6", "--quiet"]
    assert main(common + ["--config", str(path), "--out", str(tmp_path / "a")]) == 0
    assert main(common + ["--controller", "lqr+i", "--out", str(tmp_path / "b")]) == 0
    a, b = (json.loads((tmp_path / d / "summary.json").read_text()) for d in "ab")
    assert a["status"] == b["status"] == "ok"
    ra, rb = (SimResult.load(tmp_path / d / "run.npz") for d in "ab")
    assert np.array_equal(ra.states, rb.states) and np.array_equal(ra.inputs, rb.inputs)


@pytest.mark.parametrize("name", registry.CONFIG_BASELINES)
def test_a_baseline_config_fits_the_crane_it_was_written_for(name):
    cfg = registry.baseline_config(name, WORKSHOP)
    assert not errors(check_fit(cfg, WORKSHOP))
    assert not any("compensator" in str(m) for m in check_fit(cfg, WORKSHOP))


@pytest.mark.parametrize("name", registry.CONFIG_BASELINES)
def test_a_baseline_config_on_another_crane_is_refused_until_adapted(name):
    lab = registry.baseline_config(name, PRESETS["chapter"])
    assert errors(check_fit(lab, WORKSHOP))  # 40 N on the hoist cannot hold 2.5 t
    moved = adapt_config(lab, PRESETS["chapter"], WORKSHOP)
    assert not errors(check_fit(moved, WORKSHOP))
    assert moved.kind == name


def _close(a, b):
    return np.allclose(np.array(a, float), np.array(b, float), rtol=1e-9, atol=0)


@pytest.mark.parametrize("crane", ["workshop", "industrial", "inteco"])
def test_adapt_carries_lqr_and_pid_ff_to_the_targets_own_rule(crane):
    """Adapted from the lab crane, lqr+i has Bryson's weights on the target's limits and
    pid+ff the gains pid_ff_gains gives the target: the registry's entries there."""
    lab, target = PRESETS["chapter"], PRESETS[crane]
    lqr = adapt_config(registry.baseline_config("lqr+i", lab), lab, target)
    want = registry.lqi_tolerances(target)
    for n in ("state", "force", "integral"):
        assert _close(getattr(lqr.lqr, n), want[n]), n
    pid = adapt_config(registry.baseline_config("zvd+pid+ff", lab), lab, target)
    want = registry.baseline_config("zvd+pid+ff", target).position
    for n in ("kp", "kd", "ki"):
        assert _close(getattr(pid.position, n), getattr(want, n)), n


def test_adapt_keeps_a_hand_set_tolerance_in_its_ratio_to_brysons():
    lab, target = PRESETS["chapter"], WORKSHOP
    cfg = registry.baseline_config("lqr+i", lab)
    cfg = replace(cfg, lqr=replace(cfg.lqr, force=(20.0, 10.0, 10.0)))  # x2 on x_w
    moved = adapt_config(cfg, lab, target)
    want = registry.lqi_tolerances(target)["force"]
    assert _close(moved.lqr.force, (2 * want[0], want[1], want[2]))


def test_adapt_scales_the_smc_by_the_stated_rule():
    lab, target = PRESETS["chapter"], WORKSHOP
    g = registry.baseline_config("smc", lab).smc
    m = adapt_config(registry.baseline_config("smc", lab), lab, target).smc
    L = min((target.limits.x[1] - target.limits.x[0]) / (lab.limits.x[1] - lab.limits.x[0]),
            (target.limits.y[1] - target.limits.y[0]) / (lab.limits.y[1] - lab.limits.y[0]))
    mid = lambda p: np.sqrt(p.g / np.mean(p.limits.R))  # noqa: E731
    w = mid(target) / mid(lab)
    vR = target.limits.v_max[2] / lab.limits.v_max[2]
    for k in ("c1", "c2", "kappa", "c_R", "kappa_R", "margin"):
        assert getattr(m, k) == getattr(g, k), k
    assert _close([m.a, m.phi, m.eta, m.phi_R, m.eta_R],
                  [g.a / L, g.phi * w, g.eta * w ** 2, g.phi_R * vR, g.eta_R * vR])
    # onto its own crane nothing moves
    assert adapt_config(registry.baseline_config("smc", lab), lab, lab).smc == g


def test_config_adapt_and_check_from_the_command_line(tmp_path, capsys):
    src = tmp_path / "lab-lqr.toml"
    registry.baseline_config("lqr+i", PRESETS["chapter"]).save(src)
    assert main(["config", "check", str(src), "--plant", "workshop"]) == 1
    out = tmp_path / "workshop-lqr.toml"
    assert main(["config", "adapt", str(src), "--plant", "workshop", "--from", "chapter",
                 "--out", str(out)]) == 0
    moved = load_config(out)
    assert moved.kind == "lqr+i"
    assert _close(moved.lqr.force, registry.lqi_tolerances(WORKSHOP)["force"])
    capsys.readouterr()
    assert main(["config", "check", str(out), "--plant", "workshop"]) == 0


def test_a_campaign_runs_a_baseline_config_as_the_registry_entry(tmp_path):
    from cranectl.campaigns import CampaignConfig, results, run_campaign

    toml = dumps(registry.baseline_config("lqr+i", PRESETS["chapter"]))
    cfg = CampaignConfig(controllers=("lqr+i", "my-lqr"), reference="lqr+i",
                         configs=(("my-lqr", toml),), samples=1, seed=3,
                         manoeuvres=("p2p-stop",), time_scale=0.25)
    run_campaign(cfg, tmp_path / "c", workers=1, progress=False, plots=False)
    rows = results(tmp_path / "c")
    keep = ("ise", "residual_swing", "status")
    a = [{k: r[k] for k in keep} for r in rows if r["controller"] == "lqr+i"]
    b = [{k: r[k] for k in keep} for r in rows if r["controller"] == "my-lqr"]
    assert a and a == b
    assert "| my-lqr | model-based |" in (tmp_path / "c" / "summary.md").read_text()


def test_config_baseline_writes_the_registrys_entry_for_the_crane(tmp_path, capsys):
    out = tmp_path / "my-smc.toml"
    assert main(["config", "baseline", "smc", "--plant", "workshop", "--out", str(out)]) == 0
    assert load_config(out) == registry.baseline_config("smc", WORKSHOP)
    before = out.read_bytes()
    assert main(["config", "baseline", "lqr+i", "--plant", "workshop", "--out", str(out)]) == 2
    assert main(["config", "baseline", "lqri", "--plant", "workshop", "--out",
                 str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert "exists; pass --overwrite" in err and "did you mean 'lqr+i'" in err
    assert out.read_bytes() == before and not (tmp_path / "x.toml").exists()


@pytest.mark.parametrize("argv, msg", [
    (["margins"], "the margins are worked out for a composite config"),
    (["tune", "--generations", "1", "--popsize", "2"], "the tuner tunes a composite config"),
])
def test_commands_for_composite_configs_refuse_a_baseline_in_one_line(tmp_path, capsys, argv,
                                                                     msg):
    path = tmp_path / "my-lqr.toml"
    registry.baseline_config("lqr+i", WORKSHOP).save(path)
    opt = "--base" if argv[0] == "tune" else "--config"
    out = ["--out", str(tmp_path / "t")] if argv[0] == "tune" else []
    assert main(argv + ["--plant", "workshop", opt, str(path), "--R-d" if argv[0] == "margins"
                        else "--hold", "5" if argv[0] == "margins" else "6"] + out) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1
    assert not (tmp_path / "t").exists()
