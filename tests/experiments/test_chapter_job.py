"""The main job, end to end in its quick form, and the honesty of its verdicts."""

import json

import pytest

from cranectl.cli import main
from cranectl.experiments import chapter

VERDICTS = {"holds", "partly", "does not hold"}


pytestmark = pytest.mark.xdist_group("chapter-quick")  # one quick job (conftest.py)


@pytest.fixture(scope="module")
def quick(quick_job):
    return quick_job.out


@pytest.mark.slow
def test_quick_run_writes_the_report(quick):
    names = {p.name for p in quick.iterdir()}
    for rd in ("faithful", "lambda"):
        for f in ("fig4_4_positions", "fig4_5_angles_fcmac", "fig4_6_forces", "fig4_7_pid_positions",
                  "fig4_8_pid_angles", "errors", "fhat_vs_true", "lyapunov"):
            assert f"{f}_{rd}.png" in names
    assert {"REPORT.md", "metrics.md", "metrics.json", "crane_lambda.gif", "runs"} <= names
    for p in quick.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (quick / "crane_lambda.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    doc = json.loads((quick / "metrics.json").read_text())
    assert doc["setup"]["seed"] == 0 and "numpy" in doc["versions"]
    report = (quick / "REPORT.md").read_text()
    for claims in doc["claims"].values():
        assert [c["claim"] for c in claims] == [1, 2, 3, 4]
        for c in claims:
            assert c["verdict"] in VERDICTS
            assert f"**{c['verdict']}**" in report
    assert "fig4_4_positions_lambda.png" in report
    assert not [p for p in quick.parent.iterdir() if p.name.startswith(".")]
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(quick.stat().st_mode) == 0o777 & ~umask
    assert stat.S_IMODE((quick / "REPORT.md").stat().st_mode) == 0o666 & ~umask
    assert stat.S_IMODE((quick / "crane_lambda.gif").stat().st_mode) == 0o666 & ~umask


@pytest.mark.slow
def test_the_written_verdicts_are_the_judging_of_the_written_numbers(quick):
    """metrics.json holds the numbers and the verdicts; judging those numbers again gives
    those verdicts (the rules themselves are tested on constructed cases in
    test_judging.py), and the report prints each verdict's evidence."""
    doc = json.loads((quick / "metrics.json").read_text())
    setup = chapter.quick_setup()
    report = (quick / "REPORT.md").read_text()
    for rd, claims in doc["claims"].items():
        again = json.loads(json.dumps(chapter.judge(doc["metrics"], rd, setup)))
        assert [c["verdict"] for c in claims] == [c["verdict"] for c in again]
        for c, d in zip(claims, again):
            assert c["values"] == pytest.approx(d["values"], nan_ok=True)
            assert c["evidence"] in report


def test_judge_is_not_constant():
    """The rules give different verdicts for different numbers (they can fail)."""
    setup = chapter.quick_setup()
    base = {"status": "ok", "settle_time_s": 1.0, "residual_swing_deg": 0.1}
    for k in ("peak_alpha_deg", "peak_beta_deg"):
        base[f"whole.{k}"] = 1.0
    for ax in ("x_w", "y_w", "R"):
        base[f"lap.rms_e_{ax}"] = 1.0
        base[f"common.rms_e_{ax}"] = 1.0
        base[f"first.rms_e_{ax}"] = 1.0
    keys = ["pd", "pd+as", "fcmac42", "fcmac42+as", "fcmac41+as", "albus+as", "pid+as",
            "pid+as*0.5", "fcmac42+as*0.5", "pid+as*2", "fcmac42+as*2"]
    m = {f"lambda/{k}": dict(base) for k in keys}
    m["lambda/baseline.tracking"] = m["lambda/pd+as"]  # the fixed baseline is that run
    same = [c["verdict"] for c in chapter.judge(m, "lambda", setup)]
    assert same == ["does not hold"] * 4
    for k in ("pd+as", "fcmac42+as"):
        m[f"lambda/{k}"].update({"whole.peak_alpha_deg": 0.2, "whole.peak_beta_deg": 0.1})
    for ax in ("x_w", "y_w", "R"):
        m["lambda/fcmac42+as"][f"lap.rms_e_{ax}"] = 0.1
    m["lambda/pid+as*0.5"]["first.rms_e_x_w"] = 0.5
    m["lambda/pid+as*2"]["lap.rms_e_x_w"] = 3.0
    got = [c["verdict"] for c in chapter.judge(m, "lambda", setup)]
    assert got == ["holds", "holds", "holds", "holds"]  # alpha reduced 0.8 < beta 0.9


@pytest.mark.slow
def test_report_states_a_window_inside_the_run(quick):
    import re

    line = next(ln for ln in (quick / "REPORT.md").read_text().splitlines()
                if "Window of the 'lap' metrics" in ln)
    t0, t1 = (float(v) for v in re.search(r"(-?[\d.]+)-(-?[\d.]+) s\.", line).groups())
    assert 0.0 <= t0 < t1, line
    assert "full-speed part" in line


@pytest.mark.slow
def test_existing_folder_needs_overwrite(quick, capsys):
    code = main(["chapter", "--quick", "--out", str(quick), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--overwrite" in err and str(quick) in err and len(err.strip().splitlines()) == 1


def test_interrupted_run_leaves_no_half_written_report(tmp_path, monkeypatch):
    from cranectl._io import write_manifest
    from cranectl.report import chapter_report

    out = tmp_path / "chapter"
    out.mkdir()
    (out / "REPORT.md").write_text("the old report")
    write_manifest(out, "chapter")  # a report this job wrote before

    def fail(tmp, *a, **k):
        (tmp / "REPORT.md").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(chapter_report, "write", fail)
    monkeypatch.setattr(chapter, "run_experiment",
                        lambda setup, progress=None: (_tiny_runs(setup), {}, {}, None, {}))
    monkeypatch.setattr(chapter, "all_metrics", lambda runs, setup: {})
    monkeypatch.setattr(chapter, "judge", lambda m, rd, setup: [])
    monkeypatch.setattr(chapter, "targets", lambda m, rd: [])
    with pytest.raises(KeyboardInterrupt):
        chapter.run_job(chapter.quick_setup(), out, overwrite=True)
    assert (out / "REPORT.md").read_text() == "the old report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chapter"]
    assert sorted(p.name for p in out.iterdir()) == [".cranectl-manifest.json", "REPORT.md"]


def _tiny_runs(setup):
    return {}


def test_targets_use_the_fixed_baselines_and_can_fail():
    """Every reading's targets compare with the same fixed baseline runs; the rule gives
    "met" and "not met" for numbers on either side of its thresholds."""
    from cranectl.experiments.judging import BASELINES, baseline_key, targets

    def row(e, peak, resid=0.1, status="ok"):
        d = {"status": status, "t_end": 100.0, "residual_swing_deg": resid,
             "whole.peak_alpha_deg": peak, "whole.peak_beta_deg": peak / 2}
        for ax in ("x_w", "y_w", "R"):
            d[f"lap.rms_e_{ax}"] = d[f"common.rms_e_{ax}"] = e
        return d

    assert set(BASELINES) == {"tracking", "swing", "model"}
    m = {"tuned/fcmac42+as": row(0.004, 0.3),
         baseline_key("tuned", "tracking"): row(0.03, 7.0),
         baseline_key("tuned", "swing"): row(0.01, 1.5),
         baseline_key("tuned", "model"): row(0.005, 1.5)}
    got = {t["target"].split(":")[0]: t["met"] for t in targets(m, "tuned")}
    assert all(got.values()), got
    first = targets(m, "tuned")[0]["values"]  # tracking values are reported in mm
    assert first["main_mm"] == pytest.approx(4.0) and first["model_mm"] == pytest.approx(5.0)
    m["tuned/fcmac42+as"] = row(0.011, 0.6, resid=0.6)  # > 2x model, > 1/3 swing, residual
    got = [t["met"] for t in targets(m, "tuned")]
    assert got == [False, False, False, False, False, True]
    m["tuned/fcmac42+as"] = row(0.004, 0.3, status="diverged at 3 s")
    assert targets(m, "tuned")[-1]["met"] is False


def test_the_fixed_baselines_run_whatever_the_readings():
    from cranectl.experiments.judging import BASELINES

    keys = {s.key for s in chapter.run_specs(chapter.ChapterSetup(readings=("faithful",)))}
    assert {k for k, _ in BASELINES.values()} <= keys
    assert "tuned" in chapter.ChapterSetup().readings
    assert "tuned" not in chapter.ChapterSetup(preset="inteco").readings


def test_committed_tuned_config_says_how_to_regenerate_it():
    """The packaged config loads, and the command in its header is a valid ``cranectl
    tune`` command line (parsed by the CLI's own parser)."""
    import shlex

    from cranectl.cli import build_parser
    from cranectl.experiments.setup import tuned_command, tuned_config

    cfg = tuned_config("chapter-tuned")
    assert cfg.antiswing.kind == "damper" and cfg.position.kind == "pd+fcmac"
    cmd = tuned_command("chapter-tuned")
    argv = shlex.split(cmd)
    assert argv[:2] == ["cranectl", "tune"]
    a = build_parser().parse_args(argv[1:])
    assert a.plant == "chapter" and a.gravity_prior  # --preset is --plant's alias
