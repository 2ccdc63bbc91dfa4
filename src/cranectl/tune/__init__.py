"""Tuning a controller on the simulator: ``cranectl tune``.

A tuned controller must be robust, not lucky: the cost of a candidate is evaluated
over a stated set of scenarios (payload mass, line length, FCMAC seed), and the result
is reported over held-out scenarios the optimiser never saw. The optimiser is CMA-ES
(the ``cma`` package, ask/tell): it needs no gradients (the cost comes from nonlinear
simulations with saturation and divergence), it is robust to noise and to badly
scaled parameters, it works with a small population, and its whole state pickles, so a
run is checkpointed after every generation and resumes exactly where it stopped.
"""

from .scenarios import Manoeuvre, Scenario, scenario_grid, standard_sets
from .space import Param, Space, default_space
from .tuner import TuneSpec, evaluate, tune

__all__ = ["Manoeuvre", "Param", "Scenario", "Space", "TuneSpec", "default_space", "evaluate",
           "scenario_grid", "standard_sets", "tune"]
