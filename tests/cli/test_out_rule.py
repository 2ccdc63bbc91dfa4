"""One output rule for every command that writes results into a folder in place (``run``,
``tune``): a user's file is never replaced, an earlier result only with --overwrite, a link
is never written through, and everything is checked before the work starts."""

import os
from pathlib import Path

import pytest

from cranectl import _io
from cranectl.cli import main
from tests.in_process import cli as _cli

RUN = ["run", "--rig", "sim", "--duration", "0.3", "--quiet", "--no-plot"]


def _one_line(err, *needles):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]


def _snapshot(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in d.iterdir()}


def test_run_never_overwrites_a_users_files(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    for f in ("run.csv", "faults.log", "summary.json"):
        (out / f).write_text(f"the user's {f}\n")
    before = _snapshot(out)
    for extra in ((), ("--overwrite",)):  # --overwrite replaces only what cranectl wrote
        code, _, err = _cli(*RUN, "--out", str(out), *extra)
        assert code == 2
        _one_line(err, str(out), "faults.log")
        assert _snapshot(out) == before


def test_run_replaces_its_own_results_only_with_overwrite(tmp_path):
    out = tmp_path / "o"
    code, _, err = _cli(*RUN, "--out", str(out))
    assert code == 0, err
    before = _snapshot(out)
    code, _, err = _cli(*RUN, "--out", str(out))
    assert code == 2
    _one_line(err, str(out), "--overwrite")
    assert _snapshot(out) == before
    code, _, err = _cli(*RUN, "--out", str(out), "--overwrite")
    assert code == 0, err
    assert (out / "run.npz").read_bytes() != before["run.npz"]


def test_run_refuses_a_non_empty_folder_without_overwrite(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    code, _, err = _cli(*RUN, "--out", str(out))
    assert code == 2
    _one_line(err, str(out), "not empty", "notes.txt")
    assert sorted(os.listdir(out)) == ["notes.txt"]


def test_run_never_writes_through_a_link_out_of_the_folder(tmp_path):
    out = tmp_path / "o"
    code, _, err = _cli(*RUN, "--out", str(out))
    assert code == 0, err
    target = tmp_path / "precious.txt"
    target.write_text("precious")
    for f in ("faults.log", "run.csv", "summary.json", "run.npz"):
        (out / f).unlink()
        (out / f).symlink_to(target)
    code, _, err = _cli(*RUN, "--out", str(out), "--overwrite")
    assert code == 0, err
    assert target.read_text() == "precious"
    for f in ("faults.log", "run.csv", "summary.json", "run.npz"):
        assert not (out / f).is_symlink() and (out / f).is_file(), f


def test_open_new_replaces_a_link_instead_of_following_it(tmp_path):
    target = tmp_path / "t"
    target.write_text("keep")
    (tmp_path / "a").symlink_to(target)
    with _io.open_new(tmp_path / "a") as fh:
        fh.write("new")
    assert target.read_text() == "keep" and (tmp_path / "a").read_text() == "new"
    assert not (tmp_path / "a").is_symlink()


def test_run_checks_save_state_before_the_run(tmp_path):
    out = tmp_path / "o"
    for bad, word in ((tmp_path / "w.txt", ".npz"), (tmp_path / "no" / "w.npz", "does not exist"),
                      (tmp_path, "folder")):
        code, _, err = _cli(*RUN, "--out", str(out), "--save-state", str(bad))
        assert code == 2
        _one_line(err, "--save-state", word)
        assert not out.exists()  # refused before the run: nothing written


def test_tune_never_overwrites_a_users_files(tmp_path, capsys):
    pytest.importorskip("cma")
    out = tmp_path / "t"
    out.mkdir()
    for f in ("tuned.toml", "REPORT.md"):
        (out / f).write_text("the user's\n")
    before = _snapshot(out)
    for extra in ([], ["--overwrite"]):
        assert main(["tune", "--out", str(out), "--quiet", *extra]) == 2
        _one_line(capsys.readouterr().err, str(out), "REPORT.md")
        assert _snapshot(out) == before


def test_tune_refuses_a_non_empty_folder_without_overwrite(tmp_path, capsys):
    pytest.importorskip("cma")
    out = tmp_path / "t"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    assert main(["tune", "--out", str(out), "--quiet"]) == 2
    _one_line(capsys.readouterr().err, str(out), "not empty")
    assert sorted(os.listdir(out)) == ["notes.txt"]


def test_claim_lets_an_unfinished_job_continue_and_records_its_files(tmp_path):
    out = tmp_path / "t"
    _io.claim_output_dir(out, "tune", ("a.txt", "ck.json"), resume=("ck.json",))
    assert set(_io.read_manifest(out)["files"]) == {"a.txt", "ck.json"}
    (out / "ck.json").write_text("{}")
    _io.claim_output_dir(out, "tune", ("a.txt", "ck.json"), resume=("ck.json",))  # continues
    (out / "a.txt").write_text("done")
    with pytest.raises(_io.OutputError, match="--overwrite"):
        _io.claim_output_dir(out, "tune", ("a.txt", "ck.json"), resume=("ck.json",))
    with pytest.raises(_io.OutputError, match="written by cranectl tune"):
        _io.claim_output_dir(out, "run", ("a.txt",), overwrite=True)
