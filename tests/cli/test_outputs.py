"""Output folders: a job replaces only what it wrote, checks the destination before it
runs, and leaves no half-built or old folder behind, whatever stops it."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cranectl import _io
from cranectl.cli import main
from cranectl.experiments import chapter


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def fast_job(monkeypatch):
    """run_job with the runs, judging and report replaced by a tiny writer, so that what
    is tested is only where the report goes; counts how often the runs started."""
    from cranectl.report import chapter_report

    started = []

    def write(tmp, results, animation=True, progress=None, workers=1):
        (tmp / "REPORT.md").write_text("new report")
        (tmp / "runs").mkdir()
        (tmp / "runs" / "a.npz").write_bytes(b"x")
        return {"headline": "done"}

    def runs(setup, progress=None):
        started.append(1)
        return {}, {}, {}, None, {}

    monkeypatch.setattr(chapter_report, "write", write)
    monkeypatch.setattr(chapter, "run_experiment", runs)
    for name, fn in (("all_metrics", lambda r, s: {}), ("judge", lambda m, rd, s: []),
                     ("targets", lambda m, rd: [])):
        monkeypatch.setattr(chapter, name, fn)
    return started


def test_overwrite_never_deletes_a_folder_the_job_did_not_write(tmp_path, capsys, fast_job):
    """The user's thesis.tex survives --overwrite, and nothing runs."""
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "thesis.tex").write_text("\\chapter{Cranes}")
    code = main(["chapter", "--quick", "--quiet", "--overwrite", "--out", str(out)])
    assert code == 2
    _one_line_error(capsys, str(out), "not written by cranectl chapter")
    assert (out / "thesis.tex").read_text() == "\\chapter{Cranes}"
    assert not fast_job


def test_overwrite_refuses_a_report_the_user_added_files_to(tmp_path, capsys, fast_job):
    out = tmp_path / "chapter"
    assert main(["chapter", "--quick", "--quiet", "--out", str(out)]) == 0
    (out / "runs" / "notes.txt").write_text("mine")
    code = main(["chapter", "--quick", "--quiet", "--overwrite", "--out", str(out)])
    assert code == 2
    _one_line_error(capsys, "runs/notes.txt", "did not write")
    assert (out / "runs" / "notes.txt").read_text() == "mine"
    assert len(fast_job) == 1


def test_overwrite_replaces_the_jobs_own_report_and_lists_it(tmp_path, fast_job):
    out = tmp_path / "chapter"
    assert main(["chapter", "--quick", "--quiet", "--out", str(out)]) == 0
    (out / "REPORT.md").write_text("old")
    assert main(["chapter", "--quick", "--quiet", "--overwrite", "--out", str(out)]) == 0
    assert (out / "REPORT.md").read_text() == "new report"
    man = _io.read_manifest(out)
    assert man["job"] == "chapter" and man["files"] == ["REPORT.md", "runs/a.npz"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chapter"]


def test_a_simulate_folder_is_not_replaced_by_chapter(tmp_path, capsys, fast_job):
    out = tmp_path / "o"
    assert main(["simulate", "--quiet", "--duration", "0.2", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["chapter", "--quick", "--quiet", "--overwrite", "--out", str(out)]) == 2
    _one_line_error(capsys, "written by 'simulate'")
    assert (out / "run.npz").exists()


@pytest.mark.parametrize("make, needle", [
    (lambda d: (d / "report.pdf").write_text("a file"), "is a file, not a folder"),
    (lambda d: None, "current folder"),
])
def test_destination_checked_before_running(tmp_path, monkeypatch, capsys, fast_job, make,
                                            needle):
    target = tmp_path / "report.pdf"
    make(tmp_path)
    monkeypatch.chdir(tmp_path)
    out = str(target) if target.exists() else "."
    assert main(["chapter", "--quick", "--quiet", "--overwrite", "--out", out]) == 2
    _one_line_error(capsys, needle)
    assert not fast_job
    if target.exists():
        assert target.read_text() == "a file"


def _a_mount_point():
    for line in Path("/proc/mounts").read_text().splitlines():
        p = Path(line.split()[1])
        if p != Path("/") and p.is_dir() and os.path.ismount(p) and p.name in (
                "proc", "sys", "shm", "dev", "pts"):
            return p
    pytest.skip("no mount point to try")


def test_mount_point_and_unwritable_places_refused_before_running(capsys, fast_job):
    mnt = _a_mount_point()
    assert main(["chapter", "--quick", "--quiet", "--overwrite", "--out", str(mnt)]) == 2
    _one_line_error(capsys, str(mnt), "mount point")
    # a folder nobody can create (even root): inside /proc
    assert main(["chapter", "--quick", "--quiet", "--out", "/proc/cranectl-report"]) == 2
    _one_line_error(capsys, "/proc/cranectl-report", "not writable")
    assert not fast_job


def test_empty_out_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for cmd in (["simulate", "--duration", "0.2"], ["chapter", "--quick"]):
        assert main([*cmd, "--quiet", "--out", ""]) == 2
        _one_line_error(capsys, "empty --out")
    assert list(tmp_path.iterdir()) == []


def test_stale_leftovers_of_killed_jobs_are_cleaned(tmp_path, fast_job):
    out = tmp_path / "chapter"
    dead = 2**22 + 12345  # above pid_max's default: no such process
    stale = [tmp_path / f".chapter.partial-{dead}-abc", tmp_path / f".chapter.old-{dead}-x",
             tmp_path / ".chapter.partial-q1w2"]  # the old naming, without a process id
    live = tmp_path / f".chapter.partial-{os.getpid()}-zz"  # a job still running
    for p in [*stale, live]:
        p.mkdir()
        (p / "REPORT.md").write_text("half")
    other = tmp_path / ".thesis.partial-1-abc"  # another folder's: not ours to judge
    other.mkdir()
    assert main(["chapter", "--quick", "--quiet", "--out", str(out)]) == 0
    assert not any(p.exists() for p in stale)
    assert live.exists() and other.exists()


def test_a_failed_move_restores_the_old_report_and_leaves_nothing(tmp_path, monkeypatch,
                                                                  fast_job):
    out = tmp_path / "chapter"
    assert main(["chapter", "--quick", "--quiet", "--out", str(out)]) == 0
    (out / "REPORT.md").write_text("old")
    real = os.replace
    calls = []

    def replace(a, b):
        calls.append((a, b))
        if len(calls) == 3:  # manifest, old -> trash, then new -> out fails
            raise OSError(28, "No space left on device")
        return real(a, b)

    monkeypatch.setattr(_io.os, "replace", replace)
    with pytest.raises(OSError):
        chapter.run_job(chapter.quick_setup(), out, overwrite=True)
    assert (out / "REPORT.md").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chapter"]


@pytest.mark.slow
def test_simulate_never_overwrites_a_file_it_did_not_write(tmp_path, capsys):
    out = tmp_path / "data"
    out.mkdir()
    (out / "run.csv").write_text("my measurements")
    (out / "other.txt").write_text("x")
    assert main(["simulate", "--quiet", "--duration", "0.2", "--out", str(out)]) == 2
    _one_line_error(capsys, "run.csv", "did not write")
    assert (out / "run.csv").read_text() == "my measurements"
    assert sorted(p.name for p in out.iterdir()) == ["other.txt", "run.csv"]
    # its own files it replaces, run after run; the user's are left alone
    out2 = tmp_path / "runs"
    for _ in range(2):
        assert main(["simulate", "--quiet", "--duration", "0.2", "--out", str(out2)]) == 0
    (out2 / "mine.txt").write_text("keep")
    assert main(["simulate", "--quiet", "--duration", "0.2", "--out", str(out2)]) == 0
    assert (out2 / "mine.txt").read_text() == "keep"


def test_closed_stdout_pipe_is_not_a_traceback(tmp_path):
    """`cranectl simulate | head -1`: the reader goes before the summary is printed."""
    # the cranectl imported here (and its kernels' cache), not an installed copy
    env = {**os.environ, "PYTHONPATH": str(Path(_io.__file__).resolve().parents[1])}
    p = subprocess.Popen([sys.executable, "-m", "cranectl", "simulate", "--quiet",
                          "--duration", "0.2", "--out", str(tmp_path / "o")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    p.stdout.close()
    err = p.stderr.read()
    p.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert p.returncode == 0
    assert (tmp_path / "o" / "run.npz").exists()
