"""The campaign's folder as shared state: one campaign at a time (a lock), each cell
counted once however often the journal holds it, and a corrupt journal or configuration
refused in one line naming the file, before anything is written."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from cranectl.campaigns import CampaignConfig, results, run_campaign
from cranectl.campaigns.engine import CONFIG, JOURNAL, CampaignBusy, read_journal

import cranectl

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])
SMALL = dict(controllers=("pd",), reference="pd", samples=3, seed=5, manoeuvres=("p2p-stop",),
             time_scale=0.25)
HOLD = ("import sys; from pathlib import Path; from cranectl.campaigns.engine import _lock; "
        "h = _lock(Path(sys.argv[1])); print('locked', flush=True); sys.stdin.read()")


def _run(out, **kw):
    return run_campaign(CampaignConfig(**SMALL), out, workers=1, progress=False, plots=False,
                        fmt="csv", **kw)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("camp") / "c"
    info = _run(out)
    assert info["complete"] and info["run_now"] == 3
    return out


def _copy(src: Path, dst: Path, names=(CONFIG, JOURNAL)):
    dst.mkdir()
    for n in names:
        (dst / n).write_bytes((src / n).read_bytes())


def test_a_second_campaign_into_the_same_folder_is_refused_while_one_runs(tmp_path):
    out = tmp_path / "c"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": SRC})
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(CampaignBusy, match=f"in use by another campaign \\(process "
                                               f"{holder.pid}\\)") as e:
            _run(out)
        assert str(out) in str(e.value) and "\n" not in str(e.value)
        assert not (out / JOURNAL).exists()  # nothing run, nothing written
        os.kill(holder.pid, signal.SIGKILL)  # a campaign killed: the OS drops its lock
        holder.wait()
        info = _run(out)
        assert info["complete"] and info["run_now"] == 3
        assert len((out / JOURNAL).read_text().splitlines()) == 3
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()


def test_a_duplicated_journal_line_is_counted_once(finished, tmp_path):
    out = tmp_path / "c"
    _copy(finished, out)
    lines = (out / JOURNAL).read_text().splitlines(keepends=True)
    (out / JOURNAL).write_text("".join(lines + lines[:2]))
    assert len(results(out)) == 3
    info = _run(out)  # resumes: nothing to run, the results written from three rows
    assert info["run_now"] == 0 and info["complete"]
    assert len((out / JOURNAL).read_text().splitlines()) == 3  # repaired
    text = (out / "results.csv").read_text().splitlines()
    assert len(text) == 1 + 3


@pytest.mark.parametrize("line, why", [
    ("[1, 2]", "a JSON list"),
    ("{}", "no int sample"),
    ('"text"', "a JSON str"),
    (None, "no number ise"),  # a row of the campaign with its ise removed
])
def test_a_corrupt_journal_line_is_refused_in_one_line(finished, tmp_path, line, why):
    out = tmp_path / "c"
    _copy(finished, out)
    lines = (out / JOURNAL).read_text().splitlines(keepends=True)
    if line is None:
        row = json.loads(lines[1])
        del row["ise"]
        line = json.dumps(row)
    lines.insert(1, line + "\n")
    (out / JOURNAL).write_text("".join(lines))
    with pytest.raises(ValueError) as e:
        _run(out)
    msg = str(e.value)
    assert str(out / JOURNAL) in msg and "line 2" in msg and why in msg and "\n" not in msg, msg
    assert sorted(p.name for p in out.iterdir()) == [CONFIG, JOURNAL]  # nothing written
    with pytest.raises(ValueError):
        read_journal(out)


@pytest.mark.parametrize("text", ["[]", "3", "{", ""])
def test_a_corrupt_campaign_json_is_refused_in_one_line(finished, tmp_path, text):
    out = tmp_path / "c"
    _copy(finished, out)
    (out / CONFIG).write_text(text)
    with pytest.raises(ValueError) as e:
        _run(out)
    assert str(out / CONFIG) in str(e.value) and "\n" not in str(e.value)
    assert not (out / "results.csv").exists()
