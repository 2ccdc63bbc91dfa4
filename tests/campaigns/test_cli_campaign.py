"""`cranectl campaign`: a small run writes its results, summary and plots, a second run
resumes (runs nothing), and mistakes end in one line with exit status 2."""

import pytest

from tests.in_process import cli


def _cli(*args):
    return cli("campaign", *args)


@pytest.mark.slow
def test_small_campaign_writes_and_resumes(tmp_path):
    out = tmp_path / "c"
    args = ("--out", str(out), "--controllers", "pd,pid+antiswing", "--samples", "2",
            "--manoeuvres", "hoist", "--time-scale", "0.25", "--workers", "1", "--quiet",
            "--format", "csv")
    code, out_text, err = _cli(*args)
    assert code == 0, err
    assert "4 runs now, 0 found done, of 4" in out_text
    assert (out / "results.csv").exists() and (out / "samples.csv").exists()
    assert (out / "box_ise.png").stat().st_size > 1000
    text = (out / "summary.md").read_text()
    assert "Paired differences against `pd`" in text and "| pid+antiswing | ise [m^2 s] |" in text
    code, out_text, _ = _cli(*args)
    assert code == 0 and "0 runs now, 4 found done, of 4" in out_text


@pytest.mark.parametrize("args, match", [
    (("--controllers", "pd,magic"), "unknown controller 'magic'"),
    (("--limit", "mpc"), "--limit takes CONTROLLER=SAMPLES, got 'mpc'"),
    (("--samples", "0"), "samples must be an integer >= 1, got 0"),
    (("--time-scale", "-1"), "time_scale must be a finite positive number, got -1.0"),
    (("--format", "xls"), "--format must be one of auto, parquet, csv, got 'xls'"),
    (("--manoeuvres", "loop"), "unknown manoeuvre 'loop'"),
    (("--conditions", "foggy"), "--conditions: unknown conditions 'foggy'"),
])
def test_mistakes_end_in_one_line(tmp_path, capsys, args, match):
    from cranectl.cli import main

    rc = main(["campaign", "--out", str(tmp_path / "x"), "--quiet", *args])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0] and "Traceback" not in err
    assert not (tmp_path / "x").exists()  # nothing half-written
