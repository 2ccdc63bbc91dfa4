"""Paired statistics: the differences are taken sample by sample, the bootstrap interval
covers the true shift, Wilcoxon finds a real shift and not a null one."""

import math

import numpy as np
import pytest

from cranectl.campaigns.stats import bootstrap_median_ci, paired, quantiles, wilcoxon_p


def _rows(a, b, metric="ise"):
    rows = []
    for i, (x, y) in enumerate(zip(a, b)):
        rows.append({"sample": i, "manoeuvre": "m", "controller": "c", metric: x})
        rows.append({"sample": i, "manoeuvre": "m", "controller": "ref", metric: y})
    return rows


def test_pairing_removes_the_sample_to_sample_spread():
    rng = np.random.default_rng(0)
    base = rng.lognormal(0, 1.0, 40)  # large spread between samples
    a = base - 0.05  # c is better by 0.05 on every sample
    p = paired(_rows(a, base), "c", "ref", "m", "ise")
    assert p["n"] == 40 and p["better_frac"] == 1.0
    assert p["median_diff"] == pytest.approx(-0.05)
    assert p["ci_lo"] == pytest.approx(-0.05) and p["ci_hi"] == pytest.approx(-0.05)
    assert p["p_wilcoxon"] < 1e-6
    # unpaired, the same data would not separate: the medians differ by 2 % of the spread
    assert abs(np.median(a) - np.median(base)) < 0.1 * base.std()


def test_null_shift_is_not_significant_and_ci_covers_zero():
    from scipy.stats import wilcoxon  # (a second or so to import: only where it is used)

    rng = np.random.default_rng(1)
    d = rng.normal(0, 1, 60)
    lo, hi = bootstrap_median_ci(d, seed=3)
    assert lo < 0 < hi
    assert wilcoxon_p(d) == pytest.approx(wilcoxon(d).pvalue)
    assert wilcoxon_p(d) > 0.05
    assert math.isnan(wilcoxon_p([1.0, -1.0, 0.0, 0.0]))


def test_infinite_pairs_are_counted_not_differenced():
    p = paired(_rows([1.0, math.inf, 2.0], [1.5, 1.0, math.inf]), "c", "ref", "m", "ise")
    assert p["n"] == 1 and p["n_nonfinite"] == 2 and p["median_diff"] == -0.5
    assert quantiles([1.0, 2.0, math.inf, math.nan], (50, 90)) == [2.0, math.inf]
