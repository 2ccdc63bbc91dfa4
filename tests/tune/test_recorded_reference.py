"""The tuner on the user's own job: a recorded reference (CSV or npz, e.g. a cranectl
run's positions) as the training manoeuvre, and wind in the training runs through the
conditions."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from cranectl.cli import main
from cranectl.plant import preset
from cranectl.reference import PointToPoint, Recorded, load_recorded, tabulate
from cranectl.sim.batch import run_spec as run_batch_spec
from cranectl.tune import Manoeuvre, TuneSpec, default_space, standard_sets
from cranectl.tune.base import base_config
from cranectl.tune.tuner import run_spec

MOVE = PointToPoint(start=(-2.0, -1.0, 5.0), goal=(2.0, 1.0, 4.0), duration=8.0, t0=0.0)


def _samples(ref=MOVE, dt=0.05, t_end=8.0):
    t = np.arange(0.0, t_end + dt / 2, dt)
    q = np.array([ref(x).q[[0, 1, 4]] for x in t])
    return t, q


def _write_csv(path, t, q, extra=True):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "x_w", "alpha", "y_w", "R"] if extra else ["time", "x_w", "y_w", "R"])
        for ti, (x, y, r) in zip(t, q):
            w.writerow([ti, x, 0.0, y, r] if extra else [ti, x, y, r])
    return path


def test_a_recorded_move_is_followed_with_its_velocities_and_rests_at_both_ends():
    t, q = _samples()
    rec = Recorded(t + 3.0, q)  # times shifted to start at 0
    assert rec.t_stop == pytest.approx(8.0)
    for x in (0.0, 1.3, 4.0, 6.61, 8.0):
        a, b = rec(x), MOVE(x)
        assert np.allclose(a.q, b.q, atol=1e-5)
        assert np.allclose(a.qd, b.qd, atol=2e-4)
        assert np.allclose(a.qdd, b.qdd, atol=2e-2)
    for x in (-1.0, 0.0, 8.0, 20.0):  # at rest at the ends and beyond them
        assert np.allclose(rec(x).qd, 0.0, atol=1e-12)
    assert np.allclose(rec(50.0).q[[0, 1, 4]], q[-1]) and np.allclose(rec(-5).q[[0, 1, 4]], q[0])
    times = np.linspace(-1, 10, 57)
    tab = tabulate(rec, times)
    for k in range(len(times)):  # the table is the per-sample reference, bit for bit
        s = rec(times[k])
        assert all(np.array_equal(tab[i][k], s[i]) for i in range(3))
    moved = rec.shifted(1.5)
    assert moved(4.0).q[4] == pytest.approx(rec(4.0).q[4] + 1.5)


def test_a_reference_file_is_read_from_csv_npz_and_a_cranectl_result(tmp_path):
    t, q = _samples()
    a = load_recorded(_write_csv(tmp_path / "r.csv", t, q))
    np.savez(tmp_path / "r.npz", time=t, x_w=q[:, 0], y_w=q[:, 1], R=q[:, 2])
    b = load_recorded(tmp_path / "r.npz")
    for r in (a, b):
        assert np.allclose(r.positions, q) and np.allclose(r.times, t)
    from cranectl.control import registry
    from cranectl.plant import CraneModel
    from cranectl.sim import simulate

    res = simulate(CraneModel(preset("chapter")), registry.build("pd"),
                   PointToPoint(start=(0, 0, 0.6), goal=(0.3, 0.2, 0.5), duration=3.0), 4.0)
    for ext in ("csv", "npz"):
        res.save(tmp_path / f"run.{ext}")
        r = load_recorded(tmp_path / f"run.{ext}")
        assert np.array_equal(r.positions, np.column_stack([res["x_w"], res["y_w"], res["R"]]))


@pytest.mark.parametrize("text, msg", [
    ("time,x_w,y_w\n0,0,0\n1,1,1\n", "no column 'R'"),
    ("time,x_w,y_w,R\n0,0,0,1\n1,a,0,1\n", "row 3, column 'x_w': not a number"),
    ("time,x_w,y_w,R\n0,0,0,1\n0,1,0,1\n", "the times must increase"),
    ("time,x_w,y_w,R\n0,0,0,1\n", "at least 2 samples"),
    ("time,x_w,y_w,R\n0,0,0,1\n1,0,0,nan\n", "not a finite number"),
    ("", "empty"),
])
def test_a_bad_reference_file_is_refused_in_one_line_naming_it(tmp_path, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ValueError) as e:
        load_recorded(p)
    assert msg in str(e.value) and "bad.csv" in str(e.value) and "\n" not in str(e.value)


def test_the_tuners_runs_follow_the_record_at_each_training_line():
    p = preset("workshop")
    t, q = _samples()
    man = Manoeuvre(kind="reference", recorded=tuple(zip(t, *q.T)), hold=8.0)
    train, held = standard_sets(p, lines=(0.3, 0.85))
    assert man.check(p, [s.R_d for s in train + held]) is None
    base = base_config(p)
    spec = TuneSpec(params=p, base=base, space=default_space(base), train=tuple(train),
                    held_out=tuple(held), manoeuvre=man)
    for sc in train[:2]:
        job = run_spec(base, sc, spec)
        ref = job.reference
        assert ref(0.0).q[4] == pytest.approx(sc.R_d)  # the record's line moved there
        assert ref(8.0).q[4] - ref(0.0).q[4] == pytest.approx(q[-1, 2] - q[0, 2])  # its hoist
        assert np.allclose(ref(8.0).q[:2], q[-1, :2])
        assert job.duration == pytest.approx(8.0 + 8.0)
        assert (job.meta["t0"], job.meta["t1"]) == (0.0, pytest.approx(16.0))
    # a record beyond the travel, or hoisting out of the line range, is named
    far = Manoeuvre(kind="reference", recorded=tuple(zip(t, q[:, 0] * 10, q[:, 1], q[:, 2])))
    assert "beyond the travel" in far.check(p, [5.0])
    assert "beyond the line range" in man.check(p, [1.2])


def test_tune_takes_a_reference_file_and_writes_it_into_the_regenerate_line(tmp_path, capsys,
                                                                            monkeypatch):
    t, q = _samples(dt=0.1)
    monkeypatch.chdir(tmp_path)
    _write_csv(tmp_path / "rec.csv", t, q)
    assert main(["tune", "--plant", "workshop", "--reference", "rec.csv", "--hold", "6",
                 "--line-range", "0.3,0.85", "--generations", "1", "--popsize", "2",
                 "--workers", "1", "--conditions", "ideal", "--out", "t", "--quiet"]) == 0
    head = (tmp_path / "t" / "tuned.toml").read_text().splitlines()[1]
    assert "--reference rec.csv" in head and "--manoeuvre" not in head
    report = (tmp_path / "t" / "REPORT.md").read_text()
    assert "diverged" not in report.lower() or "0 diverged" in report.lower()


@pytest.mark.parametrize("extra, msg", [
    (["--manoeuvre", "p2p"], "leave out --manoeuvre p2p"),
    (["--distance", "3"], "--distance shape the p2p and circle manoeuvres"),
    (["--line-range", "0,0.1"], "beyond the line range"),
])
def test_tune_refuses_a_reference_it_cannot_run_before_anything_is_written(tmp_path, capsys,
                                                                           extra, msg):
    t, q = _samples(dt=0.1)
    _write_csv(tmp_path / "rec.csv", t, q)
    out = tmp_path / "t"
    assert main(["tune", "--plant", "workshop", "--reference", str(tmp_path / "rec.csv"),
                 "--out", str(out), "--quiet"] + extra) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_tune_refuses_a_missing_reference_file(tmp_path, capsys):
    assert main(["tune", "--plant", "workshop", "--reference", str(tmp_path / "no.csv"),
                 "--out", str(tmp_path / "t")]) == 2
    assert "--reference: cannot read reference" in capsys.readouterr().err


def test_tuning_under_the_industrial_conditions_trains_in_the_wind():
    """--conditions industrial puts its wind (a steady 1 deg of lean, Dryden turbulence)
    into every training run: the same run without the wind swings otherwise."""
    from dataclasses import replace

    from cranectl.sim.conditions import conditions

    p = preset("workshop")
    train, held = standard_sets(p)
    base = base_config(p)
    man = Manoeuvre(kind="p2p", distance=4.0, duration=4.0, hold=6.0)
    spec = TuneSpec(params=p, base=base, space=default_space(base), train=tuple(train),
                    held_out=tuple(held), manoeuvre=man, conditions="industrial")
    job = run_spec(base, train[0], spec)
    cond = conditions(job.conditions)
    assert cond.wind is not None and cond.wind.lean_deg == 1.0
    windy = run_batch_spec(job)
    still = run_batch_spec(replace(job, conditions=replace(cond, wind=None)))
    assert windy.ok and still.ok
    assert np.abs(windy["alpha"] - still["alpha"]).max() > np.radians(0.1)
