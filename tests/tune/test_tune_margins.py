"""The tuner's margins term: a candidate whose small-signal loop misses the stability
margins pays for each miss, one that meets them pays nothing, and the margins are read
as the drive will see them (the training conditions' delay is what the delay margin must
cover)."""

import math
from dataclasses import replace
from pathlib import Path

import pytest

from cranectl.control.config import load_config
from cranectl.margins import margins
from cranectl.plant import preset
from cranectl.sim.conditions import Conditions, Drive, Sensing
from cranectl.tune import Manoeuvre, Param, Scenario, Space, TuneSpec
from cranectl.tune.tuner import CostWeights, _candidate_cost, margin_penalty, margin_setup
from tests.tune.test_tuner import _spec

CONFIGS = Path(__file__).resolve().parents[2] / "src" / "cranectl" / "configs"


def _stiff():
    """chapter-drive with the stiff gains of the chapter's first exact-state tuning (K_p
    16.8 / 19.6 / 3.0 kN/m): margins negative on x and y behind estimated rates."""
    cfg = load_config(CONFIGS / "chapter-drive.toml")
    return replace(cfg, position=replace(cfg.position, kp=(16783.0, 19580.0, 3014.0),
                                         kd=(422.0, 16.8, 43.6)))


def _drive_spec(conditions="noisy-delay", **weights):
    p = preset("chapter")
    base = load_config(CONFIGS / "chapter-drive.toml")
    space = Space((Param("position.kp.0", 100.0, 1e5),))
    return TuneSpec(params=p, base=base, space=space,
                    train=(Scenario(1.0, 0.6, 0), Scenario(1.0, 1.0, 0), Scenario(1.3, 0.8, 1)),
                    held_out=(Scenario(1.0, 0.5, 2),), manoeuvre=Manoeuvre(kind="p2p"),
                    conditions=conditions,
                    weights=CostWeights(margins=(6.0, 30.0, 3.0), **weights))


def test_the_margins_are_read_without_the_delay_which_the_delay_target_covers():
    spec = _drive_spec("noisy-delay")
    lines, cond, (g, p, d) = margin_setup(spec)
    assert lines == pytest.approx((0.6, 0.8, 1.0))  # shortest, middle, longest training line
    assert cond.drive.delay == 0 and cond.sensing == spec_cond(spec).sensing
    assert (g, p, d) == (6.0, 30.0, 3.0)  # 2 samples of delay: 3 covers them with one over
    five = replace(spec, conditions=Conditions("d5", Sensing(), Drive(delay=5)))
    assert margin_setup(five)[2][2] == 6.0


def spec_cond(spec):
    from cranectl.sim.conditions import conditions

    return conditions(spec.conditions)


def test_a_short_line_that_takes_the_margins_away_is_paid_for():
    """chapter-drive with x's stiffer first gains (K_p 1000, K_d 30) meets the margins at
    0.6-1 m; its x loop does not at 0.19 m, where the pendulum (7 rad/s) comes close to
    the crossover: training down to that line costs. (chapter-drive's own gains meet
    them there.)"""
    spec = _drive_spec("noisy")
    pos = spec.base.position
    stiff = replace(spec.base, position=replace(pos, kp=(1000.0, *pos.kp[1:]),
                                                kd=(30.0, *pos.kd[1:])))
    short = replace(spec, train=spec.train + (Scenario(1.0, 0.19, 3),))
    assert margin_penalty(stiff, spec) == 0.0
    assert margin_penalty(stiff, short) > 0.0
    assert margin_penalty(spec.base, short) == 0.0


def test_a_config_that_meets_the_margins_pays_nothing_and_one_that_misses_pays_per_miss():
    spec = _drive_spec()
    drive = spec.base
    assert margin_penalty(drive, spec) == 0.0  # chapter-drive meets 6 dB / 30 deg / 3 samples
    stiff = _stiff()
    pen = margin_penalty(stiff, spec)
    # the stiff gains miss on x and y (negative margins there): at least 4 margins missed
    assert pen >= 4 * spec.weights.margin_weight
    # the term grows with the miss: raising x's gain lowers its margins
    kp = list(drive.position.kp)
    worse = []
    for f in (4.0, 8.0, 16.0):
        kp[0] = drive.position.kp[0] * f
        worse.append(margin_penalty(replace(drive, position=replace(drive.position,
                                                                   kp=tuple(kp))), spec))
    assert 0 < worse[0] < worse[1] < worse[2], worse


def test_the_penalty_is_the_stated_sum_of_shortfalls():
    spec = _drive_spec()
    stiff = _stiff()
    lines, cond, targets = margin_setup(spec)
    want = max(sum(min(2.0, max(0.0, 1.0 - v / t)) for m in
                   margins(stiff, spec.params, R, spec.ts, cond, n=1000)
                   for v, t in zip((m.gain_db, m.phase_deg, m.delay_samples), targets))
               for R in lines)
    assert margin_penalty(stiff, spec) == pytest.approx(spec.weights.margin_weight * want)
    half = replace(spec, weights=replace(spec.weights, margin_weight=5.0))
    assert margin_penalty(stiff, half) == pytest.approx(5.0 * want)


def test_no_margins_no_term_and_the_candidate_cost_adds_it():
    spec = _spec()  # the tuner test's spec: margins not scored
    assert margin_penalty(spec.base, spec) == 0.0
    rows = [{"cost": 1.0}, {"cost": 3.0}]
    u = spec.space.encode(spec.base)
    assert _candidate_cost(spec, u, rows) == pytest.approx(2.0 + 0.5 * 3.0)  # mean + 0.5 worst
    on = replace(spec, weights=replace(spec.weights, margins=(6.0, 30.0, 3.0)))
    pen = margin_penalty(spec.base, on)
    assert _candidate_cost(on, u, rows) == pytest.approx(2.0 + 0.5 * 3.0 + pen)


def test_margin_targets_are_checked():
    for bad in ((6.0, 30.0), (6.0, math.nan, 3.0), (0.0, 30.0, 3.0)):
        with pytest.raises(ValueError, match="margins"):
            CostWeights(margins=bad)
    with pytest.raises(ValueError, match="margin_weight"):
        CostWeights(margin_weight=-1.0)


def test_cli_takes_margins_and_writes_them_into_the_regenerate_line(tmp_path, capsys):
    from cranectl.cli import main

    for bad in ("6,30", "a,b,c", "6,-1,3"):
        with pytest.raises(SystemExit) as e:
            main(["tune", "--out", str(tmp_path / "x"), "--quiet", "--margins", bad])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert "--margins" in err and bad in err
    assert main(["tune", "--out", str(tmp_path / "x"), "--quiet", "--margin-weight",
                 "inf"]) == 2
    assert "--margin-weight" in capsys.readouterr().err
    out = tmp_path / "t"
    assert main(["tune", "--manoeuvre", "p2p", "--move-time", "3", "--hold", "5.5",
                 "--generations", "1", "--popsize", "2", "--workers", "1", "--margins",
                 "5,25,2", "--out", str(out), "--quiet"]) == 0
    head = (out / "tuned.toml").read_text().splitlines()[1]
    assert "--margins 5,25,2" in head
    report = (out / "REPORT.md").read_text()
    assert "Margins of the tuned config (scored" in report and "targets 5 dB, 25 deg" in report
    assert report.count("\nline ") == 3  # the shortest, middle and longest training line
