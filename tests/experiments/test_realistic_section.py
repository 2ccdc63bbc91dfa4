"""The chapter job's runs under realistic conditions: the packaged configs, the designed
drive-friendly one and the one tuned through the noise and delay, behind the noisy
sensor, and the report shows both with margins."""

from cranectl.experiments.realistic import margin_rows, realistic_jobs, run_realistic
from cranectl.experiments.setup import quick_setup
from cranectl.report.chapter_report import realistic_section


def test_the_drive_config_is_the_calmer_and_the_tuned_one_within_its_tv_reference():
    setup = quick_setup()
    assert ("drive", "noisy-delay") in realistic_jobs(setup)
    tuned, drive = (run_realistic(c, "noisy", setup) for c in ("tuned", "drive"))
    assert tuned["status"] == drive["status"] == "ok" and drive["engine"] == "compiled"
    # the tuned one is within the tuner's TV reference (1000 N/s; the exact-state tuning
    # it replaced ran at about 4000 N/s); the designed one is calmer still, with under
    # 5 % of its steps over 5 N (the tuner's cost has no term for the step size: the
    # tuned one's are about half)
    assert tuned["tv"] < 1000.0 and drive["tv"] < tuned["tv"] / 2
    assert drive["steps5"] < 0.05 < tuned["steps5"]
    m = margin_rows(setup)
    assert set(m) == {"chapter-tuned", "chapter-drive"}
    text = realistic_section({"rows": [tuned, drive], "margins": m})
    assert "| drive | noisy | ok |" in text and "| chapter-drive | x_w |" in text


def test_no_realistic_runs_off_the_chapter_preset():
    assert realistic_jobs(quick_setup(preset="industrial")) == []
