"""The output rules' smaller parts: the permissions a kept file gets, how many names a
refusal lists, and a manifest that is not one."""

import json
import os
import stat

import pytest

from cranectl import _io
from cranectl._io import MANIFEST, OutputError, atomic_write, check_output_dir, claim_output_dir


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def test_a_file_written_atomically_gets_the_permissions_of_an_ordinary_one(tmp_path, umask_022):
    p = tmp_path / "a.txt"
    atomic_write(p, lambda fh: fh.write("x"))  # through a 0600 temporary file
    assert stat.S_IMODE(p.stat().st_mode) == 0o644  # what open() gives under umask 022
    assert _io.default_mode(directory=True) == 0o755


def _mine(out, job, names):
    out.mkdir()
    for n in names:
        (out / n).write_text(n)


def test_a_refusal_names_three_files_and_counts_the_others(tmp_path):
    out = tmp_path / "o"
    _mine(out, "simulate", [f"f{i}.txt" for i in range(5)])  # a user's folder
    with pytest.raises(OutputError) as e:
        claim_output_dir(out, "run", ("run.csv",))
    assert "(f0.txt, f1.txt, f2.txt and 2 more)" in str(e.value)
    _io.write_manifest(out, "report", files=["f0.txt"])  # cranectl wrote one of them
    with pytest.raises(OutputError) as e:
        check_output_dir(out, "report", overwrite=True)
    assert "(f1.txt, f2.txt, f3.txt and 1 more)" in str(e.value)


def test_a_refusal_of_three_files_names_them_all(tmp_path):
    out = tmp_path / "o"
    _mine(out, "simulate", ["a", "b", "c"])
    with pytest.raises(OutputError) as e:
        claim_output_dir(out, "run", ("run.csv",))
    assert "(a, b, c);" in str(e.value) and "more" not in str(e.value)


@pytest.mark.parametrize("text", ['[1, 2]', '{"job": 1, "files": []}', '{"job": "run"}',
                                  '{"job": "run", "files": "run.csv"}', '"run"'])
def test_a_manifest_that_is_not_one_counts_as_none(tmp_path, text):
    (tmp_path / MANIFEST).write_text(text)
    assert _io.read_manifest(tmp_path) is None
    (tmp_path / MANIFEST).write_text(json.dumps({"job": "run", "files": ["run.csv"]}))
    assert _io.read_manifest(tmp_path) == {"job": "run", "files": ["run.csv"]}


def test_three_files_cranectl_did_not_write_are_all_named(tmp_path):
    out = tmp_path / "o"
    _mine(out, "report", ["mine.txt", "a", "b", "c"])
    _io.write_manifest(out, "report", files=["mine.txt"])
    with pytest.raises(OutputError) as e:
        check_output_dir(out, "report", overwrite=True)
    assert "(a, b, c);" in str(e.value) and "more" not in str(e.value)


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc")
def test_a_folder_that_cannot_be_written_is_named_with_the_reason_in_words():
    with pytest.raises(OutputError) as e:
        check_output_dir("/proc/cranectl-test/o", "run", files=("run.csv",))
    msg = str(e.value)
    assert "'/proc' is not writable (" in msg and "[Errno" not in msg and "\n" not in msg, msg


@pytest.mark.parametrize("files", [None, ("run.csv",)])
def test_a_name_too_long_for_the_system_is_refused_in_one_line(tmp_path, files):
    out = tmp_path / ("a" * 300)  # longer than a file name may be
    with pytest.raises(OutputError) as e:
        check_output_dir(out, "run", files=files)
    msg = str(e.value)
    assert msg.endswith("cannot be used: File name too long") and "\n" not in msg, msg


def test_a_refusal_of_four_files_names_three_and_counts_one(tmp_path):
    out = tmp_path / "o"
    _mine(out, "simulate", ["a", "b", "c", "d"])
    with pytest.raises(OutputError) as e:
        claim_output_dir(out, "run", ("run.csv",))
    assert "(a, b, c and 1 more);" in str(e.value)


def _unwritable(monkeypatch, folder):
    """mkstemp in ``folder`` fails as in a folder the user may not write (the tests may
    run as root, who may write everywhere)."""
    real = _io.tempfile.mkstemp

    def mkstemp(*a, dir=None, **k):
        if dir is not None and os.path.abspath(dir) == os.path.abspath(folder):
            raise PermissionError(13, "Permission denied")
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(_io.tempfile, "mkstemp", mkstemp)


def test_a_folder_replaced_whole_needs_its_parent_writable(tmp_path, monkeypatch):
    """The replacement is built beside it (in its parent) and renamed into place; a job
    writing into the folder needs only the folder."""
    out = tmp_path / "o"
    out.mkdir()
    _unwritable(monkeypatch, tmp_path)
    with pytest.raises(OutputError, match=r"is not writable \(Permission denied\)") as e:
        check_output_dir(out, "report")
    assert str(tmp_path) in str(e.value)
    assert check_output_dir(out, "run", files=("run.csv",)) == out


def test_a_folder_that_cannot_be_made_says_why_in_words(tmp_path, monkeypatch):
    import errno
    import pathlib

    out = tmp_path / "o"
    real = pathlib.Path.mkdir

    def mkdir(self, *a, **k):
        if self == out:
            raise OSError(errno.EDQUOT, "Disk quota exceeded")
        return real(self, *a, **k)

    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    with pytest.raises(OutputError) as e:
        claim_output_dir(out, "run", ("run.csv",))
    msg = str(e.value)
    assert msg.endswith("cannot be created: Disk quota exceeded") and "[Errno" not in msg, msg
