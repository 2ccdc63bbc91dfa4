"""The tuner takes the job's manoeuvre, training ranges and search bounds from the
command line."""

from __future__ import annotations

import pytest

from cranectl.cli import main
from cranectl.plant import preset
from cranectl.tune import Manoeuvre, default_space, standard_sets
from cranectl.tune.base import base_config


@pytest.mark.parametrize("axes", ["x", "y", "xy"])
def test_a_p2p_move_runs_along_its_axes_over_its_distance_and_hoists(axes):
    p = preset("industrial")
    m = Manoeuvre(kind="p2p", duration=30.0, axes=axes, distance=8.0, hoist=-3.0, t0=2.5)
    ref = m.reference(p, 9.0)
    moved = [ref.goal[i] - ref.start[i] for i in range(2)]
    for i, a in enumerate("xy"):
        assert moved[i] == pytest.approx(8.0 if a in axes else 0.0)
    assert (ref.start[2], ref.goal[2]) == (9.0, 6.0)
    assert ref.t0 == 2.5 and m.score_window(p, 9.0)[0] == 2.5
    assert m.length(p, 9.0) == pytest.approx(2.5 + 30.0 + m.hold)


def test_a_move_or_hoist_beyond_the_crane_is_named():
    p = preset("chapter")
    assert "longer than its travel" in Manoeuvre(kind="p2p", distance=2.0).check(p, [0.5])
    assert "leaves the line range" in Manoeuvre(kind="p2p", hoist=-0.5).check(p, [0.3, 0.9])
    assert Manoeuvre(kind="p2p", distance=1.0, hoist=-0.1).check(p, [0.3, 0.9]) is None


@pytest.mark.parametrize("payloads, lines", [((0.5, 1.5), (0.15, 0.85)), ((0.8, 1.0), (0.4, 0.6)),
                                             ((1.0, 3.0), (0.0, 1.0))])
def test_training_ranges_bound_the_training_set_and_hold_out_inside_it(payloads, lines):
    p = preset("industrial")
    train, held = standard_sets(p, payloads=payloads, lines=lines)
    lo, hi = p.limits.R
    ms = sorted({s.payload for s in train})
    rs = sorted({s.R_d for s in train})
    assert ms[0] == pytest.approx(payloads[0] * p.M_c) and ms[-1] == pytest.approx(
        payloads[1] * p.M_c)
    assert rs[0] == pytest.approx(lo + lines[0] * (hi - lo), abs=1e-3)
    assert rs[-1] == pytest.approx(lo + lines[1] * (hi - lo), abs=1e-3)
    for s in held:
        assert ms[0] < s.payload < ms[-1] and rs[0] < s.R_d < rs[-1]
        assert s.key not in {t.key for t in train}


def test_search_bounds_of_the_damper_and_the_gains_are_taken():
    base = base_config(preset("chapter"))
    sp = {q.path: q for q in default_space(base, factor=3.0, zeta=(0.05, 1.5),
                                           t_return=(1.0, 20.0)).params}
    assert (sp["antiswing.zeta.0"].lo, sp["antiswing.zeta.1"].hi) == (0.05, 1.5)
    assert (sp["antiswing.t_return"].lo, sp["antiswing.t_return"].hi) == (1.0, 20.0)
    kp = base.position.kp[0]
    assert sp["position.kp.0"].lo == pytest.approx(kp / 3) and sp["position.kp.0"].hi == \
        pytest.approx(kp * 3)


def test_the_command_line_tunes_the_given_job_and_writes_it_into_the_config(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["tune", "--plant", "chapter", "--manoeuvre", "p2p", "--move-time", "3",
                 "--hold", "5.5", "--axes", "x", "--distance", "0.6", "--hoist", "-0.1",
                 "--payload-range", "0.8,1.2", "--line-range", "0.3,0.7", "--zeta-range",
                 "0.3,2", "--gain-range", "4", "--generations", "1", "--popsize", "2",
                 "--workers", "1", "--gravity-prior", "--out", str(out), "--quiet"]) == 0
    head = (out / "tuned.toml").read_text().splitlines()[1]
    for opt in ("--axes x", "--distance 0.6", "--hoist -0.1", "--payload-range 0.8,1.2",
                "--line-range 0.3,0.7", "--zeta-range 0.3,2", "--gain-range 4",
                "--plant chapter"):
        assert opt in head
    rows = (out / "scenarios.csv").read_text()
    assert "m=1.04" in rows and "m=1.56" in rows  # 0.8 and 1.2 x 1.3 kg
    assert "m=0.65" not in rows and "m=1.95" not in rows  # not the default 0.5x, 1.5x


@pytest.mark.parametrize("argv, word", [
    (["--manoeuvre", "p2p", "--hoist", "-2"], "leaves the line range"),
    (["--manoeuvre", "p2p", "--distance", "5"], "longer than its travel"),
    (["--zeta-range", "1,1"], "--zeta-range"),
    (["--gain-range", "0.5"], "--gain-range"),
    (["--payload-range", "0,1"], "--payload-range"),
    (["--line-range", "0.5,2"], "--line-range"),
])
def test_bad_manoeuvres_and_ranges_are_one_line_errors(tmp_path, capsys, argv, word):
    out = tmp_path / "t"
    assert main(["tune", "--out", str(out), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert word in err and err.count("\n") == 1 and not out.exists()


def test_lean_filter_turns_on_the_dampers_lean_estimate_in_the_tuned_config(tmp_path):
    from cranectl.control.config import load_config

    out = tmp_path / "t"
    assert main(["tune", "--manoeuvre", "p2p", "--move-time", "3", "--hold", "5.5",
                 "--lean-filter", "2.5", "--generations", "1", "--popsize", "2", "--workers",
                 "1", "--out", str(out), "--quiet"]) == 0
    assert load_config(out / "tuned.toml").antiswing.lean_filter == 2.5
    assert "--lean-filter 2.5" in (out / "tuned.toml").read_text().splitlines()[1]


def test_lean_filter_is_refused_when_it_cannot_act(tmp_path, capsys):
    assert main(["tune", "--lean-filter", "-1", "--out", str(tmp_path / "t"), "--quiet"]) == 2
    assert "--lean-filter" in capsys.readouterr().err and not (tmp_path / "t").exists()


def test_no_feedforward_tunes_the_base_without_its_adaptive_feedforward(tmp_path, capsys):
    from cranectl.control.config import load_config

    out = tmp_path / "t"
    assert main(["tune", "--base", "chapter-drive", "--no-feedforward", "--manoeuvre", "p2p",
                 "--move-time", "3", "--hold", "5.5", "--generations", "1", "--popsize", "2",
                 "--workers", "1", "--out", str(out), "--quiet"]) == 0
    cfg = load_config(out / "tuned.toml")
    assert not cfg.adaptive_ff.active
    assert "--no-feedforward" in (out / "tuned.toml").read_text().splitlines()[1]
    assert "adaptive_ff.tau" not in (out / "REPORT.md").read_text()  # not searched either
    capsys.readouterr()
    assert main(["tune", "--base", "chapter-base", "--no-feedforward", "--out",
                 str(tmp_path / "u"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--no-feedforward" in err and err.count("\n") == 1


def test_the_tv_reference_scales_with_the_cranes_drives(tmp_path):
    """The default TV reference is 25 / s of the mean drive limit: 1000 N/s on the lab's
    40 N drives, the same share of a big crane's drives, written in the regenerate line."""
    heads = {}
    for plant in ("chapter", "workshop"):
        out = tmp_path / plant
        assert main(["tune", "--plant", plant, "--manoeuvre", "p2p", "--move-time", "3",
                     "--hold", "5.5", "--generations", "1", "--popsize", "2", "--workers",
                     "1", "--margins", "none", "--out", str(out), "--quiet"]) == 0
        heads[plant] = (out / "tuned.toml").read_text().splitlines()[1]
    assert "--tv-ref 1000 " in heads["chapter"]
    assert "--tv-ref 587500 " in heads["workshop"]  # 25 x (3.5 + 2 + 65) kN / 3
