"""The campaign engine: the same metrics on a local process pool and on a Dask
LocalCluster; a campaign killed halfway and resumed ends with the rows of an
uninterrupted one, and no finished cell runs twice; a folder holding another campaign
is refused."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cranectl.campaigns import CampaignConfig, results, run_campaign
from cranectl.campaigns.engine import JOURNAL, local_executor, read_journal
from cranectl.campaigns.report import read_table
from cranectl.metrics import RUN_METRICS

import cranectl

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])

# a small, fast campaign: short manoeuvres (time_scale) and cheap controllers
SMALL = dict(controllers=("pd", "pid+antiswing"), reference="pid+antiswing", samples=3,
             seed=5, manoeuvres=("p2p-stop",), time_scale=0.25)


def _metrics(rows):
    return [(r["sample"], r["manoeuvre"], r["controller"], r["status"],
             *[r[m] for m in RUN_METRICS]) for r in rows]


def test_local_pool_and_dask_cluster_give_identical_metrics(tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg = CampaignConfig(**SMALL)
    ex = local_executor(2)
    try:
        a = run_campaign(cfg, tmp_path / "pool", executor=ex, progress=False, plots=False)
    finally:
        ex.shutdown()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        b = run_campaign(cfg, tmp_path / "dask", executor=client.get_executor(pure=False),
                         progress=False, plots=False)
    assert a["complete"] and b["complete"] and a["run_now"] == b["run_now"] == 6
    ra, rb = results(tmp_path / "pool"), results(tmp_path / "dask")
    assert _metrics(ra) == _metrics(rb)  # exactly equal, floats included
    # and the results files say the same
    ta = read_table(a["paths"]["results"])
    tb = read_table(b["paths"]["results"])
    assert _metrics(ta) == _metrics(tb)
    assert (tmp_path / "pool" / "summary.md").read_text().count("| pd |") >= 1


def _driver(out, cfg, workers):
    code = (
        f"import sys; sys.path.insert(0, {SRC!r})\n"
        "from cranectl.campaigns import CampaignConfig, run_campaign\n"
        f"cfg = CampaignConfig(**{cfg!r})\n"
        f"run_campaign(cfg, {str(out)!r}, workers={workers}, chunk=1, progress=False, "
        "plots=False)\n"
    )
    return subprocess.Popen([sys.executable, "-c", code], start_new_session=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})


@pytest.mark.slow
def test_killed_and_resumed_equals_uninterrupted_and_runs_no_cell_twice(tmp_path):
    # enough cells that the kill lands mid-campaign: a compiled cell takes ~10 ms, so a
    # small campaign can finish between the journal's check and the kill
    spec = dict(SMALL, samples=60)
    cfg = CampaignConfig(**{**spec, "controllers": tuple(spec["controllers"]),
                            "manoeuvres": tuple(spec["manoeuvres"])})
    total = len(cfg.cells())  # 120
    first = 6  # kill once this many cells are in the journal
    out = tmp_path / "killed"
    p = _driver(out, {**spec}, 2)
    journal = out / JOURNAL
    t0 = time.time()
    # a guard against a hang only: with a cold compile cache on a loaded machine the
    # driver and its pool may compile for minutes before the first cell is journaled
    while time.time() - t0 < 900:
        if journal.exists() and len(journal.read_text().splitlines()) >= first:
            break
        if p.poll() is not None:
            break
        time.sleep(0.05)
    alive = p.poll() is None
    os.killpg(p.pid, signal.SIGKILL)  # the driver and its pool, at once
    p.wait()
    assert alive, "the campaign finished before it could be killed"
    # a torn last line, as a kill in the middle of a write leaves it
    with open(journal, "a") as fh:
        fh.write('{"sample": 7, "manoeu')
    done_before = len(read_journal(out))
    assert first <= done_before < total
    info = run_campaign(cfg, out, workers=1, progress=False, plots=False)
    assert info["found_done"] == done_before
    assert info["run_now"] == total - done_before  # only what was not finished
    keys = [(r["sample"], r["controller"]) for r in read_journal(out)]
    assert len(keys) == len(set(keys)) == total  # no cell twice, none missing
    ref = tmp_path / "straight"
    run_campaign(cfg, ref, workers=1, progress=False, plots=False)
    assert _metrics(results(out)) == _metrics(results(ref))
    # once complete, running again runs nothing
    again = run_campaign(cfg, out, workers=1, progress=False, plots=False)
    assert again["run_now"] == 0 and again["complete"]


def test_another_campaign_in_the_same_folder_is_refused(tmp_path):
    cfg = CampaignConfig(**dict(SMALL, samples=1))
    run_campaign(cfg, tmp_path / "c", workers=1, progress=False, plots=False)
    other = CampaignConfig(**dict(SMALL, samples=1, seed=6))
    with pytest.raises(ValueError, match="seed: 5 there, 6 asked"):
        run_campaign(other, tmp_path / "c", workers=1, progress=False)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not empty and holds no campaign"):
        run_campaign(cfg, tmp_path / "d", workers=1, progress=False)
    assert json.loads((tmp_path / "c" / "campaign.json").read_text())["seed"] == 5


@pytest.mark.parametrize("bad, match", [
    (dict(controllers=("pd", "magic")), "unknown controller 'magic'"),
    (dict(reference="lqr+i"), "reference controller 'lqr\\+i' is not among"),
    (dict(manoeuvres=("loop",)), "unknown manoeuvre 'loop'"),
    (dict(samples=0), "samples must be"),
    (dict(limits=(("pd", 0),)), "limit for 'pd'"),
    (dict(preset="big"), "unknown preset 'big'"),
])
def test_bad_configurations_are_named(bad, match):
    with pytest.raises(ValueError, match=match):
        CampaignConfig(**{**SMALL, **bad})


def test_conditions_put_their_delay_sensing_and_wind_into_every_run(tmp_path):
    """--conditions: the delayed drive shows in the runs (the same samples score
    differently), the runs stay compiled and deterministic, the report says so, and a
    bad name is refused."""
    from cranectl.campaigns.engine import run_cell

    plain = CampaignConfig(**SMALL)
    cond = CampaignConfig(**{**SMALL, "conditions": "Industrial"})
    assert cond.conditions == "industrial"  # normalised to the preset's name
    key = (1, "p2p-stop", "pd")
    a, b, b2 = run_cell(plain, key), run_cell(cond, key), run_cell(cond, key)
    assert b["compiled"] == 1.0 and a["compiled"] == 1.0
    assert b["ise"] != a["ise"] and b["command_tv"] > a["command_tv"]
    assert {k: v for k, v in b.items() if k != "wall_s"} == \
        {k: v for k, v in b2.items() if k != "wall_s"}
    noisy = CampaignConfig(**{**SMALL, "conditions": "noisy"})
    c = run_cell(noisy, key)
    assert c["ise"] != a["ise"] and c["ise"] != b["ise"]
    # noisy-delay is noisy (the same noise, from the sample's stream) behind a delay:
    # only the drive differs, and it shows
    d = run_cell(CampaignConfig(**{**SMALL, "conditions": "noisy-delay"}), key)
    assert d["ise"] != c["ise"]
    run_campaign(cond, tmp_path / "c", workers=1, progress=False)
    text = (tmp_path / "c" / "summary.md").read_text()
    assert "under the `industrial` conditions" in text
    with pytest.raises(ValueError, match="unknown conditions 'foggy'"):
        CampaignConfig(**{**SMALL, "conditions": "foggy"})
