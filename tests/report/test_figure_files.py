"""Figures are written with savefig's tight crop: the box measured by save_figure gives
savefig(bbox_inches="tight")'s bytes."""

import numpy as np
import pytest

from cranectl.control import PD, AntiSwingPID, Composite
from cranectl.plant import CraneModel
from cranectl.reference import Circle
from cranectl.report import chapter_report, figures
from cranectl.sim import simulate


def _savefig_tight(fig, path, dpi=120):
    fig.savefig(path, format="png", dpi=dpi, bbox_inches="tight")
    figures._plt().close(fig)
    return path


@pytest.fixture(scope="module")
def run():
    return simulate(CraneModel("chapter"), Composite(PD(), AntiSwingPID()), Circle(), 20.0)


def _log_legend(res, path, title):
    plt = figures._plt()
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    ax[0].semilogy(res.time, np.abs(res["x_w"] - res["x_w_ref"]) + 1e-6, label="e_x")
    ax[0].legend(fontsize=7, ncol=2)
    ax[1].plot(res.time, res["F_x"])
    chapter_report._finish(fig, path, title)


@pytest.mark.parametrize("draw", [chapter_report.fig_positions, chapter_report.fig_angles,
                                  chapter_report.fig_forces, _log_legend])
def test_saved_figure_is_savefigs_tight_crop(run, tmp_path, monkeypatch, draw):
    draw(run, tmp_path / "ours.png", "a title")
    monkeypatch.setattr(chapter_report, "save_figure", _savefig_tight)
    draw(run, tmp_path / "savefig.png", "a title")
    assert (tmp_path / "ours.png").read_bytes() == (tmp_path / "savefig.png").read_bytes()
