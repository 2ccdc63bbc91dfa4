"""The judging of the chapter's claims and targets on constructed cases: metrics built
so that the right verdict is known by construction, on both sides of every threshold
and at the threshold itself, and results built so that their metrics are known."""

import math

import numpy as np
import pytest

from cranectl.experiments.judging import (all_metrics, baseline_key, judge, run_metrics,
                                          settle_time, targets, tracking_ratios)
from cranectl.experiments.setup import quick_setup
from cranectl.sim import SimResult

SETUP = quick_setup()  # anti-swing scales 0.5, 1, 2
RD = "lambda"
NAN = float("nan")


def _row(e=1.0, peak=1.0, status="ok"):
    d = {"status": status, "t_end": 100.0, "settle_time_s": 1.0, "residual_swing_deg": 0.1,
         "whole.peak_alpha_deg": peak, "whole.peak_beta_deg": peak}
    for win in ("lap", "common", "first"):
        for ax in ("x_w", "y_w", "R"):
            d[f"{win}.rms_e_{ax}"] = e
    return d


def _metrics():
    keys = ["pd", "pd+as", "fcmac42", "fcmac42+as", "pid+as", "pid+as*0.5", "fcmac42+as*0.5",
            "pid+as*2", "fcmac42+as*2"]
    m = {f"{RD}/{k}": _row() for k in keys}
    for role in ("tracking", "swing", "model"):
        m[baseline_key(RD, role)] = _row()
    return m


def _verdict(m, claim):
    return judge(m, RD, SETUP)[claim - 1]


def _swing(m, fa, fb, pa, pb):
    """Peak-swing ratios (anti-swing on / off) of PD + FCMAC (fa, fb) and PD (pa, pb) on
    alpha and beta: the off runs swing 3 deg, the on runs ratio * 3 deg."""
    for k in ("fcmac42", "pd"):
        m[f"{RD}/{k}"].update({"whole.peak_alpha_deg": 3.0, "whole.peak_beta_deg": 3.0})
    m[f"{RD}/fcmac42+as"].update({"whole.peak_alpha_deg": 3.0 * fa, "whole.peak_beta_deg": 3.0 * fb})
    m[f"{RD}/pd+as"].update({"whole.peak_alpha_deg": 3.0 * pa, "whole.peak_beta_deg": 3.0 * pb})
    return m


# ---- claim 1: the anti-swing decreases the swing a lot ---------------------------------

@pytest.mark.parametrize("ratios, want", [
    ((0.1, 0.2, 0.3, 0.3), "holds"),
    ((1 / 3, 1 / 3, 1 / 3, 1 / 3), "holds"),  # at the threshold: <= 1/3
    ((0.1, 0.2, 0.3, 0.34), "partly"),  # one ratio above 1/3
    ((0.9, 0.9, 0.9, 2 / 3), "partly"),  # every one < 1, the smallest exactly 2/3
    ((0.9, 0.9, 0.9, 0.7), "does not hold"),  # none at or below 2/3
    ((0.1, 0.1, 0.1, 1.0), "does not hold"),  # one ratio not < 1
    ((1.2, 0.5, 0.5, 0.5), "does not hold"),  # the anti-swing made one swing worse
])
def test_claim_1_on_constructed_peak_swing_ratios(ratios, want):
    c = _verdict(_swing(_metrics(), *ratios), 1)
    assert c["verdict"] == want
    got = [c["values"][k] for k in ("fcmac_alpha", "fcmac_beta", "pd_alpha", "pd_beta")]
    np.testing.assert_allclose(got, ratios, rtol=1e-12)


def test_claim_1_with_a_swing_free_off_run_has_no_ratio_and_does_not_hold():
    m = _swing(_metrics(), 0.1, 0.1, 0.1, 0.1)
    m[f"{RD}/pd"]["whole.peak_beta_deg"] = 0.0  # nothing to divide by
    c = _verdict(m, 1)
    assert math.isnan(c["values"]["pd_beta"]) and c["verdict"] == "does not hold"


def _stated(text, label, unit=""):
    """The number printed after ``label`` in ``text`` (followed by ``unit``)."""
    import re

    m = re.search(re.escape(label) + r" ([-+]?\d+(?:\.\d+)?)" + re.escape(unit), text)
    assert m, (label, text)
    return float(m.group(1))


def test_claim_1_evidence_states_each_ratio():
    c = _verdict(_swing(_metrics(), 0.1, 0.25, 0.5, 0.75), 1)
    for k, x in c["values"].items():
        assert _stated(c["evidence"], k) == pytest.approx(x, abs=0.005), k


# ---- claim 2 and the tracking rule ------------------------------------------------------

def _tracking(m, main, base=(1.0, 1.0, 1.0), win="lap"):
    for ax, a, b in zip(("x_w", "y_w", "R"), main, base):
        m[f"{RD}/fcmac42+as"][f"{win}.rms_e_{ax}"] = a
        m[baseline_key(RD, "tracking")][f"{win}.rms_e_{ax}"] = b
    return m


@pytest.mark.parametrize("main, want", [
    ((0.2, 0.2, 0.2), "holds"),
    ((0.4, 0.4, 0.4), "holds"),  # at the threshold: <= 1/5 of the baseline's 2.0
    ((0.2, 0.2, 0.42), "partly"),
    ((4.0, 4.0, 1.98), "partly"),  # one axis better than the baseline
    ((2.0, 2.0, 2.0), "does not hold"),  # as good as the baseline is not better
    ((NAN, 0.2, 0.2), "partly"),  # an axis without a number cannot hold
])
def test_claim_2_on_constructed_error_ratios(main, want):
    c = _verdict(_tracking(_metrics(), main, base=(2.0, 2.0, 2.0)), 2)
    assert c["verdict"] == want
    assert c["window"] == "last lap"
    for ax, a in zip(("x_w", "y_w", "R"), main):
        v = c["values"][ax]
        assert (math.isnan(v) and math.isnan(a)) or v == pytest.approx(a / 2.0)


def test_claim_2_uses_the_common_window_when_the_main_run_stopped_early():
    m = _tracking(_metrics(), (5.0, 5.0, 5.0))  # the last lap says: does not hold
    m = _tracking(m, (0.1, 0.1, 0.1), win="common")  # the time both ran: holds
    m[f"{RD}/fcmac42+as"]["status"] = "diverged at 30 s"
    c = _verdict(m, 2)
    assert c["window"] == "common window" and c["verdict"] == "holds"
    assert c["evidence"].startswith("common window")
    for ax in ("x_w", "y_w", "R"):
        assert _stated(c["evidence"], ax) == pytest.approx(0.1, abs=5e-4)


def test_claim_2_names_a_tracking_baseline_that_stopped_early():
    m = _metrics()
    m[baseline_key(RD, "tracking")]["status"] = "diverged at 12 s"
    r, window, note = tracking_ratios(m, RD)
    assert window == "common window" and note == " (tracking baseline diverged at 12 s)"
    assert _verdict(m, 2)["evidence"].endswith(note)
    m = _metrics()
    assert tracking_ratios(m, RD)[1:] == ("last lap", "")


# ---- claim 3: the improvement is smaller in alpha than in beta -------------------------

@pytest.mark.parametrize("fa, fb, want", [
    (0.5, 0.2, "holds"),  # reductions 0.5 < 0.8
    (0.2, 0.5, "does not hold"),
    (0.4, 0.4, "does not hold"),  # equal reductions: not smaller
    (1.5, 1.2, "does not hold"),  # alpha's is smaller, but beta was not reduced at all
    (1.1, 1.0, "does not hold"),  # beta's reduction is exactly 0
])
def test_claim_3_on_constructed_reductions(fa, fb, want):
    c = _verdict(_swing(_metrics(), fa, fb, 0.5, 0.5), 3)
    assert c["verdict"] == want
    assert c["values"]["reduction_alpha"] == pytest.approx(1 - fa)
    assert c["values"]["reduction_beta"] == pytest.approx(1 - fb)


def test_claim_3_evidence_and_a_missing_ratio():
    c = _verdict(_swing(_metrics(), 0.75, 0.5, 0.5, 0.5), 3)
    assert _stated(c["evidence"], "alpha") == pytest.approx(0.25, abs=0.005)
    assert _stated(c["evidence"], "beta") == pytest.approx(0.50, abs=0.005)
    c = _verdict(_swing(_metrics(), 1.25, 0.5, 0.5, 0.5), 3)  # alpha made worse: negative
    assert _stated(c["evidence"], "alpha") == pytest.approx(-0.25, abs=0.005)
    m = _swing(_metrics(), 0.5, 0.2, 0.5, 0.5)
    m[f"{RD}/fcmac42"]["whole.peak_alpha_deg"] = 0.0
    assert _verdict(m, 3)["verdict"] == "does not hold"


# ---- claim 4: PID faster with small coupling, worse with large -------------------------

def _planar(m, key, win, e):
    """Set the run's planar error over ``win`` to ``e`` (x_w 0.6 e, y_w 0.8 e)."""
    m[f"{RD}/{key}"][f"{win}.rms_e_x_w"] = 0.6 * e
    m[f"{RD}/{key}"][f"{win}.rms_e_y_w"] = 0.8 * e
    return m


@pytest.mark.parametrize("f_pid, f_fc, e_pid, e_fc, want", [
    (0.01, 0.02, 0.03, 0.02, "holds"),
    (0.03, 0.02, 0.03, 0.02, "partly"),  # worse with large coupling only
    (0.01, 0.02, 0.01, 0.02, "partly"),  # faster with small coupling only
    (0.03, 0.02, 0.01, 0.02, "does not hold"),
    (0.02, 0.02, 0.02, 0.02, "does not hold"),  # ties are neither faster nor worse
    (0.01, NAN, NAN, 0.02, "holds"),  # FCMAC lost with small coupling, PID with large
    (NAN, 0.02, 0.03, NAN, "does not hold"),  # the run judged has no number
])
def test_claim_4_on_constructed_planar_errors(f_pid, f_fc, e_pid, e_fc, want):
    m = _metrics()
    _planar(m, "pid+as*0.5", "first", f_pid)
    _planar(m, "fcmac42+as*0.5", "first", f_fc)
    _planar(m, "pid+as*2", "lap", e_pid)
    _planar(m, "fcmac42+as*2", "lap", e_fc)
    c = _verdict(m, 4)
    assert c["verdict"] == want
    v = c["values"]
    for k, want_v in (("first_lap_err_pid_small", f_pid), ("first_lap_err_fcmac_small", f_fc),
                      ("lap_err_pid_large", e_pid), ("lap_err_fcmac_large", e_fc)):
        assert (math.isnan(v[k]) and math.isnan(want_v)) or v[k] == pytest.approx(want_v)
    assert (v["small_scale"], v["large_scale"]) == (0.5, 2.0)


def test_claim_4_reads_the_smallest_and_largest_scale_and_states_mm():
    m = _metrics()
    m[f"{RD}/pid+as*0.5"]["settle_time_s"] = 3.0
    m[f"{RD}/fcmac42+as*0.5"]["settle_time_s"] = 7.0
    _planar(m, "pid+as*0.5", "first", 0.010)
    _planar(m, "fcmac42+as*0.5", "first", 0.020)
    _planar(m, "pid+as*2", "lap", 0.040)
    _planar(m, "fcmac42+as*2", "lap", 0.030)
    c = _verdict(m, 4)
    assert c["values"]["settle_pid_small"] == 3.0 and c["values"]["settle_fcmac_small"] == 7.0
    first, last = c["evidence"].split(";")  # first lap at the small scale, then the last
    assert "x0.5" in first and "x2" in last
    assert _stated(first, "PID", " mm") == pytest.approx(10.0, abs=0.05)
    assert _stated(first, "FCMAC", " mm") == pytest.approx(20.0, abs=0.05)
    assert _stated(last, "PID", " mm") == pytest.approx(40.0, abs=0.05)
    assert _stated(last, "FCMAC", " mm") == pytest.approx(30.0, abs=0.05)
    assert "x0.5" in c["rule"] and "x2" in c["rule"]


# ---- targets ---------------------------------------------------------------------------

E = 2.0 ** -8  # m, the main run's error: binary-exact, so that the thresholds are met exactly


def _targets_case():
    m = {f"{RD}/fcmac42+as": _row(e=E, peak=0.3),
         baseline_key(RD, "tracking"): _row(e=5 * E, peak=7.0),  # ratio exactly 1/5
         baseline_key(RD, "swing"): _row(e=0.01, peak=0.9),
         baseline_key(RD, "model"): _row(e=E / 2, peak=0.3)}  # exactly 2x the model's
    m[baseline_key(RD, "model")]["lap.rms_e_R"] = 0.0035  # R: 0.5 mm above the model's
    m[baseline_key(RD, "model")]["common.rms_e_R"] = 0.0035
    return m


def _met(m):
    return [t["met"] for t in targets(m, RD)]


def test_targets_at_their_thresholds_are_met_and_past_them_are_not():
    m = _targets_case()
    # tracking: x_w at exactly 1/5 of the tracking baseline and 2x the model baseline
    assert _met(m) == [True] * 6
    main, model = m[f"{RD}/fcmac42+as"], m[baseline_key(RD, "model")]
    assert tracking_ratios(m, RD)[0]["x_w"] == 0.2
    main["lap.rms_e_x_w"] = E * (1 + 1e-9)  # past 2x the model baseline (and past 1/5)
    assert _met(m)[0] is False
    model["lap.rms_e_x_w"] = E  # within 2x the model's, still past 1/5 of the tracking one
    assert _met(m)[0] is False
    model["lap.rms_e_x_w"] = E / 2
    main["lap.rms_e_x_w"] = E
    # R: within 1 mm of the model baseline, at exactly 1 mm
    main["lap.rms_e_R"], model["lap.rms_e_R"] = 1e-3, 0.0
    assert _met(m)[2] is True
    main["lap.rms_e_R"] = 1.01e-3
    assert _met(m)[2] is False
    main["lap.rms_e_R"] = E
    model["lap.rms_e_R"] = 0.0035
    # peak swing: exactly 1/3 of the swing baseline and equal to the model's is met
    main["whole.peak_alpha_deg"] = main["whole.peak_beta_deg"] = 0.3
    assert _met(m)[3] is True
    model["whole.peak_alpha_deg"] = model["whole.peak_beta_deg"] = 0.29  # swings less
    assert _met(m)[3] is False
    model["whole.peak_alpha_deg"] = 0.3  # its larger angle counts
    assert _met(m)[3] is True
    model["whole.peak_beta_deg"] = 0.3
    main["whole.peak_beta_deg"] = 0.31  # the larger angle counts
    assert _met(m)[3] is False
    main["whole.peak_beta_deg"] = 0.3
    # residual swing: strictly below 0.5 deg
    main["residual_swing_deg"] = 0.5
    assert _met(m)[4] is False
    main["residual_swing_deg"] = 0.49
    assert _met(m) == [True] * 6
    main["residual_swing_deg"] = NAN
    assert _met(m)[4] is False


def test_targets_of_a_run_that_stopped_early_use_the_common_window():
    m = _targets_case()
    main = m[f"{RD}/fcmac42+as"]
    main["status"] = "diverged at 20 s"
    for ax in ("x_w", "y_w", "R"):
        main[f"lap.rms_e_{ax}"] = NAN  # what run_metrics gives a run without a last lap
    t = targets(m, RD)
    assert "over the common window" in t[0]["target"]
    assert [x["met"] for x in t] == [True, True, True, True, True, False]
    assert t[0]["values"]["main_mm"] == pytest.approx(1e3 * E)
    assert t[0]["values"]["ratio_to_tracking_baseline"] == pytest.approx(0.2)
    assert t[-1]["values"] == {"t_end": 100.0}


# ---- metrics of constructed results ----------------------------------------------------

def _result(t_end, status="ok", dt=0.1, e_x=None, swing=0.0):
    t = np.arange(0.0, t_end + dt / 2, dt)
    ch = {k: np.zeros(len(t)) for k in ("x_w", "y_w", "R", "x_w_ref", "y_w_ref", "R_ref",
                                         "alpha", "beta", "F_x", "F_y", "F_R", "sat_x",
                                         "sat_y", "sat_R")}
    if e_x is not None:
        ch["x_w"] = e_x(t)
    ch["alpha"][:] = swing
    return SimResult(t, ch, {}, {}, status)


def test_settle_time_is_the_sample_after_the_last_one_outside_the_band():
    r = _result(10.0, e_x=lambda t: np.where(t < 3.0, 0.05, 0.01))
    assert settle_time(r, 9.0, band=0.02) == pytest.approx(3.0)
    # at the band counts as outside
    r = _result(10.0, e_x=lambda t: np.where(t < 3.0, 0.02, 0.0))
    assert settle_time(r, 9.0, band=0.02) == pytest.approx(3.0)
    assert settle_time(r, 9.0, band=0.021) == 0.0  # never outside
    # still outside at t_end, or a run that stopped early, never settles
    r = _result(10.0, e_x=lambda t: np.where(t < 8.0, 0.0, 0.05))
    assert settle_time(r, 9.0, band=0.02) == math.inf
    assert settle_time(r, 7.5, band=0.02) == 0.0  # only up to t_end
    r = _result(10.0, status="diverged at 10 s")
    assert settle_time(r, 9.0, band=0.02) == math.inf
    assert settle_time(_result(10.0), 0.0, band=0.02) == math.inf  # an empty window


def test_run_metrics_windows_residual_swing_and_a_diverged_run():
    s = SETUP
    ref = s.reference()
    t0, t1 = s.last_lap()
    T = s.duration
    # a 2 mm x error inside the last lap only, and a swing that decays to 0.1 deg
    t_res = ref.t_stop + s.residual_after
    r = _result(T, e_x=lambda t: np.where((t >= t0) & (t < t1), 0.002, 0.0))
    r.channels["alpha"][:] = np.where(r.time < t_res, np.radians(3.0), np.radians(0.1))
    m = run_metrics(r, s, t_common=T)
    assert m["lap.rms_e_x_w"] == pytest.approx(0.002)
    assert m["whole.rms_e_x_w"] < 0.002 and m["first.rms_e_x_w"] <= 0.002
    assert m["residual_swing_deg"] == pytest.approx(0.1)
    assert m["whole.peak_alpha_deg"] == pytest.approx(3.0)
    mc = run_metrics(r, s, t_common=t1)  # the common window [0, t1): the lap and before
    n_lap = np.count_nonzero((r.time >= t0) & (r.time < t1))
    n_all = np.count_nonzero(r.time < t1)
    assert mc["t_common"] == t1
    assert mc["common.rms_e_x_w"] == pytest.approx(0.002 * math.sqrt(n_lap / n_all))
    assert m["status"] == "ok" and m["t_end"] == r.time[-1]
    # diverged before the last lap ends: no lap numbers, no residual swing
    d = run_metrics(_result(t1 - 1.0, status="diverged at 5 s"), s)
    assert math.isnan(d["lap.rms_e_x_w"]) and math.isnan(d["residual_swing_deg"])
    assert d["settle_time_s"] == math.inf and "t_common" not in d
    assert math.isfinite(d["whole.rms_e_x_w"])
    # diverged exactly at the end of the last lap [t0, t1): its lap is complete
    tt = np.append(np.arange(0.0, t1, 0.1), t1)
    d = run_metrics(SimResult(tt, {k: v[:len(tt)] for k, v in _result(T).channels.items()}
                              | {"x_w": np.full(len(tt), 0.002)}, {}, {}, "diverged at t1"), s)
    assert d["lap.rms_e_x_w"] == pytest.approx(0.002)
    # diverged after the last lap: its lap numbers stand
    d = run_metrics(_result(t1 + 0.5, status="diverged at 7 s", e_x=lambda t: 0.002 + 0 * t), s)
    assert d["lap.rms_e_x_w"] == pytest.approx(0.002) and math.isnan(d["residual_swing_deg"])


def test_all_metrics_compare_a_reading_over_the_time_every_run_and_baseline_ran():
    s = quick_setup(readings=("faithful", "lambda"))
    T = s.duration
    runs = {"faithful/pd": (None, _result(T)), "faithful/fcmac42+as": (None, _result(T)),
            "lambda/pd": (None, _result(T)),
            "lambda/pd+as": (None, _result(4.0, status="diverged at 4 s")),  # a baseline
            "lambda/fcmac42": (None, _result(T)), "lambda/lqr+i": (None, _result(T))}
    m = all_metrics(runs, s)
    # the tracking baseline (lambda/pd+as) stopped at 4 s: every reading's common window
    assert m["faithful/pd"]["t_common"] == pytest.approx(4.0)
    assert m["lambda/fcmac42"]["t_common"] == pytest.approx(4.0)
    for rd in ("faithful", "lambda"):
        for role in ("tracking", "swing", "model"):
            assert baseline_key(rd, role) in m
    assert m[baseline_key("faithful", "tracking")]["status"] == "diverged at 4 s"
    assert set(m) == set(runs) | {baseline_key(rd, role) for rd in ("faithful", "lambda")
                                  for role in ("tracking", "swing", "model")}
    # without the diverged baseline, each reading's window is its own runs' end
    runs["lambda/pd+as"] = (None, _result(T))
    runs["faithful/pd"] = (None, _result(6.0, status="diverged at 6 s"))
    m = all_metrics(runs, s)
    assert m["faithful/fcmac42+as"]["t_common"] == pytest.approx(6.0)
    assert m["lambda/pd"]["t_common"] == pytest.approx(runs["lambda/pd"][1].time[-1])


def test_each_target_states_the_threshold_it_applies():
    """The target's text gives the numbers at which its verdict flips (checked on the
    constructed cases above): 1/5 of the tracking baseline, 2x the model baseline, 1 mm
    on R, 1/3 of the swing baseline, 0.5 deg of residual swing."""
    import re

    t = [x["target"] for x in targets(_targets_case(), RD)]
    assert re.search(r"<= 1/5 of the tracking baseline and <= 2x the model baseline", t[0])
    assert re.search(r"<= 1/5 of the tracking baseline and within 1 mm of the model", t[2])
    assert "1/3 of the swing baseline" in t[3] and "< 0.5 deg" in t[4]
    c = judge(_metrics(), RD, SETUP)
    assert "every ratio <= 1/5" in c[1]["rule"] and "<= 1/3" in c[0]["rule"]
