"""Does a config fit its crane (check_fit), and carrying a config onto another crane
(adapt_config, cranectl config adapt/check)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from cranectl.cli import config_source as source_of
from cranectl.cli import main
from cranectl.control.config import CONFIG_DIR, load_config, packaged_config
from cranectl.control.fit import adapt_config, check_fit, errors, moved_masses
from cranectl.plant import PRESETS

CONFIGS = sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))


@pytest.mark.parametrize("name", CONFIGS)
def test_a_packaged_config_fits_the_crane_it_was_made_for(name):
    assert check_fit(packaged_config(name), source_of(name)) == []


@pytest.mark.parametrize("name", CONFIGS)
@pytest.mark.parametrize("crane", list(PRESETS))
def test_a_packaged_config_on_another_crane_is_refused_or_warned_about(name, crane):
    if source_of(name).name == crane:
        return
    found = check_fit(packaged_config(name), PRESETS[crane])
    assert found
    assert all(m.level in ("error", "warning") and "\n" not in str(m) for m in found)


def test_force_limits_beyond_the_drive_are_refused_and_name_the_axis():
    cfg = packaged_config("chapter-tuned")
    lim = replace(cfg.limits, u_max=(40.0, 40.0, 45.0))
    errs = errors(check_fit(replace(cfg, limits=lim), PRESETS["chapter"]))
    assert [str(e) for e in errs] == [
        "limits.u_max[2] = 45 N is beyond the crane's R drive limit 40 N"]


def test_a_hoist_that_cannot_hold_the_payload_is_refused():
    cfg = packaged_config("chapter-tuned")
    heavy = replace(PRESETS["chapter"], M_c=5.0)  # 49 N > the 40 N drive
    assert any("cannot hold the payload's weight" in str(e) for e in errors(check_fit(cfg, heavy)))
    assert not any("cannot hold" in str(m) for m in check_fit(cfg, PRESETS["chapter"]))


def test_a_compensator_range_off_the_travel_is_refused():
    cfg = packaged_config("chapter-tuned")
    moved = replace(PRESETS["chapter"], limits=replace(PRESETS["chapter"].limits, R=(2.0, 3.0)))
    errs = [str(e) for e in errors(check_fit(cfg, moved))]
    assert any(e.startswith("compensator.R: input R's range") for e in errs)


def test_a_sample_time_too_slow_for_the_swing_is_refused_and_a_slowish_one_warned():
    cfg = packaged_config("chapter-tuned")
    crane = PRESETS["chapter"]  # shortest line 0.05 m: a 0.45 s swing period
    assert any("ts = 0.2 s" in str(e) for e in errors(check_fit(cfg, crane, ts=0.2)))
    slow = check_fit(cfg, crane, ts=0.05)
    assert not errors(slow) and any("ts = 0.05 s" in str(m) for m in slow)


def test_a_prior_far_from_the_payloads_weight_is_warned_about():
    cfg = packaged_config("chapter-tuned")
    w = cfg.compensator.R.w_init
    bad = replace(cfg, compensator=replace(cfg.compensator,
                                           R=replace(cfg.compensator.R, w_init=3 * w)))
    assert any("w_init" in str(m) for m in check_fit(bad, PRESETS["chapter"]))


@pytest.mark.parametrize("name", CONFIGS)
@pytest.mark.parametrize("target", list(PRESETS))
def test_adapting_makes_a_config_that_fits_and_adapting_back_restores_it(name, target):
    cfg, source = packaged_config(name), source_of(name)
    new = adapt_config(cfg, source, PRESETS[target])
    assert not errors(check_fit(new, PRESETS[target]))
    back = adapt_config(new, PRESETS[target], source)
    assert back.position.kp == pytest.approx(cfg.position.kp, rel=1e-9)
    clamped = [d == pytest.approx(r * k / 20) for d, k, r in zip(
        new.position.kd, cfg.position.kd,
        (t / s for t, s in zip(moved_masses(PRESETS[target]), moved_masses(source))))]
    for k in range(3):
        if not clamped[k]:  # the damping floor was not needed: there and back is exact
            assert back.position.kd[k] == pytest.approx(cfg.position.kd[k], rel=1e-9)
    # the adaptation times lengthened with the slower swing, one way, kept the other way
    period = lambda p: math.sqrt(sum(p.limits.R) / p.g)  # noqa: E731
    T = period(PRESETS[target]) / period(source)
    assert back.adaptive_ff.tau == pytest.approx(
        tuple(t * max(T, 1 / T) for t in cfg.adaptive_ff.tau), rel=1e-9)
    assert back.limits.u_min == pytest.approx(cfg.limits.u_min, rel=1e-9)
    for a in ("x", "y", "R"):
        n, m = getattr(back.compensator, a), getattr(cfg.compensator, a)
        assert n.lo == pytest.approx(m.lo, rel=1e-9, abs=1e-12)
        assert n.hi == pytest.approx(m.hi, rel=1e-9, abs=1e-12)
        assert n.k_w == pytest.approx(m.k_w, rel=1e-9)
        assert n.w_init == pytest.approx(m.w_init, rel=1e-9)


def test_adapting_keeps_the_bandwidth_the_damping_and_the_share_of_the_drive():
    cfg, a, b = packaged_config("chapter-tuned"), PRESETS["chapter"], PRESETS["industrial"]
    new = adapt_config(cfg, a, b)
    zeta = lambda kp, kd, fv, m: (kd + fv) / (2 * math.sqrt(kp * m))  # noqa: E731
    for k, (ma, mb) in enumerate(zip(moved_masses(a), moved_masses(b))):
        assert math.sqrt(new.position.kp[k] / mb) == pytest.approx(
            math.sqrt(cfg.position.kp[k] / ma))
        # the damping ratio with the drive's own viscous friction, the same on both cranes
        assert zeta(new.position.kp[k], new.position.kd[k], b.friction.viscous[k], mb) == \
            pytest.approx(zeta(cfg.position.kp[k], cfg.position.kd[k], a.friction.viscous[k],
                               ma))
        assert new.limits.u_max[k] / b.limits.u_max[k] == pytest.approx(
            cfg.limits.u_max[k] / a.limits.u_max[k])
    assert new.compensator.R.w_init == pytest.approx(
        cfg.compensator.R.w_init * b.M_c / a.M_c)
    # the feed-forward's adaptation times keep their share of a slower swing's period
    period = lambda p: 2 * math.pi * math.sqrt(sum(p.limits.R) / 2 / p.g)  # noqa: E731
    assert period(b) > period(a)
    assert [t / period(b) for t in new.adaptive_ff.tau] == pytest.approx(
        [t / period(a) for t in cfg.adaptive_ff.tau])
    # and as they are on a crane with a faster swing
    down = adapt_config(packaged_config("industrial-tuned-aff"), b, PRESETS["workshop"])
    assert period(PRESETS["workshop"]) < period(b)
    assert down.adaptive_ff.tau == packaged_config("industrial-tuned-aff").adaptive_ff.tau
    assert (new.limits.x, new.limits.R, new.limits.v_max) == (b.limits.x, b.limits.R,
                                                              b.limits.v_max)


def test_simulate_refuses_a_config_that_does_not_fit_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", "--config", "industrial-tuned", "--plant", "chapter", "--out",
                 str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "limits.u_max[2] = 250000 N" in err
    assert "config adapt" in err and not out.exists()


def test_run_refuses_a_config_that_does_not_fit(tmp_path, capsys):
    out = tmp_path / "rt"
    assert main(["run", "--config", "chapter-tuned", "--plant", "inteco", "--out", str(out),
                 "--quiet"]) == 2
    assert "limits.u_max[0] = 40 N is beyond" in capsys.readouterr().err
    assert not out.exists()


def test_simulate_warns_about_a_suspicious_config_and_runs(tmp_path, capsys):
    cfg = packaged_config("chapter-tuned")
    path = tmp_path / "c.toml"
    replace(cfg, limits=replace(cfg.limits, v_max=(0.25, 0.3, 0.3))).save(path)
    assert main(["simulate", "--config", str(path), "--duration", "1", "--out",
                 str(tmp_path / "o"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "limits.v_max" in err


def test_config_adapt_writes_a_config_that_runs_and_never_overwrites(tmp_path, capsys):
    out = tmp_path / "a.toml"
    out.write_text("mine")
    args = ["config", "adapt", "industrial-tuned", "--plant", "chapter", "--out", str(out)]
    assert main(args) == 2 and out.read_text() == "mine"
    assert main([*args, "--overwrite"]) == 0
    assert load_config(out).name == "tuned-industrial-on-chapter"
    assert main(["config", "check", str(out), "--plant", "chapter"]) == 0
    assert "fits" in capsys.readouterr().out
    assert main(["simulate", "--config", str(out), "--trajectory", "p2p", "--duration", "3",
                 "--out", str(tmp_path / "s"), "--quiet"]) == 0


def test_config_adapt_of_a_file_needs_its_crane(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    packaged_config("chapter-tuned").save(path)
    assert main(["config", "adapt", str(path), "--plant", "industrial", "--out",
                 str(tmp_path / "x.toml")]) == 2
    assert "--from" in capsys.readouterr().err and not (tmp_path / "x.toml").exists()
    assert main(["config", "adapt", str(path), "--plant", "industrial", "--from", "chapter",
                 "--out", str(tmp_path / "x.toml"), "--keep-gains"]) == 0


def test_config_check_exits_1_on_errors(capsys):
    assert main(["config", "check", "industrial-tuned", "--plant", "chapter"]) == 1
    assert "refused by simulate and run" in capsys.readouterr().out


@pytest.mark.parametrize("cmd", [["tune", "--base", "industrial-tuned"],
                                 ["campaign", "--controllers", "pd,industrial-tuned"]])
def test_tune_and_campaign_refuse_a_config_for_another_crane(tmp_path, capsys, cmd):
    out = tmp_path / "out"
    assert main([*cmd, "--plant", "chapter", "--out", str(out), "--quiet"]) == 2
    assert "does not fit crane 'chapter'" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("cmd", ["check", "adapt"])
@pytest.mark.parametrize("ts", ["0", "-0.01", "nan"])
def test_config_commands_refuse_a_bad_sample_time(tmp_path, capsys, cmd, ts):
    out = tmp_path / "a.toml"
    args = ["config", cmd, "chapter-tuned", "--plant", "chapter", "--ts", ts]
    assert main(args + (["--out", str(out)] if cmd == "adapt" else [])) == 2
    err = capsys.readouterr().err
    assert "--ts" in err and err.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize("argv, word", [
    (["config", "check", "chapter-tunde", "--plant", "chapter"], "did you mean 'chapter-tuned'"),
    (["config", "adapt", "chapter-tuned", "--plant", "moon"], "'moon'"),
    (["config", "adapt", "chapter-tuned", "--from", "moon"], "--from"),
    (["config", "adapt", "chapter-tuned", "--out", "/proc/nope/a.toml"], "/proc/nope/a.toml"),
])
def test_config_commands_name_a_bad_value_in_one_line(capsys, argv, word):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert word in err and err.count("\n") == 1


def test_the_feedforward_prior_moves_with_the_crane_and_a_far_one_is_warned_about():
    cfg, a, b = packaged_config("chapter-drive"), PRESETS["chapter"], PRESETS["industrial"]
    assert cfg.adaptive_ff.m0 == pytest.approx(moved_masses(a))  # set at the chapter's
    new = adapt_config(cfg, a, b)
    assert new.adaptive_ff.m0 == pytest.approx(moved_masses(b))  # carried: the target's
    assert new.adaptive_ff.fv0 == pytest.approx(tuple(b.friction.viscous))
    assert new.adaptive_ff.fc0 == pytest.approx(tuple(b.friction.coulomb))
    back = adapt_config(new, b, a)
    assert back.adaptive_ff.m0 == pytest.approx(cfg.adaptive_ff.m0)
    assert not any("adaptive_ff.m0" in str(m) for m in check_fit(new, b))
    msgs = [str(m) for m in check_fit(cfg, b)]  # the chapter's prior on the industrial crane
    assert any("adaptive_ff.m0[0] = 8.6 kg" in m for m in msgs), msgs


def test_config_adapt_and_check_warn_about_margins_the_target_crane_does_not_keep(tmp_path,
                                                                                 capsys):
    out = tmp_path / "a.toml"
    assert main(["config", "adapt", "chapter-tuned", "--plant", "workshop", "--out",
                 str(out), "--keep-gains"]) == 0
    cap = capsys.readouterr()
    assert "margins under industrial: missed" in cap.out and out.exists()
    assert "lowered" not in cap.err and "reading the adapted loops" not in cap.err
    assert "industrial conditions" in cap.err and f"--base {out}" in cap.err
    assert main(["config", "check", str(out), "--plant", "workshop"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(x.startswith("warning: margins under the industrial") for x in lines)
    assert "0 errors" in lines[-1]
    # the config made for the industrial crane keeps them there
    assert main(["config", "check", "industrial-drive", "--plant", "industrial"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("fits")


def test_config_commands_refuse_unknown_conditions_in_one_line(tmp_path, capsys):
    for cmd in (["config", "check", "chapter-drive", "--plant", "chapter"],
                ["config", "adapt", "chapter-drive", "--plant", "workshop", "--out",
                 str(tmp_path / "a.toml")]):
        assert main([*cmd, "--conditions", "windy"]) == 2
        err = capsys.readouterr().err
        assert "windy" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a.toml").exists()


def test_config_adapt_lowers_the_gains_of_a_loop_unstable_on_the_crane(tmp_path, capsys):
    from cranectl.margins import stabilise

    out, kept = tmp_path / "a.toml", tmp_path / "k.toml"
    args = ["config", "adapt", "industrial-tuned", "--plant", "workshop"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "cranectl: lowered y_w: unstable under the industrial conditions" in err
    assert "reading the adapted loops" not in err  # --quiet
    assert "# lowered where unstable (cranectl.margins.stabilise): y_w" in out.read_text()
    assert main([*args, "--out", str(kept), "--keep-gains"]) == 0
    rule = adapt_config(packaged_config("industrial-tuned"), PRESETS["industrial"],
                        PRESETS["workshop"])
    assert load_config(kept).position == rule.position  # the rule's gains, as they are
    assert load_config(out).position == stabilise(rule, PRESETS["workshop"], 0.01,
                                                  "industrial")[0].position
