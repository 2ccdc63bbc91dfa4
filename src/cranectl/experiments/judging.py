"""Judging the chapter's claims: the metrics of every run, one verdict per claim with
the numbers it follows from and its rule, and the targets.

Every rule is stated in the verdict it produces (``rule``), so that a reader can check
it against the numbers (``values``)."""

from __future__ import annotations

import math

import numpy as np

from ..metrics import residual_swing, summary
from .runs import ROLES, scaled_key
from .setup import ChapterSetup

MAIN, NO_AS, PID_AS = ROLES["main"], ROLES["no_antiswing"], ROLES["pid"]
PD_, PD_AS = ROLES["pd"], ROLES["pd_antiswing"]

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
    for rd in setup.readings:
        keys = [k for k in runs if k.startswith(rd + "/")]
        t_common = min(float(runs[k][1].time[-1]) for k in keys)
        for k in keys:
            out[k] = run_metrics(runs[k][1], setup, t_common)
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
    g = lambda k, key: m[f"{reading}/{k}"][key]  # noqa: E731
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

    # 2: RMS error of PD + FCMAC + AS against PD + AS (same PD gains) over the last lap,
    # or, where either run stopped early, over the time both ran
    r2 = {}
    window = "last lap"
    a, b = runs_ok(m, reading, MAIN), runs_ok(m, reading, PD_AS)
    for ax in ("x_w", "y_w", "R"):
        if a and b:
            r2[ax] = _ratio(g(MAIN, f"lap.rms_e_{ax}"), g(PD_AS, f"lap.rms_e_{ax}"))
        else:
            window = "common window"
            r2[ax] = _ratio(g(MAIN, f"common.rms_e_{ax}"), g(PD_AS, f"common.rms_e_{ax}"))
    fin = [x for x in r2.values() if math.isfinite(x)]
    if fin and len(fin) == 3 and all(x <= 0.2 for x in fin):
        v = "holds"
    elif any(x < 1 for x in fin):
        v = "partly"
    else:
        v = "does not hold"
    note = ""
    if a and not b:
        note = " (PD + anti-swing " + m[f"{reading}/{PD_AS}"]["status"] + ")"
    out.append(dict(claim=2, text=CLAIMS[2], verdict=v, values=r2, window=window,
                    rule="RMS tracking error ratio (PD+FCMAC+AS / PD+AS) per axis over the last "
                         "lap (over the time both ran if either stopped early): holds if every "
                         "ratio <= 1/5, partly if some ratio < 1, else does not hold",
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


def targets(m: dict, reading: str) -> list[dict]:
    """The issue's targets for one reading, measured."""
    g = lambda k, key: m[f"{reading}/{k}"][key]  # noqa: E731
    out = []
    keys = (MAIN, PD_, PID_AS)
    win = "lap" if all(runs_ok(m, reading, k) for k in keys) else "common"
    for ax in ("x_w", "y_w", "R"):
        fc, pd, pid = (g(k, f"{win}.rms_e_{ax}") for k in keys)
        ratio = _ratio(fc, pd)
        met = all(math.isfinite(v) for v in (fc, pd, pid)) and ratio <= 0.2 and fc <= pid
        out.append({"target": f"RMS e_{ax} over the {'last lap' if win == 'lap' else 'time all three ran'}"
                              f": PD+FCMAC+AS <= PD/5 and <= PID+AS",
                    "values": {"fcmac": fc, "pd": pd, "pid": pid, "ratio_to_pd": ratio},
                    "met": bool(met)})
    for a in ("alpha", "beta"):
        r = _ratio(g(MAIN, f"whole.peak_{a}_deg"), g(NO_AS, f"whole.peak_{a}_deg"))
        out.append({"target": f"peak {a} with anti-swing <= 1/3 of without (PD+FCMAC)",
                    "values": {"ratio": r}, "met": bool(math.isfinite(r) and r <= 1 / 3)})
    rs = g(MAIN, "residual_swing_deg")
    out.append({"target": "residual swing 5 s after the reference stops < 0.5 deg (PD+FCMAC+AS)",
                "values": {"residual_deg": rs}, "met": bool(math.isfinite(rs) and rs < 0.5)})
    return out


__all__ = ["CLAIMS", "all_metrics", "judge", "run_metrics", "runs_ok", "settle_time", "targets"]
