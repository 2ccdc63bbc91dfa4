"""The chapter's experiment (section 4.6) on the simulated rig, with its ablations,
metrics and a verdict on each of its claims.

What runs: the circle x_d = 0.5 sin(0.2 t), y_d = 0.5 cos(0.2 t) at a constant line length
R_d, for ``laps`` laps; the reference then ramps smoothly to rest (``ramp_out`` s) and
holds (``hold`` s) so the residual swing can be measured. The crane starts at rest with
the payload hanging still under the circle's start point (0, 0.5 m, R_d). The reference
begins as printed (a step in reference velocity at t = 0) unless ``ramp_in`` > 0.

Controllers: PD + FCMAC (Theorem 4.2 law) with the PID anti-swing, the main run, against
PID + anti-swing, and the ablations PD, PD + anti-swing, PD + FCMAC without anti-swing,
Theorem 4.1 against 4.2, the Albus CMAC in place of the FCMAC, and the anti-swing gains
scaled (``antiswing_scales``) to vary the coupling for claim 4.

Gain readings (the chapter states no units; model.md section 5 item 4):

- ``faithful``: K_p1, K_d1, K_i1 are the PD/PID gains in newtons (N/m, N s/m, N/(m s)),
  so Lambda = K_d^-1 K_p = diag(0.0625, 0.0625, 0.1) 1/s.
- ``lambda``: K_d1 is the gain K on the filtered error [N s/m] and K_p1 is Lambda itself
  [1/s], as the text's "position feedback gain" in (4.14) -K Lambda e - K e_dot also
  reads; K_p = K_d1 K_p1 = (400, 400, 10) N/m, and the PID's integral gain likewise
  K_d1 K_i1 = (20, 20, 1) N/(m s).
- ``pwm``: the gains act on the rig's PWM in [-1, 1] at ``pwm_full_scale`` N: K_d becomes
  2720 N s/m. Included only to show, with numbers, that it is unstable at 100 Hz.
"""

from __future__ import annotations

import math
import os
import platform
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..control import GAIN_READINGS, PD, PID, AntiSwingPID, Composite, chapter_gains
from ..control.pd_fcmac import PDFCMAC, make_networks
from ..metrics import residual_swing, summary
from ..plant import CraneModel, preset
from ..reference import Circle
from ..sim import simulate
from ..sim.result import default_mode

READINGS = GAIN_READINGS


@dataclass(frozen=True)
class ChapterSetup:
    """Everything the experiment depends on; written into the output."""

    preset: str = "chapter"
    readings: tuple[str, ...] = ("faithful", "lambda")
    line: float | None = None  # m, R_d; None = 0.6 m or the middle of a shorter line travel
    laps: float = 3.0
    ramp_in: float = 0.0  # s, 0 = the printed step start
    ramp_out: float = 10.0  # s
    hold: float = 15.0  # s at rest after the ramp-out
    ts: float = 0.01  # s
    h: float = 1e-3  # s
    seed: int = 0
    k_w: float = 10.0
    n_rules: int = 20
    antiswing_scales: tuple[float, ...] = (0.25, 1.0, 4.0)
    pwm_full_scale: float = 34.0  # N
    residual_after: float = 5.0  # s after the reference stops
    workers: int = 2
    frames: int = 48  # animation frames

    def __post_init__(self):
        for r in self.readings:
            if r not in READINGS:
                raise ValueError(f"unknown gain reading {r!r}; choose from {', '.join(READINGS)}")
        if self.line is not None and not (math.isfinite(self.line) and self.line > 0):
            raise ValueError(f"ChapterSetup.line must be > 0, got {self.line!r}")
        for n in ("laps", "ts", "h", "k_w"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ChapterSetup.{n} must be > 0, got {v!r}")

    @property
    def R_d(self) -> float:
        """The constant line length of the experiment [m] (the chapter does not give it)."""
        if self.line is not None:
            return self.line
        lo, hi = preset(self.preset).limits.R
        return min(0.6, (lo + hi) / 2)

    @property
    def radius(self) -> float:
        """The chapter's 0.5 m, or less where the preset's travel cannot hold it (the
        circle is kept within 90 % of the shorter half-travel)."""
        lim = preset(self.preset).limits
        half = min(lim.x[1] - lim.x[0], lim.y[1] - lim.y[0]) / 2
        return min(0.5, 0.9 * half)

    def reference(self) -> Circle:
        lim = preset(self.preset).limits
        center = ((lim.x[0] + lim.x[1]) / 2, (lim.y[0] + lim.y[1]) / 2)
        return Circle(radius=self.radius, omega=0.2, R_d=self.R_d, center=center,
                      ramp_in=self.ramp_in, laps=self.laps, ramp_out=self.ramp_out)

    @property
    def duration(self) -> float:
        return self.reference().t_stop + self.hold

    def last_lap(self) -> tuple[float, float]:
        """The last full-speed lap: the one that ends where the ramp-out begins."""
        ref = self.reference()
        end = ref.t_stop - self.ramp_out
        return end - ref.period, end


def gains(reading: str, setup: ChapterSetup) -> dict[str, np.ndarray]:
    """Position gains (kp, kd, ki) on (x_w, y_w, R) in N/m, N s/m, N/(m s)."""
    return chapter_gains(reading, setup.pwm_full_scale)


@dataclass(frozen=True)
class RunSpec:
    key: str  # unique name of the run
    label: str
    position: str  # "pd" | "pid" | "fcmac" | "albus"
    law: str = "full"
    antiswing: float | None = 1.0  # scale of the chapter's anti-swing gains; None = off
    reading: str = "faithful"
    record: bool = False


def run_specs(setup: ChapterSetup) -> list[RunSpec]:
    specs = []
    for rd in setup.readings:
        base = [
            RunSpec("pd", "PD", "pd", antiswing=None),
            RunSpec("pd+as", "PD + anti-swing", "pd"),
            RunSpec("fcmac42", "PD + FCMAC (Thm 4.2), no anti-swing", "fcmac", antiswing=None),
            RunSpec("fcmac42+as", "PD + FCMAC (Thm 4.2) + anti-swing", "fcmac"),
            RunSpec("fcmac41+as", "PD + FCMAC (Thm 4.1) + anti-swing", "fcmac", law="weights",
                    record=True),
            RunSpec("albus+as", "PD + Albus CMAC + anti-swing", "albus"),
            RunSpec("pid+as", "PID + anti-swing", "pid"),
            RunSpec("lqr+i", "LQR with integral action (model-based baseline)", "lqr",
                    antiswing=None),
        ]
        for s in setup.antiswing_scales:
            if s == 1.0:
                continue
            base.append(RunSpec(f"pid+as*{s:g}", f"PID + anti-swing x{s:g}", "pid", antiswing=s))
            base.append(RunSpec(f"fcmac42+as*{s:g}", f"PD + FCMAC (4.2) + anti-swing x{s:g}",
                                "fcmac", antiswing=s))
        specs += [replace(b, reading=rd, key=f"{rd}/{b.key}") for b in base]
    return specs


def build_controller(spec: RunSpec, setup: ChapterSetup, u_max):
    g = gains(spec.reading, setup)
    if spec.position == "pd":
        pos = PD(g["kp"], g["kd"])
    elif spec.position == "pid":
        pos = PID(g["kp"], g["kd"], g["ki"], ts=setup.ts, u_max=u_max)
    elif spec.position == "lqr":
        return lqi_baseline(setup)
    elif spec.position in ("fcmac", "albus"):
        opts = {"memory_size": 4096} if spec.position == "albus" else {"law": spec.law,
                                                                      "n_rules": setup.n_rules}
        nets = make_networks(kind=spec.position, k_w=setup.k_w, seed=setup.seed, **opts)
        pos = PDFCMAC(g["kp"], g["kd"], ts=setup.ts, networks=nets, record=spec.record,
                      name=f"pd+{spec.position}")
    else:
        raise ValueError(f"unknown position controller {spec.position!r}")
    if spec.antiswing is None:
        return pos
    return Composite(pos, AntiSwingPID(ts=setup.ts, scale=spec.antiswing))


#: LQR weights of the baseline: Q = diag(1/dx^2) for the states' tolerable deviations,
#: R = diag(1/dF^2), Q_i for the integrals of the position errors [m s].
LQI_TOLERANCES = {"state": (0.01, 0.01, 0.02, 0.02, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1),
                  "force": (10.0, 10.0, 10.0), "integral": (0.02, 0.02, 0.02)}


def lqi_baseline(setup: ChapterSetup, params=None):
    """LQR with integral action designed on the crane linearised at the hanging payload,
    R = R_d, viscous friction only (Coulomb's sign has no linearisation at rest). It is
    the model-based alternative: it knows M_s, M_w, M_c, g and the viscous coefficients."""
    from ..control.lqr import LQI, lqi_gains

    p = params if params is not None else preset(setup.preset)
    lin = CraneModel(p.viscous_only())
    x0 = np.zeros(10)
    x0[4] = setup.R_d
    u0 = lin.hanging_force()
    A, B = lin.linearize(x0, u0)
    tol = LQI_TOLERANCES
    K = lqi_gains(A, B, setup.ts, 1 / np.square(tol["state"]), 1 / np.square(tol["force"]),
                  1 / np.square(tol["integral"]))
    return LQI(K, u0, ts=setup.ts, u_max=p.limits.u_max)


def run_one(spec: RunSpec, setup: ChapterSetup):
    params = preset(setup.preset)
    ctrl = build_controller(spec, setup, params.limits.u_max)
    res = simulate(CraneModel(params), ctrl, setup.reference(), setup.duration, ts=setup.ts,
                   h=setup.h, meta={"run": spec.key, "label": spec.label, "seed": setup.seed,
                                    "reading": spec.reading})
    return spec, res


def _run_one_star(args):
    return run_one(*args)


def run_all(setup: ChapterSetup, progress=None) -> dict[str, tuple]:
    """Run every spec, in parallel worker processes when ``setup.workers > 1``."""
    specs = run_specs(setup)
    out = {}
    jobs = [(s, setup) for s in specs]
    if setup.workers > 1:
        with ProcessPoolExecutor(max_workers=setup.workers) as ex:
            for i, (spec, res) in enumerate(ex.map(_run_one_star, jobs)):
                out[spec.key] = (spec, res)
                if progress:
                    progress((i + 1) / len(jobs))
    else:
        for i, j in enumerate(jobs):
            spec, res = run_one(*j)
            out[spec.key] = (spec, res)
            if progress:
                progress((i + 1) / len(jobs))
    return out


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
        ratios[f"fcmac_{a}"] = _ratio(g("fcmac42+as", f"whole.peak_{a}_deg"),
                                      g("fcmac42", f"whole.peak_{a}_deg"))
        ratios[f"pd_{a}"] = _ratio(g("pd+as", f"whole.peak_{a}_deg"), g("pd", f"whole.peak_{a}_deg"))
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
    a, b = runs_ok(m, reading, "fcmac42+as"), runs_ok(m, reading, "pd+as")
    for ax in ("x_w", "y_w", "R"):
        if a and b:
            r2[ax] = _ratio(g("fcmac42+as", f"lap.rms_e_{ax}"), g("pd+as", f"lap.rms_e_{ax}"))
        else:
            window = "common window"
            r2[ax] = _ratio(g("fcmac42+as", f"common.rms_e_{ax}"), g("pd+as", f"common.rms_e_{ax}"))
    fin = [x for x in r2.values() if math.isfinite(x)]
    if fin and len(fin) == 3 and all(x <= 0.2 for x in fin):
        v = "holds"
    elif any(x < 1 for x in fin):
        v = "partly"
    else:
        v = "does not hold"
    note = ""
    if a and not b:
        note = " (PD + anti-swing " + m[f"{reading}/pd+as"]["status"] + ")"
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
    key = lambda base, s: base if s == 1.0 else f"{base}*{s:g}"  # noqa: E731
    lo, hi = sc[0], sc[-1]

    def planar(k, win):
        return float(np.hypot(g(k, f"{win}.rms_e_x_w"), g(k, f"{win}.rms_e_y_w")))

    f_pid, f_fc = planar(key("pid+as", lo), "first"), planar(key("fcmac42+as", lo), "first")
    e_pid, e_fc = planar(key("pid+as", hi), "lap"), planar(key("fcmac42+as", hi), "lap")
    faster = math.isfinite(f_pid) and (not math.isfinite(f_fc) or f_pid < f_fc)
    worse = math.isfinite(e_fc) and (not math.isfinite(e_pid) or e_pid > e_fc)
    v = "holds" if faster and worse else ("partly" if faster or worse else "does not hold")
    out.append(dict(claim=4, text=CLAIMS[4], verdict=v,
                    values={"first_lap_err_pid_small": f_pid, "first_lap_err_fcmac_small": f_fc,
                            "lap_err_pid_large": e_pid, "lap_err_fcmac_large": e_fc,
                            "settle_pid_small": g(key("pid+as", lo), "settle_time_s"),
                            "settle_fcmac_small": g(key("fcmac42+as", lo), "settle_time_s"),
                            "small_scale": lo, "large_scale": hi},
                    rule=f"small coupling (anti-swing x{lo:g}): PID faster if its planar RMS error "
                         f"over the first lap is smaller; large coupling (x{hi:g}): PID worse if "
                         f"its last-lap planar RMS error is larger; holds if both, partly if one",
                    evidence=f"first lap (x{lo:g}) PID {1e3 * f_pid:.1f} mm vs FCMAC "
                             f"{1e3 * f_fc:.1f} mm; last lap (x{hi:g}) PID {1e3 * e_pid:.1f} mm vs "
                             f"FCMAC {1e3 * e_fc:.1f} mm"))
    return out


# ---- the gain readings, checked -------------------------------------------------------


def reading_checks(setup: ChapterSetup) -> dict:
    """Per reading: the sampled velocity loop's pole of each axis, for m v_dot = -f_v v - K_d v_k
    with the force held between samples (exact ZOH: a - (K_d / f_v)(1 - a), a = exp(-ts f_v / m))
    and the smallest inertia the axis can show (rail M_s + M_w, cart M_w, line M_c); a pole
    outside the unit circle is unstable at the sample time. Also a short PD run (saturation
    keeps an unstable loop bounded, so the time at saturation is reported) and the linear
    swing modes with and without the anti-swing PID."""
    from .analysis import swing_modes

    p = preset(setup.preset)
    model = CraneModel(p)
    m_min = np.array([p.M_s + p.M_w, p.M_w, p.M_c])
    fv = p.friction.viscous
    out = {}
    for rd in READINGS:
        g = gains(rd, setup)
        a = np.exp(-setup.ts * fv / m_min)
        pole = np.abs(a - g["kd"] / fv * (1 - a))
        res = simulate(model, PD(g["kp"], g["kd"]), setup.reference(), 10.0, ts=setup.ts,
                       h=setup.h)
        akp = np.array([2.5, 15.0])
        akd = np.array([18.0, 10.0])
        off = swing_modes(model, g["kp"], g["kd"], R_d=setup.R_d)
        on = swing_modes(model, g["kp"], g["kd"], akp, akd, R_d=setup.R_d)
        sat = float(np.mean(np.maximum.reduce([res["sat_x"], res["sat_y"], res["sat_R"]])))
        out[rd] = {"velocity_pole": pole.tolist(), "pd_10s_status": res.status,
                   "pd_10s_saturated": sat,
                   "swing_off": {k: [v.real, v.imag] for k, v in off.items()},
                   "swing_on": {k: [v.real, v.imag] for k, v in on.items()}}
    return out


def targets(m: dict, reading: str) -> list[dict]:
    """The issue's targets for one reading, measured."""
    g = lambda k, key: m[f"{reading}/{k}"][key]  # noqa: E731
    out = []
    keys = ("fcmac42+as", "pd", "pid+as")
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
        r = _ratio(g("fcmac42+as", f"whole.peak_{a}_deg"), g("fcmac42", f"whole.peak_{a}_deg"))
        out.append({"target": f"peak {a} with anti-swing <= 1/3 of without (PD+FCMAC)",
                    "values": {"ratio": r}, "met": bool(math.isfinite(r) and r <= 1 / 3)})
    rs = g("fcmac42+as", "residual_swing_deg")
    out.append({"target": "residual swing 5 s after the reference stops < 0.5 deg (PD+FCMAC+AS)",
                "values": {"residual_deg": rs}, "met": bool(math.isfinite(rs) and rs < 0.5)})
    return out


# ---- the model-side analysis of the main runs ------------------------------------------


def analyse(runs: dict, setup: ChapterSetup) -> dict:
    """Per reading: the true uncertainty f(s) along the main run and how well f_hat
    tracks it over the last lap; the Lyapunov function (4.22) along the Theorem 4.1 run."""
    from . import analysis

    model = CraneModel(preset(setup.preset))
    ref = setup.reference()
    out = {}
    for rd in setup.readings:
        g = gains(rd, setup)
        lam = g["kp"] / g["kd"]
        main = runs[f"{rd}/fcmac42+as"][1]
        f_true = analysis.true_uncertainty(model, main, ref, lam)
        r41 = runs[f"{rd}/fcmac41+as"][1]
        ly = analysis.lyapunov(model, r41, ref, lam, k_w=setup.k_w)
        dV = np.diff(ly["V"])
        big = ly["r_norm"][:-1] > np.quantile(ly["r_norm"], 0.8)
        out[rd] = {
            "f_true": f_true,
            "fhat_vs_true_last_lap": analysis.compare_estimate(main, f_true, t0=setup.last_lap()[0]),
            "lyapunov_series": ly,
            "lyapunov": {"V0": float(ly["V"][0]), "V_max": float(np.max(ly["V"])),
                         "V_end": float(ly["V"][-1]),
                         "frac_decreasing_when_r_large": float(np.mean(dV[big] < 0)),
                         "status": r41.status},
        }
    return out


# ---- the job ---------------------------------------------------------------------------


def quick_setup(**kw) -> ChapterSetup:
    """A short smoke run: one lap, shorter hold, one process."""
    return ChapterSetup(laps=0.25, ramp_out=3.0, hold=6.0, antiswing_scales=(0.5, 1.0, 2.0),
                        workers=1, frames=8, **kw)


def versions() -> dict[str, str]:
    import matplotlib
    import numba
    import scipy

    from .. import __version__

    return {"cranectl": __version__, "python": sys.version.split()[0], "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__,
            "matplotlib": matplotlib.__version__, "platform": platform.platform()}


def run_job(setup: ChapterSetup, out_dir: Path, overwrite: bool = False, animation: bool = True,
            progress=None) -> dict:
    """Run the experiment and write the report into ``out_dir``. The folder is built
    beside the target and moved into place only when complete."""
    from ..report import chapter_report

    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()) and not overwrite:
        raise FileExistsError(f"{out_dir} exists and is not empty; pass --overwrite or choose "
                              f"another --out")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    # progress: the runs take the first 60 %, the analysis and the report the rest
    step = (lambda lo, hi: (lambda f: progress(lo + (hi - lo) * f))) if progress else (
        lambda lo, hi: None)
    runs = run_all(setup, progress=step(0.0, 0.6))
    metrics = all_metrics(runs, setup)
    verdicts = {rd: judge(metrics, rd, setup) for rd in setup.readings}
    checks = reading_checks(setup)
    goals = {rd: targets(metrics, rd) for rd in setup.readings}
    analysed = analyse(runs, setup)
    if progress:
        progress(0.7)
    tmp = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.partial-"))
    try:
        os.chmod(tmp, default_mode(directory=True))
        summary_ = chapter_report.write(tmp, setup, runs, metrics, verdicts, versions(), analysed,
                                        animation=animation, t_runs=time.perf_counter() - t0,
                                        checks=checks, goals=goals, progress=step(0.7, 1.0))
        if out_dir.exists():
            trash = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.old-"))
            os.replace(out_dir, trash / "old")
            os.replace(tmp, out_dir)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    summary_["wall_time_s"] = time.perf_counter() - t0
    return summary_


__all__ = ["CLAIMS", "ChapterSetup", "RunSpec", "gains", "judge", "quick_setup", "run_all",
           "run_job", "run_metrics", "run_specs", "all_metrics"]
