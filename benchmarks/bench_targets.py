"""The targets of the tuned model-free controller, measured over held-out scenarios.

    python benchmarks/bench_targets.py [--seeds 10] [--workers 2] [--out DIR]
    python benchmarks/bench_targets.py --industrial [--seeds 3] [--trade]

Chapter preset, the chapter's circle (3 laps, 10 s ramp to rest, 15 s hold; the printed
step start; controller at 100 Hz, RK4 at h = 1 ms), over FCMAC seeds 0..N-1 x payload
{0.65, 1.3, 1.95} kg x line length R_d {0.3, 0.6, 1.0} m. None of these scenarios was
used in tuning (the tuner trains on seeds from 100 and other line lengths). Runs:

- ``tuned``: PD + FCMAC + swing damper from the committed config (``chapter-tuned``),
  its compensator seeded with the scenario's seed;
- fixed baselines: PD + the chapter's anti-swing (4.9) and PD + FCMAC without
  anti-swing, both at the chapter's gains in the lambda reading (K_p = (400, 400, 10)
  N/m, K_d = (80, 80, 10) N s/m), and LQR + integral action designed on the scenario's
  own crane and line length (it knows the plant; the model-free controllers do not).

Per scenario each target is met or not; the table gives the median and the worst value
of each metric over the scenarios, the fraction of scenarios that meet it, and whether
that fraction reaches the target's (90 % or 100 %). Nothing is tuned here.

``--industrial``: the industrial preset, the point-to-point transfer it was tuned on (60 %
of both travels in 40 s, then a 20 s hold) at payloads 7.5 / 10 / 12.5 t and lines 4.5 /
7 / 9.5 m (not the tuner's training payloads and lines) with the committed
``industrial-tuned`` config, against PD with the nominal payload's weight as feed-forward
(the same prior knowledge the tuned config's line network starts from), at the tuned
position gains (``pd``, the verdict's baseline) and at the untuned starting gains of
``industrial-base`` (``pd-base``, shown for comparison). Targets: RMS tracking <= 1/5 of
PD's on each axis and peak swing <= 1/2 of PD's.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

PAYLOADS = (0.65, 1.3, 1.95)  # kg
LINES = (0.3, 0.6, 1.0)  # m
LAMBDA = {"kp": (400.0, 400.0, 10.0), "kd": (80.0, 80.0, 10.0), "ki": (20.0, 20.0, 1.0)}


class FromConfig:
    """A picklable controller factory: the config with the scenario's FCMAC seed."""

    def __init__(self, cfg, seed: int):
        self.cfg = replace(cfg, compensator=replace(cfg.compensator, seed=int(seed)))

    def __call__(self, ts, u_max=None):
        from cranectl.control.config import build_controller

        return build_controller(self.cfg, ts=ts, warn=False)


def row(res) -> dict:
    """Metrics of one run (windows from the job's meta)."""
    from cranectl.metrics import residual_swing, summary

    mt = res.meta
    out = {k: mt[k] for k in ("ctrl", "payload", "R_d", "fcmac_seed")}
    out["status"] = res.status
    out["t_end"] = float(res.time[-1])
    ok = res.ok
    s = summary(res, mt["t0"], mt["t1"]) if ok else {}
    w = summary(res)
    for a in ("x_w", "y_w", "R"):
        out[f"rms_{a}"] = s.get(f"rms_e_{a}", math.nan)
    out["peak_deg"] = max(w["peak_alpha_deg"], w["peak_beta_deg"]) if ok else math.nan
    out["residual_deg"] = residual_swing(res, mt["t_res"]) if ok else math.nan
    return out


def chapter_jobs(seeds, cfg):
    from cranectl.experiments.setup import ChapterSetup
    from cranectl.plant import preset
    from cranectl.sim.batch import RunSpec

    p0 = preset("chapter")
    jobs = []
    for m in PAYLOADS:
        for R in LINES:
            st = ChapterSetup(line=R)
            ref = st.reference()
            t0, t1 = st.last_lap()
            base = {"payload": m, "R_d": R, "t0": t0, "t1": t1,
                    "t_res": ref.t_stop + st.residual_after}
            common = {"params": p0.replace(M_c=m), "reference": ref, "R_d": R,
                      "duration": st.duration, "ts": st.ts, "h": st.h}
            for name, opts in (("pd+antiswing", LAMBDA), ("lqr+i", {})):
                jobs.append(RunSpec(controller=name, options=opts, seed=0,
                                    meta={**base, "ctrl": name, "fcmac_seed": -1}, **common))
            for s in seeds:
                jobs.append(RunSpec(controller="pd+fcmac", options=LAMBDA, seed=s,
                                    meta={**base, "ctrl": "pd+fcmac", "fcmac_seed": s}, **common))
                jobs.append(RunSpec(controller=FromConfig(cfg, s), seed=s,
                                    meta={**base, "ctrl": "tuned", "fcmac_seed": s}, **common))
    return jobs


def _stat(v):
    v = np.asarray(v, float)
    return (float(np.nanmedian(v)) if np.isfinite(v).any() else math.nan,
            float(np.nanmax(v)) if np.isfinite(v).any() else math.nan)


def chapter_table(rows) -> tuple[list[dict], list[dict]]:
    """Per-scenario verdicts and the summary table."""
    by = {(r["ctrl"], r["payload"], r["R_d"], r["fcmac_seed"]): r for r in rows}
    per = []
    for r in rows:
        if r["ctrl"] != "tuned":
            continue
        m, R, s = r["payload"], r["R_d"], r["fcmac_seed"]
        pdas, lqr, nas = by[("pd+antiswing", m, R, -1)], by[("lqr+i", m, R, -1)], \
            by[("pd+fcmac", m, R, s)]
        ok = r["status"] == "ok"
        d = {"payload": m, "R_d": R, "seed": s, "status": r["status"],
             "pdas_status": pdas["status"]}
        for a in ("x_w", "y_w", "R"):
            d[f"rms_{a}_mm"] = 1e3 * r[f"rms_{a}"]
            d[f"ratio_{a}_pdas"] = r[f"rms_{a}"] / pdas[f"rms_{a}"]
            if a == "R":
                d["R_minus_lqr_mm"] = 1e3 * (r["rms_R"] - lqr["rms_R"])
            else:
                d[f"ratio_{a}_lqr"] = r[f"rms_{a}"] / lqr[f"rms_{a}"]
        d["peak_deg"] = r["peak_deg"]
        d["ratio_peak_noas"] = r["peak_deg"] / nas["peak_deg"]
        d["peak_minus_lqr_deg"] = r["peak_deg"] - lqr["peak_deg"]
        d["residual_deg"] = r["residual_deg"]
        d["met_tracking"] = ok and all(d[f"ratio_{a}_pdas"] <= 0.2 for a in ("x_w", "y_w", "R")) \
            and d["ratio_x_w_lqr"] <= 2 and d["ratio_y_w_lqr"] <= 2 and d["R_minus_lqr_mm"] <= 1.0
        d["met_peak"] = ok and d["ratio_peak_noas"] <= 1 / 3 and d["peak_minus_lqr_deg"] <= 0
        d["met_residual"] = ok and d["residual_deg"] < 0.5
        per.append(d)
    n = len(per)

    def frac(pred):
        return sum(1 for d in per if pred(d)) / n if n else math.nan

    spec = [
        ("RMS e_x_w / PD+AS (chapter anti-swing)", "ratio_x_w_pdas", 0.2, "<=", 0.9),
        ("RMS e_y_w / PD+AS", "ratio_y_w_pdas", 0.2, "<=", 0.9),
        ("RMS e_R / PD+AS", "ratio_R_pdas", 0.2, "<=", 0.9),
        ("RMS e_x_w / LQR+I", "ratio_x_w_lqr", 2.0, "<=", 0.9),
        ("RMS e_y_w / LQR+I", "ratio_y_w_lqr", 2.0, "<=", 0.9),
        ("RMS e_R - LQR+I [mm]", "R_minus_lqr_mm", 1.0, "<=", 0.9),
        ("all tracking targets together", "met_tracking", None, "", 0.9),
        ("peak swing / PD+FCMAC without anti-swing", "ratio_peak_noas", 1 / 3, "<=", 0.9),
        ("peak swing - LQR+I's [deg]", "peak_minus_lqr_deg", 0.0, "<=", 0.9),
        ("both peak-swing targets together", "met_peak", None, "", 0.9),
        ("residual swing 5 s after stop [deg]", "residual_deg", 0.5, "<", 1.0),
        ("run finished (no divergence)", "status", None, "", 1.0),
    ]
    table = []
    for label, key, thr, op, need in spec:
        if key == "status":
            f = frac(lambda d: d["status"] == "ok")
            med = worst = math.nan
        elif thr is None:
            f = frac(lambda d, k=key: bool(d[k]))
            med = worst = math.nan
        else:
            vals = [d[key] if d["status"] == "ok" else math.nan for d in per]
            med, worst = _stat(vals)
            cmp = (lambda v, t=thr: v <= t) if op == "<=" else (lambda v, t=thr: v < t)
            f = frac(lambda d, k=key, c=cmp: d["status"] == "ok" and c(d[k]))
        table.append({"target": label, "threshold": "" if thr is None else f"{op} {thr:.3g}",
                      "median": med, "worst": worst, "fraction": f, "needed": need,
                      "met": bool(math.isfinite(f) and f >= need)})
    return per, table


def baselines_table(rows, controllers=("tuned", "pd+fcmac", "pd+antiswing", "lqr+i")):
    """Median and worst of each metric per controller."""
    out = []
    for c in controllers:
        rs = [r for r in rows if r["ctrl"] == c]
        d = {"controller": c, "runs": len(rs), "finished": sum(r["status"] == "ok" for r in rs)}
        for k in ("rms_x_w", "rms_y_w", "rms_R", "peak_deg", "residual_deg"):
            sc = 1e3 if k.startswith("rms") else 1.0
            d[k] = _stat([r[k] * sc for r in rs])
        out.append(d)
    return out


def _f(v, nd=3):
    return "n/a" if not (isinstance(v, float) and math.isfinite(v)) else f"{v:.{nd}g}"


def baseline_note(per) -> str:
    """Where the PD + chapter anti-swing baseline diverged its ratio is undefined (counted
    as not met above); the fractions among the scenarios where it finished."""
    bad = sorted({(d["payload"], d["R_d"]) for d in per if d["pdas_status"] != "ok"})
    if not bad:
        return ""
    fin = [d for d in per if d["pdas_status"] == "ok"]
    parts = []
    for a in ("x_w", "y_w", "R"):
        k = sum(1 for d in fin if d["status"] == "ok" and d[f"ratio_{a}_pdas"] <= 0.2)
        parts.append(f"{a} {100 * k / len(fin):.0f} %" if fin else f"{a} n/a")
    where = ", ".join(f"{m:g} kg / {R:g} m" for m, R in bad)
    return (f"\nPD + the chapter's anti-swing diverged on {len(bad)} of the 9 cranes ({where}): "
            f"there its last-lap RMS is undefined and the ratio counts as not met. Among the "
            f"{len(fin)} scenarios where it finished, RMS <= 1/5 of it: " + ", ".join(parts) + ".")


def print_chapter(table, base, n, wall, note=""):
    print(f"\n## Targets on the chapter preset ({n} held-out scenarios, {wall:.0f} s)\n")
    print("| target | threshold | median | worst | scenarios meeting it | needed | met |")
    print("|---|---|---|---|---|---|---|")
    for t in table:
        print(f"| {t['target']} | {t['threshold']} | {_f(t['median'])} | {_f(t['worst'])} | "
              f"{100 * t['fraction']:.0f} % | {100 * t['needed']:.0f} % | "
              f"{'yes' if t['met'] else 'NO'} |")
    if note:
        print(note)
    _per_controller(base, "RMS over the last lap [mm], peak and residual swing [deg]")


# ---- industrial ------------------------------------------------------------------------

IND_PAYLOADS = (7500.0, 10000.0, 12500.0)  # kg
IND_LINES = (4.5, 7.0, 9.5)  # m


def industrial_manoeuvre():
    from cranectl.tune import Manoeuvre

    return Manoeuvre(kind="p2p", duration=40.0, hold=20.0, move_fraction=0.6)


def industrial_jobs(seeds, cfg):
    from cranectl.plant import preset
    from cranectl.sim.batch import RunSpec

    p0 = preset("industrial")
    man = industrial_manoeuvre()
    from cranectl.control.config import packaged_config

    from cranectl.control.config import AdaptiveFFConfig

    def pd_of(c):  # the stated baseline: PD and the weight, nothing adaptive
        return c.replace(position=replace(c.position, kind="pd",
                                          feedforward=(0.0, 0.0, -p0.M_c * p0.g)),
                         antiswing=replace(c.antiswing, kind="none"),
                         adaptive_ff=AdaptiveFFConfig())

    pd_cfg, pd_base = pd_of(cfg), pd_of(packaged_config("industrial-base"))
    jobs = []
    for m in IND_PAYLOADS:
        for R in IND_LINES:
            p = p0.replace(M_c=m)
            ref = man.reference(p, R)
            t0, t1 = man.score_window(p, R)
            base = {"payload": m, "R_d": R, "t0": t0, "t1": t1,
                    "t_res": ref.t_stop + man.residual_after}
            common = {"params": p, "reference": ref, "R_d": R, "duration": man.length(p, R),
                      "ts": 0.01, "h": 2e-3}
            for name, c in (("pd", pd_cfg), ("pd-base", pd_base)):
                jobs.append(RunSpec(controller=FromConfig(c, 0), seed=0,
                                    meta={**base, "ctrl": name, "fcmac_seed": -1}, **common))
            for s in seeds:
                jobs.append(RunSpec(controller=FromConfig(cfg, s), seed=s,
                                    meta={**base, "ctrl": "tuned", "fcmac_seed": s}, **common))
    return jobs


def industrial_table(rows):
    by = {(r["ctrl"], r["payload"], r["R_d"]): r for r in rows if r["ctrl"].startswith("pd")}
    per = []
    for r in rows:
        if r["ctrl"] != "tuned":
            continue
        d = {"payload": r["payload"], "R_d": r["R_d"], "seed": r["fcmac_seed"],
             "status": r["status"]}
        for tag, name in (("", "pd"), ("_base", "pd-base")):
            pd = by[(name, r["payload"], r["R_d"])]
            for a in ("x_w", "y_w", "R"):
                d[f"ratio_{a}{tag}"] = r[f"rms_{a}"] / pd[f"rms_{a}"]
            d[f"ratio_peak{tag}"] = r["peak_deg"] / pd["peak_deg"]
        d["residual_deg"] = r["residual_deg"]
        per.append(d)
    spec = [("RMS e_x_w / PD (tuned gains)", "ratio_x_w", 0.2),
            ("RMS e_y_w / PD (tuned gains)", "ratio_y_w", 0.2),
            ("RMS e_R / PD (tuned gains)", "ratio_R", 0.2),
            ("peak swing / PD (tuned gains)", "ratio_peak", 0.5),
            ("for comparison: RMS e_x_w / PD (starting gains)", "ratio_x_w_base", 0.2),
            ("RMS e_y_w / PD (starting gains)", "ratio_y_w_base", 0.2),
            ("RMS e_R / PD (starting gains)", "ratio_R_base", 0.2),
            ("peak swing / PD (starting gains)", "ratio_peak_base", 0.5)]
    table = []
    for label, key, thr in spec:
        vals = [d[key] if d["status"] == "ok" else math.nan for d in per]
        med, worst = _stat(vals)
        f = sum(1 for d, v in zip(per, vals) if math.isfinite(v) and v <= thr) / len(per)
        table.append({"target": label, "threshold": f"<= {thr:g}", "median": med,
                      "worst": worst, "fraction": f, "needed": 1.0, "met": f >= 1.0})
    f = sum(d["status"] == "ok" for d in per) / len(per)
    table.append({"target": "run finished (no divergence)", "threshold": "", "median": math.nan,
                  "worst": math.nan, "fraction": f, "needed": 1.0, "met": f >= 1.0})
    return per, table


def lean_floor_deg(payload: float, R_d: float) -> float:
    """The largest lean the transfer's own acceleration asks of the payload,
    ``max_t atan(|a_ref(t)| / g)`` over x_w and y_w [deg]: a controller that tracks the
    reference accelerates the payload with it, so its peak swing is at least about this."""
    from cranectl.plant import preset

    p = preset("industrial").replace(M_c=payload)
    ref = industrial_manoeuvre().reference(p, R_d)
    t = np.arange(0.0, ref.t_stop + 1.0, 0.01)
    a = max(float(np.max(np.abs(ref(tt).qdd[:2]))) for tt in t)
    return math.degrees(math.atan(a / p.g))


def lean_note(rows) -> str:
    """What the peak-swing target asks against the lean floor of the transfer."""
    pd = [r for r in rows if r["ctrl"] == "pd" and r["status"] == "ok"]
    if not pd:
        return ""
    ratios = [lean_floor_deg(r["payload"], r["R_d"]) / r["peak_deg"] for r in pd]
    floor = lean_floor_deg(pd[0]["payload"], pd[0]["R_d"])
    return (f"\nLean floor: the transfer's largest reference acceleration leans the payload by "
            f"{floor:.3f} deg (max |a_ref| / g), which is {min(ratios):.2f} to {max(ratios):.2f} "
            f"of PD's peak swing. It assumes the payload accelerates with the reference for "
            f"long against the pendulum's period (the quasi-static lean); tracking the "
            f"reference exactly gives more (the finite-jerk profile's overshoot), and a "
            f"controller that shapes its own motion can go below it only by leaving the "
            f"reference: --trade gives the least deviation each bound costs.")


def min_deviation_mm(R_d: float, axis: int, peak_deg: float, dt: float = 0.1) -> float:
    """The least RMS deviation [mm] of the cart from the transfer's reference on ``axis``
    (0: x_w, 1: y_w) over the scoring window (start to 20 s after the stop) that keeps the
    swing within ``peak_deg``, for ANY controller: the cart's acceleration is free (no force
    limit), the pendulum linear at constant line ``R_d``
    (``theta'' = -(g theta + a) / R``), starting at rest on the reference. A quadratic
    programme over the cart's acceleration (piecewise constant, RK4-discretised at ``dt``),
    solved by casadi's IPOPT. A lower bound on what shaping one's own motion costs in
    tracking, measured against the stated reference."""
    try:
        import casadi as ca
    except ImportError:
        raise SystemExit("bench_targets --trade needs casadi: pip install 'cranectl[mpc]'") \
            from None
    from cranectl.plant import preset

    p = preset("industrial")
    ref = industrial_manoeuvre().reference(p, R_d)
    t = np.arange(0.0, ref.t_stop + 20.0 + 1e-9, dt)
    xr = np.array([ref(tt).q[axis] for tt in t])
    g, n = p.g, len(t)
    opti = ca.Opti()
    s = opti.variable(4, n)  # cart position, velocity, swing angle, its rate
    a = opti.variable(1, n - 1)

    def f(z, u):
        return ca.vertcat(z[1], u, z[3], -(g * z[2] + u) / R_d)

    for k in range(n - 1):
        z, u = s[:, k], a[k]
        k1 = f(z, u)
        k2 = f(z + dt / 2 * k1, u)
        k3 = f(z + dt / 2 * k2, u)
        k4 = f(z + dt * k3, u)
        opti.subject_to(s[:, k + 1] == z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    opti.subject_to(s[:, 0] == ca.vertcat(xr[0], 0.0, 0.0, 0.0))
    th = math.radians(peak_deg)
    opti.subject_to(opti.bounded(-th, s[2, :], th))
    e = s[0, :] - xr.reshape(1, -1)
    opti.minimize(ca.sumsqr(e))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    sol = opti.solve()
    return 1e3 * math.sqrt(float(np.mean(np.asarray(sol.value(e)).ravel() ** 2)))


def exact_tracking_peak_deg(R_d: float, axis: int) -> float:
    """The peak swing [deg] on ``axis`` of a cart that follows the transfer's reference
    exactly (the linear pendulum of :func:`min_deviation_mm` driven by ``a_ref``)."""
    from scipy.integrate import solve_ivp

    from cranectl.plant import preset

    p = preset("industrial")
    ref = industrial_manoeuvre().reference(p, R_d)
    t = np.arange(0.0, ref.t_stop + 20.0, 0.01)
    a = np.array([ref(tt).qdd[axis] for tt in t])
    sol = solve_ivp(lambda tt, z: [z[1], -(p.g * z[0] + np.interp(tt, t, a)) / R_d],
                    (0.0, t[-1]), [0.0, 0.0], t_eval=t, max_step=0.01, rtol=1e-9, atol=1e-12)
    return math.degrees(float(np.max(np.abs(sol.y[0]))))


def trade_table(rows) -> str:
    """What the peak-swing target costs in tracking: per line length (nominal payload),
    PD's peak and RMS errors, and the least RMS deviation from the reference that any
    controller needs on x_w and y_w to keep the swing within the lean floor's 1.05 x, 0.8 x
    and half PD's peak (:func:`min_deviation_mm`)."""
    pd = {r["R_d"]: r for r in rows if r["ctrl"] == "pd" and r["status"] == "ok"
          and r["payload"] == 10000.0}
    out = ["\nTrade: the least RMS deviation from the reference [mm] that keeps the swing "
           "within a bound (any controller; linear pendulum, free cart acceleration):\n",
           "| R_d [m] | PD peak [deg] | PD RMS x_w / y_w [mm] | bound [deg] | x_w [mm] | "
           "y_w [mm] | x_w / PD's | y_w / PD's |", "|---|---|---|---|---|---|---|---|"]
    for R in sorted(pd):
        out.insert(1, f"Tracking the reference exactly at R_d = {R:g} m: peak swing "
                      f"{exact_tracking_peak_deg(R, 0):.3f} deg (x_w), "
                      f"{exact_tracking_peak_deg(R, 1):.3f} deg (y_w).")
    out.insert(len(pd) + 1, "")
    for R in sorted(pd):
        r = pd[R]
        floor = lean_floor_deg(10000.0, R)
        for bound in (1.05 * floor, 0.8 * floor, 0.5 * r["peak_deg"]):
            dx, dy = (min_deviation_mm(R, ax, bound) for ax in (0, 1))
            out.append(f"| {R:g} | {r['peak_deg']:.3f} | {1e3 * r['rms_x_w']:.2f} / "
                       f"{1e3 * r['rms_y_w']:.2f} | {bound:.3f} | {dx:.2f} | {dy:.2f} | "
                       f"{dx / (1e3 * r['rms_x_w']):.2f} | {dy / (1e3 * r['rms_y_w']):.2f} |")
    return "\n".join(out)


def print_industrial(table, base, n, wall):
    print(f"\n## Industrial preset, point-to-point transfer ({n} scenarios, {wall:.0f} s)\n")
    print("| target | threshold | median | worst | scenarios meeting it | met |")
    print("|---|---|---|---|---|---|")
    for t in table:
        print(f"| {t['target']} | {t['threshold']} | {_f(t['median'])} | {_f(t['worst'])} | "
              f"{100 * t['fraction']:.0f} % | {'yes' if t['met'] else 'NO'} |")
    _per_controller(base, "RMS over the move and hold [mm], swing [deg]")


def _per_controller(base, what: str) -> None:
    """The per-controller table of median / worst over each controller's runs."""
    print(f"\nPer controller, median / worst over its runs ({what}):\n")
    print("| controller | runs | finished | RMS e_x_w | RMS e_y_w | RMS e_R | peak swing | "
          "residual |\n|---|---|---|---|---|---|---|---|")
    for d in base:
        cells = " | ".join(f"{_f(d[k][0])} / {_f(d[k][1])}" for k in
                           ("rms_x_w", "rms_y_w", "rms_R", "peak_deg", "residual_deg"))
        print(f"| {d['controller']} | {d['runs']} | {d['finished']} | {cells} |")


def _write_csv(path: Path, rows):
    if not rows:
        return
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="FCMAC seeds 0..N-1")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--config", default=None, help="packaged config name or TOML path")
    ap.add_argument("--industrial", action="store_true", help="the industrial transfer instead")
    ap.add_argument("--trade", action="store_true",
                    help="with --industrial: also the least tracking deviation that each swing "
                         "bound costs (casadi)")
    ap.add_argument("--out", default=None, help="folder for the per-scenario CSV files")
    ap.add_argument("--rows", default=None, metavar="RUNS_CSV",
                    help="reprint the tables from a saved runs.csv instead of running")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        print(f"bench_targets: --seeds must be >= 1, got {a.seeds}", file=sys.stderr)
        return 2

    from cranectl.control.config import load_config, packaged_config
    from cranectl.sim.batch import run_batch

    name = a.config or ("industrial-tuned" if a.industrial else "chapter-tuned")
    cfg = load_config(name) if name.endswith(".toml") else packaged_config(name)
    seeds = list(range(a.seeds))
    t = time.perf_counter()
    if a.rows:
        rows = _read_rows(a.rows)
    else:
        jobs = (industrial_jobs if a.industrial else chapter_jobs)(seeds, cfg)
        rows = run_batch(jobs, workers=a.workers, progress=True, metrics=row)
    wall = time.perf_counter() - t
    if a.industrial:
        per, table = industrial_table(rows)
        print_industrial(table, baselines_table(rows, ("tuned", "pd", "pd-base")), len(per),
                         wall)
        print(lean_note(rows))
        if a.trade:
            print(trade_table(rows))
    else:
        per, table = chapter_table(rows)
        print_chapter(table, baselines_table(rows), len(per), wall, baseline_note(per))
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        _write_csv(out / "runs.csv", rows)
        _write_csv(out / "scenarios.csv", per)
    return 0


def _read_rows(path) -> list[dict]:
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            d = dict(r)
            for k in ("payload", "R_d", "t_end", "rms_x_w", "rms_y_w", "rms_R", "peak_deg",
                      "residual_deg"):
                d[k] = float(d[k])
            d["fcmac_seed"] = int(d["fcmac_seed"])
            out.append(d)
    return out


if __name__ == "__main__":
    sys.exit(main())
