"""Paired Monte Carlo campaigns: many controllers over the same samples of an uncertain
crane, on a local process pool or a Dask cluster, checkpointed and resumable.

    from cranectl.campaigns import CampaignConfig, run_campaign
    cfg = CampaignConfig(controllers=("pid+antiswing", "pd+fcmac+antiswing", "zvd+pid+ff"),
                         reference="pid+antiswing", samples=50, seed=1)
    run_campaign(cfg, "campaign-out")        # run again to resume after an interruption

:mod:`.design` draws the samples and builds the manoeuvres, :mod:`.engine` runs the
cells, :mod:`.stats` compares them pairwise, :mod:`.report` writes the results, and
:mod:`.baselines` builds the baselines users pick instead (input shapers, sliding
mode, MPC) from the nominal crane.
"""

from .design import MANOEUVRES, Sample, draw_sample, manoeuvre
from .engine import (CampaignConfig, dask_executor, load_config, local_executor, results,
                     run_campaign, run_cell)

__all__ = ["MANOEUVRES", "CampaignConfig", "Sample", "dask_executor", "draw_sample",
           "load_config", "local_executor", "manoeuvre", "results", "run_campaign", "run_cell"]
