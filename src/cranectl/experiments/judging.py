"""Judging the chapter's claims: the metrics of every run, one verdict per claim with
the numbers it follows from and its rule, and the targets.

Every rule is stated in the verdict it produces (``rule``), so that a reader can check
it against the numbers (``values``).

Fixed baselines, stated once (:data:`BASELINES`): tracking is measured against PD +
the chapter's anti-swing (4.9), swing against PD + FCMAC without anti-swing, both at the
chapter's gains in the ``lambda`` reading, and the model-based LQR + integral baseline.
Every reading's claim 2 and its targets compare with these same runs by the same rule
(:func:`tracking_ratios`), so a verdict and a target cannot disagree about what
"better tracking" means."""

from __future__ import annotations

import math

import numpy as np

from ..metrics import residual_swing, summary
from .runs import ROLES, scaled_key
from .setup import ChapterSetup

MAIN, NO_AS, PID_AS = ROLES["main"], ROLES["no_antiswing"], ROLES["pid"]
PD_, PD_AS = ROLES["pd"], ROLES["pd_antiswing"]

#: The fixed baselines: role -> (run key, what it is). Every reading is compared with
#: these same runs (their metrics are repeated under ``<reading>/baseline.<role>`` with
#: that reading's common window).
BASELINES = {
    "tracking": ("lambda/pd+as", ("PD + the chapter's anti-swing (4.9), chapter gains, "
                                  "lambda reading")),
    "swing": ("lambda/fcmac42", "PD + FCMAC without anti-swing, chapter gains, lambda reading"),
    "model": ("lambda/lqr+i", "LQR with integral action (model-based)"),
}

#: The thresholds of the one tracking rule and of the swing targets.
TRACKING_RATIO = 1 / 5  # RMS error / the tracking baseline's, per axis
MODEL_FACTOR = 2.0  # x_w, y_w: RMS error / the model baseline's
MODEL_R_MARGIN = 1e-3  # m, R: RMS error - the model baseline's
SWING_RATIO = 1 / 3  # peak swing / the swing baseline's
RESIDUAL_MAX = 0.5  # deg, residual swing 5 s after the reference stops


def baseline_key(reading: str, role: str) -> str:
    """The metrics key of a fixed baseline as compared under ``reading``."""
    return f"{reading}/baseline.{role}"

# ---- metrics ---------------------------------------------------------------------------


def settle_time(res, t_end: float, band: float) -> float:
    """First time after which the planar tracking error stays below ``band`` [m] up to
    ``t_end``; inf if it never does (or the run stopped early)."""
    m = res.time < t_end
    e = np.hypot(res["x_w"] - res["x_w_ref"], res["y_w"] - res["y_w_ref"])[m]
    if not res.ok or e.size == 0 or e[-1] >= band:
        return float("inf")
    above = np.nonzero(e >= band)[0]
    return 0.0 if above.size == 0 else float(res.time[above[-1] + 1])


def all_metrics(runs: dict, setup: ChapterSetup) -> dict[str, dict]:
    """Metrics of every run; ``common.*`` are over the time every run of the same gain
    reading completed (for comparisons with a run that stopped early)."""
    out = {}
    base = [k for k, _ in BASELINES.values() if k in runs]
    for rd in setup.readings:
        keys = [k for k in runs if k.startswith(rd + "/")]
        t_common = min(float(runs[k][1].time[-1]) for k in keys + base)
        for k in keys:
            out[k] = run_metrics(runs[k][1], setup, t_common)
        for role, (k, _) in BASELINES.items():
            if k in runs:
                out[baseline_key(rd, role)] = run_metrics(runs[k][1], setup, t_common)
    return out


def run_metrics(res, setup: ChapterSetup, t_common: float | None = None) -> dict:
    ref = setup.reference()
    t0, t1 = setup.last_lap()
    whole = summary(res)
    lap = summary(res, t0, t1)
    out = {"status": res.status, "t_end": float(res.time[-1])}
    out.update({f"whole.{k}": v for k, v in whole.items()})
    out.update({f"lap.{k}": v for k, v in lap.items()})
    first = summary(res, 0.0, ref.period)
    out.update({f"first.{k}": v for k, v in first.items()})
    if t_common is not None:
        out["t_common"] = t_common
        out.update({f"common.{k}": v for k, v in summary(res, 0.0, t_common).items()})
    ok_to_end = res.ok
    out["residual_swing_deg"] = (residual_swing(res, ref.t_stop + setup.residual_after)
                                 if ok_to_end else float("nan"))
    out["settle_time_s"] = settle_time(res, ref.t_stop - setup.ramp_out, band=0.02)
    if not res.ok:  # a diverged run has no last lap to speak of
        for k in list(out):
            if k.startswith("lap.") and res.time[-1] < t1:
                out[k] = float("nan")
    return out


def runs_ok(m, reading, key) -> bool:
    return m[f"{reading}/{key}"]["status"] == "ok"


def _ratio(a, b):
    return a / b if (b and math.isfinite(a) and math.isfinite(b)) else float("nan")


# ---- the claims ------------------------------------------------------------------------

CLAIMS = {
    1: "The anti-swing controller decreases the swing angles a lot.",
    2: "PD with FCMAC compensates friction, gravity and the anti-swing coupling "
       "(steady-state error against PD alone).",
    3: "The improvement is smaller in alpha than in beta.",
    4: "PID is faster than PD + FCMAC when the anti-swing coupling is small, and worse "
       "when it is large.",
}


def judge(m: dict, reading: str, setup: ChapterSetup) -> list[dict]:
    """One verdict per claim from the metrics of one gain reading. Each verdict carries
    the numbers it follows from and the rule, so that it can be checked."""
    g = lambda k, key: m[f"{reading}/{k}"][key]
    out = []

    # 1: peak swing with anti-swing over without, for PD + FCMAC (main) and for PD
    ratios = {}
    for a in ("alpha", "beta"):
        ratios[f"fcmac_{a}"] = _ratio(g(MAIN, f"whole.peak_{a}_deg"),
                                      g(NO_AS, f"whole.peak_{a}_deg"))
        ratios[f"pd_{a}"] = _ratio(g(PD_AS, f"whole.peak_{a}_deg"), g(PD_, f"whole.peak_{a}_deg"))
    fin = [x for x in ratios.values() if math.isfinite(x)]
    if len(fin) == len(ratios) and max(fin) <= 1 / 3:
        v = "holds"
    elif len(fin) == len(ratios) and max(fin) < 1 and min(fin) <= 2 / 3:
        v = "partly"
    else:
        v = "does not hold"
    out.append(dict(claim=1, text=CLAIMS[1], verdict=v, values=ratios,
                    rule="peak swing ratio (anti-swing on / off): holds if every ratio <= 1/3, "
                         "partly if every ratio < 1 and some <= 2/3, else does not hold",
                    evidence="peak swing on/off ratios: " + ", ".join(
                        f"{k} {x:.2f}" for k, x in ratios.items())))

    # 2: RMS error of PD + FCMAC + AS against the tracking baseline (PD + the chapter's
    # anti-swing), the one tracking rule of the targets too
    r2, window, note = tracking_ratios(m, reading)
    fin = [x for x in r2.values() if math.isfinite(x)]
    if fin and len(fin) == 3 and all(x <= TRACKING_RATIO for x in fin):
        v = "holds"
    elif any(x < 1 for x in fin):
        v = "partly"
    else:
        v = "does not hold"
    out.append(dict(claim=2, text=CLAIMS[2], verdict=v, values=r2, window=window,
                    rule="RMS tracking error ratio (PD+FCMAC+AS / the tracking baseline, "
                         f"{BASELINES['tracking'][1]}) per axis over the last "
                         "lap (over the time both ran if either stopped early): holds if every "
                         f"ratio <= 1/{1 / TRACKING_RATIO:g}, partly if some ratio < 1, else "
                         "does not hold",
                    evidence=f"{window}: " + ", ".join(f"{k} {x:.3f}" for k, x in r2.items())
                    + note))

    # 3: the anti-swing reduction of peak swing is smaller in alpha than in beta
    ra, rb = ratios["fcmac_alpha"], ratios["fcmac_beta"]
    red_a, red_b = 1 - ra, 1 - rb
    if not (math.isfinite(red_a) and math.isfinite(red_b)):
        v = "does not hold"
    elif red_a < red_b and red_b > 0:
        v = "holds"
    else:
        v = "does not hold"
    out.append(dict(claim=3, text=CLAIMS[3], verdict=v,
                    values={"reduction_alpha": red_a, "reduction_beta": red_b},
                    rule="peak-swing reduction by anti-swing (1 - on/off ratio, PD+FCMAC): holds "
                         "if the alpha reduction is smaller than the beta reduction and beta's is > 0",
                    evidence=f"reduction alpha {red_a:+.2f}, beta {red_b:+.2f}"))

    # 4: small coupling -> PID faster (smaller error over the first lap, while the
    # compensator is still learning); large coupling -> PID worse over the last lap
    sc = sorted(setup.antiswing_scales)
    key = scaled_key
    lo, hi = sc[0], sc[-1]

    def planar(k, win):
        return float(np.hypot(g(k, f"{win}.rms_e_x_w"), g(k, f"{win}.rms_e_y_w")))

    f_pid, f_fc = planar(key(PID_AS, lo), "first"), planar(key(MAIN, lo), "first")
    e_pid, e_fc = planar(key(PID_AS, hi), "lap"), planar(key(MAIN, hi), "lap")
    faster = math.isfinite(f_pid) and (not math.isfinite(f_fc) or f_pid < f_fc)
    worse = math.isfinite(e_fc) and (not math.isfinite(e_pid) or e_pid > e_fc)
    v = "holds" if faster and worse else ("partly" if faster or worse else "does not hold")
    out.append(dict(claim=4, text=CLAIMS[4], verdict=v,
                    values={"first_lap_err_pid_small": f_pid, "first_lap_err_fcmac_small": f_fc,
                            "lap_err_pid_large": e_pid, "lap_err_fcmac_large": e_fc,
                            "settle_pid_small": g(key(PID_AS, lo), "settle_time_s"),
                            "settle_fcmac_small": g(key(MAIN, lo), "settle_time_s"),
                            "small_scale": lo, "large_scale": hi},
                    rule=f"small coupling (anti-swing x{lo:g}): PID faster if its planar RMS error "
                         f"over the first lap is smaller; large coupling (x{hi:g}): PID worse if "
                         f"its last-lap planar RMS error is larger; holds if both, partly if one",
                    evidence=f"first lap (x{lo:g}) PID {1e3 * f_pid:.1f} mm vs FCMAC "
                             f"{1e3 * f_fc:.1f} mm; last lap (x{hi:g}) PID {1e3 * e_pid:.1f} mm vs "
                             f"FCMAC {1e3 * e_fc:.1f} mm"))
    return out


def tracking_ratios(m: dict, reading: str) -> tuple[dict, str, str]:
    """The one tracking rule's numbers: per axis, the main run's RMS error over the
    tracking baseline's, over the last lap if both ran to the end, else over the time
    every run of the reading ran. Returns (ratios, window name, note)."""
    main, base = m[f"{reading}/{MAIN}"], m[baseline_key(reading, "tracking")]
    both = main["status"] == "ok" and base["status"] == "ok"
    win, window = ("lap", "last lap") if both else ("common", "common window")
    r = {ax: _ratio(main[f"{win}.rms_e_{ax}"], base[f"{win}.rms_e_{ax}"])
         for ax in ("x_w", "y_w", "R")}
    note = "" if base["status"] == "ok" else f" (tracking baseline {base['status']})"
    return r, window, note


def _peak(row) -> float:
    return max(row["whole.peak_alpha_deg"], row["whole.peak_beta_deg"])


def targets(m: dict, reading: str) -> list[dict]:
    """The targets for one reading, measured against the fixed baselines
    (:data:`BASELINES`) by the same rule as claim 2 (:func:`tracking_ratios`)."""
    main = m[f"{reading}/{MAIN}"]
    swing, model = m[baseline_key(reading, "swing")], m[baseline_key(reading, "model")]
    ratios, window, _ = tracking_ratios(m, reading)
    win = "lap" if window == "last lap" else "common"
    out = []
    for ax in ("x_w", "y_w", "R"):
        fc, lq = main[f"{win}.rms_e_{ax}"], model[f"{win}.rms_e_{ax}"]
        r = ratios[ax]
        if ax == "R":
            ok_model = math.isfinite(fc) and math.isfinite(lq) and fc - lq <= MODEL_R_MARGIN
            vs_model = f"within {1e3 * MODEL_R_MARGIN:g} mm of the model baseline"
        else:
            ok_model = math.isfinite(fc) and math.isfinite(lq) and fc <= MODEL_FACTOR * lq
            vs_model = f"<= {MODEL_FACTOR:g}x the model baseline"
        met = math.isfinite(r) and r <= TRACKING_RATIO and ok_model
        out.append({"target": f"RMS e_{ax} over the {window}: <= 1/{1 / TRACKING_RATIO:g} of "
                              f"the tracking baseline and {vs_model}",
                    "values": {"main_mm": 1e3 * fc, "ratio_to_tracking_baseline": r,
                               "model_mm": 1e3 * lq},
                    "met": bool(met)})
    pk, ps, pm = _peak(main), _peak(swing), _peak(model)
    r = _ratio(pk, ps)
    out.append({"target": f"peak swing <= 1/{1 / SWING_RATIO:g} of the swing baseline and <= "
                          "the model baseline's",
                "values": {"peak_deg": pk, "ratio_to_swing_baseline": r, "model_peak_deg": pm},
                "met": bool(math.isfinite(r) and r <= SWING_RATIO and pk <= pm)})
    rs = main["residual_swing_deg"]
    out.append({"target": f"residual swing 5 s after the reference stops < {RESIDUAL_MAX:g} deg",
                "values": {"residual_deg": rs},
                "met": bool(math.isfinite(rs) and rs < RESIDUAL_MAX)})
    out.append({"target": "the main run does not diverge", "values": {"t_end": main["t_end"]},
                "met": main["status"] == "ok"})
    return out


__all__ = ["BASELINES", "CLAIMS", "MODEL_FACTOR", "MODEL_R_MARGIN", "RESIDUAL_MAX",
           "SWING_RATIO", "TRACKING_RATIO", "all_metrics", "baseline_key", "judge",
           "run_metrics", "runs_ok", "settle_time", "targets", "tracking_ratios"]
