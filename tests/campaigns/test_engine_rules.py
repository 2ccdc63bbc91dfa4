"""The campaign engine's smaller rules: what a configuration accepts at its edges, how the
work is cut and where it runs, what a campaign leaves behind when it is refused or ends,
and the per-sample compute time of a controller that records it."""

import gc
import math
import os
import warnings

import pytest

from cranectl.campaigns import CampaignConfig, run_campaign
from cranectl.campaigns import engine
from cranectl.control import PD, registry
from cranectl.campaigns.engine import CONFIG, LOCK, load_config, run_cell

SMALL = dict(controllers=("pd",), reference="pd", samples=2, seed=5, manoeuvres=("p2p-stop",),
             time_scale=0.25)


def _run(cfg, out, **kw):
    return run_campaign(cfg, out, progress=False, plots=False, fmt="csv", **kw)


@pytest.mark.parametrize("bad, match", [
    (dict(seed=-1), "seed must be an integer >= 0, got -1"),
    (dict(seed="1"), "seed must be an integer >= 0, got '1'"),
    (dict(time_scale=0.0), "time_scale must be a finite positive number, got 0.0"),
    (dict(time_scale=math.nan), "time_scale must be a finite positive number, got nan"),
])
def test_the_edges_of_a_configuration_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        CampaignConfig(**{**SMALL, **bad})


def test_the_smallest_values_a_configuration_accepts():
    cfg = CampaignConfig(**{**SMALL, "controllers": ("pd", "lqr+i"), "samples": 3, "seed": 0,
                            "limits": (("lqr+i", 1),)})
    # a limit of one sample: the model-based baseline runs on the first sample only
    assert [k for k in cfg.cells() if k[2] == "lqr+i"] == [(0, "p2p-stop", "lqr+i")]
    assert len(cfg.cells()) == 3 + 1


def test_which_controllers_are_model_based():
    text = "name = 'mine'\n"
    cfg = CampaignConfig(**{**SMALL, "controllers": ("pd", "lqr+i", "mine"),
                            "configs": (("mine", text),)})
    assert cfg.model_based("lqr+i") is True  # designed on the nominal crane
    assert cfg.model_based("pd") is False
    assert cfg.model_based("mine") is False  # a configuration: model-free, not looked up


def test_the_configuration_is_read_back_from_the_folder(tmp_path):
    cfg = CampaignConfig(**SMALL)
    _run(cfg, tmp_path / "c", workers=1)
    assert load_config(tmp_path / "c") == cfg


def test_one_worker_runs_the_cells_in_this_process(tmp_path, monkeypatch):
    """workers=1: no process pool (a debugger's breakpoint in a cell is reached)."""
    here = []
    real = engine.run_cells

    def spy(cfg, keys):
        here.append(os.getpid())
        return real(cfg, keys)

    monkeypatch.setattr(engine, "run_cells", spy)
    info = _run(CampaignConfig(**SMALL), tmp_path / "c", workers=1)
    assert info["complete"] and here and set(here) == {os.getpid()}


def test_an_unknown_number_of_cores_runs_one_worker(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    info = _run(CampaignConfig(**SMALL), tmp_path / "c")
    assert info["complete"] and info["run_now"] == 2


def test_a_small_campaign_is_cut_into_chunks_of_one_cell(tmp_path):
    """The default chunk: about eight per worker, at most eight cells; two cells on one
    worker are two chunks, so stopping after one chunk has run one cell."""
    cfg = CampaignConfig(**SMALL)
    info = _run(cfg, tmp_path / "c", workers=1, stop_after=1)
    assert info["run_now"] == 1 and not info["complete"]
    info = _run(cfg, tmp_path / "c", workers=1)  # and it resumes from there
    assert info["run_now"] == 1 and info["found_done"] == 1 and info["complete"]


def test_a_campaign_closes_its_lock_when_it_ends(tmp_path):
    """No file handle left open for the garbage collector (a ResourceWarning)."""
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        _run(CampaignConfig(**SMALL), tmp_path / "c", workers=1)
        gc.collect()
    leaks = [str(w.message) for w in seen if issubclass(w.category, ResourceWarning)
             and LOCK in str(w.message)]
    assert leaks == []


def _disk_full(monkeypatch):
    def full(*a, **k):
        raise OSError(28, "No space left on device")

    import cranectl._io

    monkeypatch.setattr(cranectl._io, "atomic_write", full)


def test_a_campaign_that_cannot_start_removes_the_folder_it_made(tmp_path, monkeypatch):
    _disk_full(monkeypatch)
    with pytest.raises(OSError, match="No space left"):
        _run(CampaignConfig(**SMALL), tmp_path / "new" / "c", workers=1)
    assert not (tmp_path / "new" / "c").exists()


def test_a_campaign_that_cannot_start_keeps_the_users_empty_folder(tmp_path, monkeypatch):
    (tmp_path / "mine").mkdir()
    _disk_full(monkeypatch)
    with pytest.raises(OSError, match="No space left"):
        _run(CampaignConfig(**SMALL), tmp_path / "mine", workers=1)
    assert (tmp_path / "mine").is_dir() and list((tmp_path / "mine").iterdir()) == []
    assert not (tmp_path / "mine" / CONFIG).exists()


class _Timed(PD):
    """PD that records a compute time per call, as MPC records its solve times: 1 ms and
    3 ms in turn."""

    compiled_form = None  # the per-sample loop calls it

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.solve_times = []

    def __call__(self, t, x, ref):
        self.solve_times.append(1e-3 if len(self.solve_times) % 2 == 0 else 3e-3)
        return super().__call__(t, x, ref)


def test_the_compute_time_per_sample_of_a_controller_that_records_it(monkeypatch):
    monkeypatch.setitem(registry.REGISTRY, "timed-pd",
                        registry.Entry(lambda o: _Timed(o["kp"], o["kd"], ts=o["ts"]), "test"))
    cfg = CampaignConfig(**{**SMALL, "controllers": ("timed-pd",), "reference": "timed-pd"})
    row = run_cell(cfg, cfg.cells()[0])
    assert row["compiled"] == 0.0
    assert row["ctrl_ms_per_sample"] == pytest.approx(2.0, rel=0.01)  # their mean, in ms
    plain = run_cell(CampaignConfig(**SMALL), (0, "p2p-stop", "pd"))
    assert math.isnan(plain["ctrl_ms_per_sample"])  # a controller that records none
