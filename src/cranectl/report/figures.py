"""Figures of runs: the run's figure and the writer of every figure live with the
results (:mod:`cranectl.sim.plot`, so a result plots itself without the report); the
report's own figures are in :mod:`cranectl.report.chapter_report`."""

from ..sim.plot import _plt, plot_run, save_figure

__all__ = ["_plt", "plot_run", "save_figure"]
