"""The structure comparison of the chapter job: short runs of every structure and the
switching ensemble, and the report section whose prose follows from its rows."""

import math

import pytest

from cranectl.experiments.setup import ChapterSetup
from cranectl.experiments.structure import STRUCTURES, compare_structures, structure_setup
from cranectl.report.chapter_report import structure_section

# with the quick job's files (tests/conftest.py): this comparison runs the switching
# ensemble too, whose law is the suite's longest to compile; in one process it compiles once
pytestmark = pytest.mark.xdist_group("chapter-quick")



@pytest.fixture(scope="module")
def comparison():
    return compare_structures(ChapterSetup(laps=0.1, ramp_out=1.0, hold=1.0), workers=1)


def test_short_runs_of_every_structure_and_the_ensemble(comparison):
    rows = comparison["rows"]
    assert list(rows) == list(STRUCTURES) + ["switching"]
    assert comparison["reading"] == "lambda"
    for s, r in rows.items():
        assert r["ok"], (s, r["status"])
        assert r["us_per_sample"] > 0 and r["param_kB"] > 0
        assert -1 <= r["corr_R"] <= 1 and r["gap_R"] >= 0
    sw = rows["switching"]
    assert math.isclose(sum(sw["shares"].values()), 1.0)
    # the ensemble's memory is the six structures' together
    assert sw["param_kB"] == pytest.approx(sum(rows[s]["param_kB"] for s in STRUCTURES))
    run = comparison["switching_run"]
    assert "ctrl.driver" in run and "ctrl.J_albus" in run


def test_section_states_the_numbers_of_its_rows(comparison, tmp_path):
    text = structure_section(tmp_path, comparison)
    assert (tmp_path / "structure_switching.png").read_bytes()[:4] == b"\x89PNG"
    rows = comparison["rows"]
    for s in rows:
        assert f"| {s} | ok |" in text

    def err(r):
        return math.sqrt(sum(r[f"rms_e_{a}"] ** 2 for a in ("x_w", "y_w", "R")) / 3)

    best = min(STRUCTURES, key=lambda s: err(rows[s]))
    assert f"best single structure (after the fact, by the RMS of the three axes' tracking " \
           f"errors) is **{best}** ({1e3 * err(rows[best]):.1f} mm)" in text
    assert f"switching ensemble reaches {1e3 * err(rows['switching']):.1f} mm" in text
    assert f"It switched {len(rows['switching']['switches'])} time(s)" in text


def test_the_comparison_is_short_whatever_the_setup():
    short, rd = structure_setup(ChapterSetup())
    assert short.laps == 1.0 and short.duration < 50 and rd == "lambda"
    short, rd = structure_setup(ChapterSetup(readings=("faithful",), laps=0.25))
    assert short.laps == 0.25 and rd == "faithful"
