"""REPORT.md for a reader: the verdicts first, a smoke run that says it is one, tables
that fit, figure titles that name the run they show, and what runs/ holds."""

import json
import math
import re
from types import SimpleNamespace

import pytest

from cranectl.experiments import chapter
from cranectl.report import chapter_report as cr


pytestmark = pytest.mark.xdist_group("chapter-quick")  # one quick job (conftest.py)


@pytest.fixture(scope="module")
def job(quick_job):
    """The quick job, with the results object the report was written from."""
    out = quick_job.out
    return SimpleNamespace(out=out, results=quick_job.results,
                           report=(out / "REPORT.md").read_text(),
                           doc=json.loads((out / "metrics.json").read_text()))


def _table_rows(text):
    return [ln for ln in text.splitlines() if ln.startswith("|") and not ln.startswith("|---")]


def _cells(row):
    return [c.strip() for c in row.strip().strip("|").split("|")]


def test_quick_report_is_titled_and_marked_as_a_smoke_run(job):
    first = job.report.splitlines()[0]
    assert first.startswith("# Smoke run") and "--quick" in first
    assert "not the reproduction" in job.report.split("## Verdicts")[0]
    full = cr._banner(chapter.ChapterSetup())
    assert full[0] == "# The chapter's experiment, reproduced on the simulated crane"
    assert not any("Smoke" in ln for ln in full)


def test_verdicts_of_every_reading_are_summarised_before_the_setup(job):
    head, rest = job.report.split("## Setup", 1)
    assert "## Verdicts" in head
    summary = head.split("## Verdicts", 1)[1]
    rows = _table_rows(summary)
    readings = _cells(rows[0])[1:]
    assert readings == list(job.doc["claims"])
    for row in rows[1:]:
        cells = _cells(row)
        n = int(cells[0].split(".")[0])
        for rd, cell in zip(readings, cells[1:]):
            want = next(c["verdict"] for c in job.doc["claims"][rd] if c["claim"] == n)
            assert cell.startswith(f"**{want}**"), (rd, n, cell)
    assert len(rows) - 1 == 4
    for rd, goals in job.doc["targets"].items():
        if goals:
            assert f"{rd} {sum(t['met'] for t in goals)} of {len(goals)}" in summary


def test_no_metrics_table_is_wider_than_its_group(job):
    for text in (job.report, (job.out / "metrics.md").read_text()):
        heads = [r for r in _table_rows(text) if r.startswith("| run |")]
        assert heads
        assert max(len(_cells(r)) for r in heads) <= 8
        assert max(len(_cells(r)) for r in _table_rows(text)) <= 12  # the widest: structures
    for _, caption, _ in cr.COLUMNS:  # split, not cut: every column is still there
        assert f"| {caption} |" in job.report or f"| {caption}" in job.report


def test_report_says_what_runs_holds_and_its_size(job):
    files = list((job.out / "runs").glob("*.npz"))
    size = sum(f.stat().st_size for f in files)
    m = re.search(r"`runs/` holds the (\d+) runs' archives \((\d+) MB", job.report)
    assert m and int(m.group(1)) == len(files) and int(m.group(2)) == round(size / 1e6)


def test_every_figure_title_names_the_run_it_shows(job, tmp_path, monkeypatch):
    drawn = []
    for name in ("fig_positions", "fig_angles", "fig_forces"):
        monkeypatch.setattr(cr, name, lambda res, path, title: drawn.append((res, title)))
    monkeypatch.setattr(cr, "fig_fhat", lambda res, f, path, title: drawn.append((res, title)))
    tasks = cr.drawing_tasks(tmp_path, job.results, animation=False)
    for t in tasks:
        try:
            t()
        except Exception:  # the error/Lyapunov figures and archives are not under test
            pass
    assert len(drawn) == 6 * len(job.results.setup.readings)
    for res, title in drawn:
        label = next(spec.label for spec, r in job.results.runs.values() if r is res)
        assert label in title, (label, title)
    fig45 = [t for _, t in drawn if t.startswith("Fig. 4.5")]
    assert fig45 and all("anti-swing" in t or "swing damper" in t for t in fig45)


def test_claim4_margins_flag_a_comparison_within_the_tolerance():
    v = {"first_lap_err_pid_small": 0.050, "first_lap_err_fcmac_small": 0.100,
         "lap_err_pid_large": 0.0669, "lap_err_fcmac_large": 0.0668}
    text, close = cr.claim4_margins(v)
    assert close and "0.15 %" in text and "too close to decide" in text
    assert "100.0 %" in text  # the first lap: 0.1 against 0.05, clear
    v["lap_err_pid_large"] = 0.0668 * (1 + 2 * cr.CLAIM4_TOLERANCE)
    text, close = cr.claim4_margins(v)
    assert not close and "too close" not in text
    v["lap_err_pid_large"] = math.inf  # a diverged run: no margin stated for it
    text, close = cr.claim4_margins(v)
    assert "last lap" not in text and not close


def test_summary_marks_a_claim4_verdict_that_rests_on_a_close_call():
    def verdicts(pid_large):
        vals = {"first_lap_err_pid_small": 0.05, "first_lap_err_fcmac_small": 0.1,
                "lap_err_pid_large": pid_large, "lap_err_fcmac_large": 0.0668}
        return [dict(claim=n, text=f"claim {n}", verdict="holds", values=vals if n == 4 else {})
                for n in (1, 2, 3, 4)]

    res = SimpleNamespace(setup=SimpleNamespace(readings=("a", "b")), goals={},
                          verdicts={"a": verdicts(0.0669), "b": verdicts(0.09)})
    rows = _table_rows("\n".join(cr.verdict_summary(res)))
    claim4 = _cells(rows[-1])
    assert claim4[0].startswith("4.")
    assert claim4[1] == "**holds** (too close to decide)" and claim4[2] == "**holds**"
    assert _cells(rows[1])[1] == "**holds**"
