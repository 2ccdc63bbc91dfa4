"""The chapter job over worker processes computes and writes what it does in one
process: the same runs, analysis, checks and comparison, and the same bytes in every
file the report writer draws."""

from dataclasses import replace

import numpy as np
import pytest

from cranectl.experiments import chapter
from cranectl.experiments.structure import STRUCTURES
from cranectl.report import chapter_report

# with the quick job's files (tests/conftest.py): both run the structure comparison, whose
# learning laws are the suite's longest to compile; in one process they compile once
pytestmark = pytest.mark.xdist_group("chapter-quick")

SMALL = chapter.ChapterSetup(readings=("lambda",), laps=0.05, ramp_out=1.0, hold=1.0,
                             antiswing_scales=(1.0, 2.0), frames=3)


def _equal(a, b):
    """Equal numbers (NaN equal to NaN), recursively."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(a, float):
        return np.array_equal(a, b, equal_nan=True)
    if hasattr(a, "channels"):  # a SimResult
        return (a.status == b.status and np.array_equal(a.time, b.time)
                and _equal(a.channels, b.channels))
    return a == b


@pytest.fixture(scope="module")
def both():
    return (chapter.run_experiment(replace(SMALL, workers=1)),
            chapter.run_experiment(replace(SMALL, workers=2)))


def test_the_pooled_experiment_equals_the_one_in_process(both):
    (runs1, checks1, an1, st1, re1), (runs2, checks2, an2, st2, re2) = both
    assert list(runs1) == list(runs2) == [s.key for s in chapter.run_specs(SMALL)]
    for k in runs1:
        assert runs1[k][0] == runs2[k][0]
        assert _equal(runs1[k][1], runs2[k][1]), k
    assert _equal(checks1, checks2) and _equal(an1, an2) and _equal(re1, re2)
    timing = {"us_per_sample"}  # measured: differs between any two runs
    rows1 = {s: {k: v for k, v in r.items() if k not in timing} for s, r in st1["rows"].items()}
    rows2 = {s: {k: v for k, v in r.items() if k not in timing} for s, r in st2["rows"].items()}
    assert _equal(rows1, rows2) and list(rows1) == [*STRUCTURES, "switching"]
    assert _equal(st1["switching_run"], st2["switching_run"])


@pytest.mark.slow
def test_files_drawn_by_workers_are_the_bytes_drawn_here(both, tmp_path):
    runs, checks, analysis, structure, realistic = both[1]
    metrics = chapter.all_metrics(runs, SMALL)
    results = chapter.ChapterResults(
        setup=SMALL, runs=runs, metrics=metrics,
        verdicts={rd: chapter.judge(metrics, rd, SMALL) for rd in SMALL.readings},
        checks=checks, goals={rd: chapter.targets(metrics, rd) for rd in SMALL.readings},
        analysis=analysis, versions=chapter.versions(), tuned={}, structure=structure,
        realistic=realistic)
    for w in (1, 2):
        (tmp_path / str(w)).mkdir()
        chapter_report.write(tmp_path / str(w), results, workers=w)
    files = sorted(p.relative_to(tmp_path / "1") for p in (tmp_path / "1").rglob("*")
                   if p.is_file())
    assert files == sorted(p.relative_to(tmp_path / "2") for p in (tmp_path / "2").rglob("*")
                           if p.is_file())
    assert any(p.suffix == ".gif" for p in files) and any(p.suffix == ".npz" for p in files)
    assert sum(p.suffix == ".png" for p in files) == 9
    for p in files:
        assert (tmp_path / "1" / p).read_bytes() == (tmp_path / "2" / p).read_bytes(), p
