"""The tuner's smaller rules: a search that finds nothing better keeps the base after
exactly the generations asked, the default number of workers, what a diverged run costs,
the gravity prior of the tuned config, the edges of a spec and of a checkpoint."""

import json
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from cranectl.control.config import load_config, packaged_config_path
from cranectl.tune import Manoeuvre, Param, Space, TuneSpec, tune
from cranectl.tune.tuner import (CHECKPOINT, CHECKPOINT_MAX_BYTES, DIVERGED, CheckpointError,
                                 _with_prior, score)
from tests.tune.test_tuner import _spec

pytest.importorskip("cma")

# the damping of beta and the gain of y on a move along x alone: y and beta stay exactly
# at 0, so every candidate scores exactly the base's cost
FLAT = dict(space=Space((Param("antiswing.zeta.1", 0.01, 1.5, log=False),
                         Param("position.kp.1", 100.0, 4000.0))),
            manoeuvre=Manoeuvre(kind="p2p", duration=3.0, hold=6.0, move_fraction=0.3,
                                axes="x"),
            generations=2, popsize=2)


def test_a_search_that_finds_nothing_better_keeps_the_base(tmp_path):
    spec = _spec(**FLAT)
    res = tune(spec, tmp_path / "t", workers=1, progress=False)
    assert res["done"] and len(res["history"]) == spec.generations  # no more, no fewer
    assert [h["generation"] for h in res["history"]] == [1, 2]
    assert all(h["best"] == res["base_cost"] for h in res["history"])  # all tied
    # a candidate as good as the base does not replace it
    assert res["best_cost"] == res["base_cost"]
    assert res["best_u"] == [float(v) for v in spec.space.encode(spec.base)]
    assert res["config"] == spec.base


def test_the_default_is_one_worker_per_core(tmp_path, monkeypatch):
    import cranectl.sim.batch as batch

    asked = []
    real = batch.run_batch

    def spy(specs, workers=1, **kw):
        asked.append(workers)
        return real(specs, workers=1, **kw)

    monkeypatch.setattr(batch, "run_batch", spy)
    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    tune(_spec(**FLAT), tmp_path / "a", progress=False, stop_after=0)
    assert asked and set(asked) == {3}
    asked.clear()
    monkeypatch.setattr(os, "cpu_count", lambda: None)  # unknown: one
    tune(_spec(**FLAT), tmp_path / "b", progress=False, stop_after=0)
    assert asked and set(asked) == {1}


def _diverged(t_end, T=10.0):
    meta = {"scenario": "s", "payload": 1.3, "R_d": 0.6, "fcmac_seed": 0, "T": T}
    return SimpleNamespace(meta=meta, status=f"diverged: x_w=2 outside at t={t_end} s",
                           ok=False, time=np.array([0.0, t_end]))


def test_a_diverged_run_costs_more_the_earlier_it_diverged():
    early, late = score(_diverged(1.0))["cost"], score(_diverged(9.0))["cost"]
    assert DIVERGED < late < early <= 2 * DIVERGED
    assert early == pytest.approx(DIVERGED * (2 - 0.1))


def test_the_tuned_config_carries_the_gravity_prior_it_was_scored_with():
    base = load_config(packaged_config_path("chapter-base"))
    spec = _spec(base=base, space=Space((Param("position.kp.0", 100.0, 8000.0),)),
                 gravity_prior=True)
    w = _with_prior(base, spec).compensator.R.w_init
    assert w == pytest.approx(spec.params.M_c * spec.params.g)  # the payload's weight [N]
    off = _spec(base=base, space=spec.space)
    assert _with_prior(base, off).compensator.R.w_init == base.compensator.R.w_init


@pytest.mark.parametrize("n", [2.5, "2"])
def test_a_spec_refuses_a_number_of_generations_that_is_not_a_whole_number(n):
    with pytest.raises(ValueError, match="generations must be an integer >= 1"):
        _spec(generations=n)


def test_the_smallest_spec_is_one_generation_of_two():
    spec = _spec(generations=1, popsize=2)
    assert isinstance(spec, TuneSpec)


def _out_with(tmp_path, text_or_size):
    out = tmp_path / "t"
    out.mkdir()
    ck = out / CHECKPOINT
    if isinstance(text_or_size, int):
        with open(ck, "wb") as fh:  # sparse: no disk used
            fh.truncate(text_or_size)
    else:
        ck.write_text(text_or_size)
    return out, ck


def test_a_checkpoint_larger_than_the_cap_is_refused_unread(tmp_path):
    out, ck = _out_with(tmp_path, CHECKPOINT_MAX_BYTES + 1)
    with pytest.raises(CheckpointError, match=r"is larger than 64 MB") as e:
        tune(_spec(**FLAT), out, workers=1, progress=False)
    assert str(ck) in str(e.value)


def test_a_checkpoint_of_the_cap_exactly_is_read(tmp_path):
    out, ck = _out_with(tmp_path, CHECKPOINT_MAX_BYTES)
    with pytest.raises(CheckpointError, match=r"is not JSON"):  # read, then refused
        tune(_spec(**FLAT), out, workers=1, progress=False)


def test_a_checkpoint_with_a_random_state_out_of_range_is_refused(tmp_path):
    spec = _spec(**FLAT)
    part = tune(spec, tmp_path / "p", workers=1, progress=False, stop_after=1)
    assert not part["done"]
    d = json.loads((tmp_path / "p" / CHECKPOINT).read_text())
    d["np_random"]["pos"] = 625  # MT19937 has 624 words
    out, ck = _out_with(tmp_path, json.dumps(d))
    with pytest.raises(CheckpointError, match="random state") as e:
        tune(spec, out, workers=1, progress=False)
    assert str(ck) in str(e.value) and "\n" not in str(e.value)
    d["np_random"]["pos"] = 624  # the last valid position is accepted
    ck.write_text(json.dumps(d))
    assert math.isfinite(tune(spec, out, workers=1, progress=False, stop_after=0)["best_cost"])


def test_a_checkpoint_that_is_not_a_regular_file_is_refused_saying_so(tmp_path):
    out = tmp_path / "t"
    (out / CHECKPOINT).mkdir(parents=True)
    with pytest.raises(CheckpointError, match=r"is not a regular file; remove it"):
        tune(_spec(**FLAT), out, workers=1, progress=False)
