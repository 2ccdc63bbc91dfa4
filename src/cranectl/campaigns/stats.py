"""Statistics of a paired campaign: per-controller quantiles and paired differences
against a reference controller, with bootstrap confidence intervals and the Wilcoxon
signed-rank test (SciPy).

For a controller c, a manoeuvre and a metric, the paired differences are
d_i = metric(c, sample i) - metric(reference, sample i) over the samples both ran with
finite values (a diverged run's final error and a run that never settles are infinite:
such pairs are counted, not differenced). Every metric is "smaller is better", so
d < 0 means c did better on that sample.

- the median of d with a percentile bootstrap interval (``n_boot`` resamples of the
  samples with replacement, a fixed seed so that the summary is reproducible);
- the Wilcoxon signed-rank test of "the differences are symmetric about 0"
  (``scipy.stats.wilcoxon``, two-sided; zero differences dropped, as Wilcoxon did;
  no p-value with fewer than 6 non-zero differences);
- the fraction of samples where c did better (d < 0).
"""

from __future__ import annotations

import math

import numpy as np


def quantiles(values, qs=(50, 90)) -> list[float]:
    """Empirical quantiles (the inverse of the empirical distribution function: always a
    value that occurred, so an infinite settling time counts as the largest), NaNs
    dropped."""
    v = np.asarray([x for x in values if not math.isnan(x)], float)
    if v.size == 0:
        return [math.nan for _ in qs]
    return [float(np.percentile(v, q, method="inverted_cdf")) for q in qs]


def bootstrap_median_ci(d, n_boot: int = 2000, level: float = 0.95, seed: int = 0):
    """Percentile bootstrap interval of the median of ``d``."""
    d = np.asarray(d, float)
    if d.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, d.size, (n_boot, d.size))
    meds = np.median(d[idx], axis=1)
    a = (1 - level) / 2
    return float(np.quantile(meds, a)), float(np.quantile(meds, 1 - a))


def wilcoxon_p(d) -> float:
    from scipy.stats import wilcoxon

    d = np.asarray(d, float)
    nz = d[d != 0]
    if nz.size < 6:
        return math.nan
    return float(wilcoxon(nz, zero_method="wilcox", alternative="two-sided").pvalue)


def paired(rows, controller: str, reference: str, manoeuvre: str, metric: str,
           n_boot: int = 2000, seed: int = 0) -> dict:
    """Paired comparison of ``controller`` against ``reference`` (see the module doc)."""
    a = {r["sample"]: r[metric] for r in rows
         if r["controller"] == controller and r["manoeuvre"] == manoeuvre}
    b = {r["sample"]: r[metric] for r in rows
         if r["controller"] == reference and r["manoeuvre"] == manoeuvre}
    common = sorted(set(a) & set(b))
    pairs = [(a[i], b[i]) for i in common]
    fin = [(x, y) for x, y in pairs if math.isfinite(x) and math.isfinite(y)]
    d = np.array([x - y for x, y in fin])
    lo, hi = bootstrap_median_ci(d, n_boot=n_boot, seed=seed)
    return {"n": len(fin), "n_pairs": len(pairs), "n_nonfinite": len(pairs) - len(fin),
            "median_diff": float(np.median(d)) if d.size else math.nan,
            "ci_lo": lo, "ci_hi": hi, "p_wilcoxon": wilcoxon_p(d),
            "better_frac": float(np.mean(d < 0)) if d.size else math.nan}
