"""The judging's smaller rules: the claims numbered as the chapter numbers them, and a
tracking target that needs the model baseline too."""

import math

from cranectl.experiments.judging import CLAIMS, baseline_key, judge, targets
from tests.experiments.test_judging import RD, SETUP, _metrics, _targets_case


def test_the_claims_are_numbered_as_the_chapter_numbers_them():
    verdicts = judge(_metrics(), RD, SETUP)
    assert [v["claim"] for v in verdicts] == list(range(1, len(verdicts) + 1))
    assert all(v["text"] == CLAIMS[v["claim"]] for v in verdicts)


def test_a_tracking_target_within_the_ratio_but_past_the_model_baseline_is_not_met():
    m = _targets_case()
    model = m[baseline_key(RD, "model")]
    assert targets(m, RD)[0]["met"]  # x_w: 1/5 of the tracking baseline, 2x the model's
    model["lap.rms_e_x_w"] = model["lap.rms_e_x_w"] * 0.99  # now past 2x the model's
    assert targets(m, RD)[0]["met"] is False
    model["lap.rms_e_x_w"] = math.nan  # no model baseline: not met either
    assert targets(m, RD)[0]["met"] is False
