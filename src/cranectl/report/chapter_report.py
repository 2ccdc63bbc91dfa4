"""The chapter job's output: figures (numbered as in the chapter), the extra figures,
the animation, the metrics table (Markdown and JSON) and REPORT.md."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..experiments.chapter import LQI_TOLERANCES
from ..plant import CraneModel, preset
from ..sim.result import atomic_write, default_mode
from .figures import _plt, save_figure

MAIN = "fcmac42+as"
PID = "pid+as"

TABLE_RUNS = ["pd", "pd+as", "fcmac42", "fcmac42+as", "fcmac41+as", "albus+as", "pid+as", "lqr+i"]


def _fmt(v, scale=1.0, nd=2):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—" if v is None or math.isnan(v) else "inf"
    return f"{v * scale:.{nd}f}"


# ---- figures --------------------------------------------------------------------------


def _finish(fig, path, title, res=None):
    if res is not None and not res.ok:
        title += f" [{res.status}]"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def _thin(res, n_max=2500):
    """Every k-th sample, so a line has at most ~n_max points (figures only)."""
    k = max(1, int(np.ceil(len(res) / n_max)))
    if k == 1:
        return res
    from ..sim.result import SimResult

    return SimResult(res.time[::k], {n: v[::k] for n, v in res.channels.items()}, res.units,
                     res.meta, res.status)


def fig_positions(res, path, title):
    plt = _plt()
    res = _thin(res)
    fig = plt.figure(figsize=(11, 4.5))
    ax1 = fig.add_subplot(1, 2, 1)
    for n, c in (("x_w", "C0"), ("y_w", "C1")):
        ax1.plot(res.time, res[n], c, label=n)
        ax1.plot(res.time, res[n + "_ref"], c + "--", lw=1, label=n + " reference")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("position [m]")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(res["x_w_ref"], res["y_w_ref"], "k--", lw=1, label="reference")
    ax2.plot(res["x_w"], res["y_w"], "C3", lw=1.2, label="cart")
    ax2.set_aspect("equal")
    ax2.set_xlabel("x_w [m]")
    ax2.set_ylabel("y_w [m]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    _finish(fig, path, title, res)


def fig_angles(res, path, title):
    plt = _plt()
    res = _thin(res)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    ax[0].plot(res.time, np.degrees(res["alpha"]), "C0")
    ax[0].set_ylabel("alpha [deg]")
    ax[1].plot(res.time, np.degrees(res["beta"]), "C1")
    ax[1].set_ylabel("beta [deg]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
    _finish(fig, path, title, res)


def fig_forces(res, path, title):
    plt = _plt()
    res = _thin(res)
    fig, ax = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    for a, n, axis in zip(ax, ("F_x", "F_y", "F_R"), ("x", "y", "R")):
        a.plot(res.time, res[n], lw=1, label="applied")
        if f"ctrl.f_hat_{axis}" in res:
            a.plot(res.time, -res[f"ctrl.f_hat_{axis}"], lw=1, label="-f_hat (compensation)")
        a.set_ylabel(f"{n} [N]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    ax[-1].set_xlabel("time [s]")
    _finish(fig, path, title)


def fig_errors(runs, reading, path):
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for key in TABLE_RUNS:
        spec, res = runs[f"{reading}/{key}"]
        res = _thin(res)
        e = np.hypot(res["x_w"] - res["x_w_ref"], res["y_w"] - res["y_w_ref"])
        ax[0].semilogy(res.time, np.maximum(e, 1e-6), lw=1, label=spec.label)
        ax[1].semilogy(res.time, np.maximum(np.abs(res["R"] - res["R_ref"]), 1e-6), lw=1)
    ax[0].set_ylabel("planar error |(e_x, e_y)| [m]")
    ax[1].set_ylabel("line error |e_R| [m]")
    ax[1].set_xlabel("time [s]")
    ax[0].legend(fontsize=7, ncol=2)
    for a in ax:
        a.grid(alpha=0.3, which="both")
    _finish(fig, path, f"Tracking error of every controller ({reading} gain reading)")


def fig_fhat(res, f_true, path, title):
    plt = _plt()
    k = max(1, int(np.ceil(len(res) / 2500)))
    res, f_true = _thin(res), f_true[::k]
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for p, (a, axis) in enumerate(zip(ax, ("x", "y", "R"))):
        a.plot(res.time, f_true[:, p], "k", lw=1, label="true f(s)")
        a.plot(res.time, res[f"ctrl.f_hat_{axis}"], "C3", lw=1, label="f_hat")
        a.set_ylabel(f"f_{axis} [N]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    ax[-1].set_xlabel("time [s]")
    _finish(fig, path, title)


def fig_lyapunov(res, ly, path, title):
    """V = r^T M r + tr(W~^T K_w^-1 W~): the weight term's level is set by the fitted W0
    alone, so its change is what the figure shows beside r^T M r and ||r||."""
    plt = _plt()
    k = max(1, int(np.ceil(len(res) / 2500)))
    res, ly = _thin(res), {n: v[::k] for n, v in ly.items() if n in ("V", "V_r", "V_w", "r_norm")}
    fig, ax = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    ax[0].plot(res.time, ly["V"] - ly["V"][0], "k", label="V(t) - V(0)")
    ax[0].plot(res.time, ly["V_w"] - ly["V_w"][0], "C1", lw=1,
               label="tr(W~^T K_w^-1 W~) - its start")
    ax[0].set_ylabel("change of V [J]")
    ax[0].legend(fontsize=8)
    ax[1].semilogy(res.time, ly["V_r"], "C0", lw=1)
    ax[1].set_ylabel("r^T M r [J]")
    ax[2].plot(res.time, ly["r_norm"], "C2")
    ax[2].set_ylabel("||r|| [m/s, rad/s]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3, which="both")
    _finish(fig, path, title)


def animate(res, path, frames=48, title=""):
    """GIF of the crane from above (X-Y) and from the side (X-Z)."""
    plt = _plt()
    from matplotlib.animation import PillowWriter

    model = CraneModel(preset(res.meta.get("preset", "chapter")))
    idx = np.linspace(0, len(res) - 1, frames).astype(int)
    X = res.states
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8, 3.8))
    a1.plot(res["x_w_ref"], res["y_w_ref"], "k--", lw=0.8)
    a1.set_xlim(-0.8, 0.8)
    a1.set_ylim(-0.8, 0.8)
    a1.set_aspect("equal")
    a1.set_xlabel("X [m]")
    a1.set_ylabel("Y [m]")
    a1.set_title("from above", fontsize=9)
    a2.set_xlim(-0.8, 0.8)
    zmax = float(np.max(X[:, 4])) + 0.1
    a2.set_ylim(-zmax, 0.1)
    a2.set_aspect("equal")
    a2.set_xlabel("X [m]")
    a2.set_ylabel("Z [m]")
    a2.set_title("from the side", fontsize=9)
    rail, = a1.plot([], [], "C0", lw=4, alpha=0.5)
    cart, = a1.plot([], [], "s", color="C0", ms=8)
    load1, = a1.plot([], [], "o", color="C3", ms=7)
    trail, = a1.plot([], [], "C3", lw=0.8)
    line2, = a2.plot([], [], "k", lw=1)
    cart2, = a2.plot([], [], "s", color="C0", ms=8)
    load2, = a2.plot([], [], "o", color="C3", ms=8)
    txt = fig.suptitle("", fontsize=9)
    writer = PillowWriter(fps=10)
    pts = np.array([model.payload(X[k])[0] for k in range(len(res))])

    def draw(k):
        x = X[k]
        rail.set_data([x[0], x[0]], [-0.75, 0.75])
        cart.set_data([x[0]], [x[1]])
        load1.set_data([pts[k, 0]], [pts[k, 1]])
        lo = max(0, k - 300)
        trail.set_data(pts[lo:k + 1, 0], pts[lo:k + 1, 1])
        line2.set_data([x[0], pts[k, 0]], [0.0, pts[k, 2]])
        cart2.set_data([x[0]], [0.0])
        load2.set_data([pts[k, 0]], [pts[k, 2]])
        txt.set_text(f"{title}   t = {res.time[k]:5.1f} s")

    tmp = Path(path).with_name("." + Path(path).name + ".tmp.gif")
    try:
        with writer.saving(fig, str(tmp), dpi=80):
            for k in idx:
                draw(k)
                writer.grab_frame()
        tmp.chmod(default_mode())
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()
        plt.close(fig)


# ---- tables and the report ------------------------------------------------------------

COLUMNS = [
    ("lap.rms_e_x_w", "RMS e_x lap [mm]", 1e3),
    ("lap.rms_e_y_w", "RMS e_y lap [mm]", 1e3),
    ("lap.rms_e_R", "RMS e_R lap [mm]", 1e3),
    ("whole.rms_e_x_w", "RMS e_x all [mm]", 1e3),
    ("whole.rms_e_y_w", "RMS e_y all [mm]", 1e3),
    ("whole.rms_e_R", "RMS e_R all [mm]", 1e3),
    ("lap.max_e_x_w", "max e_x lap [mm]", 1e3),
    ("lap.max_e_y_w", "max e_y lap [mm]", 1e3),
    ("lap.max_e_R", "max e_R lap [mm]", 1e3),
    ("whole.max_e_x_w", "max e_x all [mm]", 1e3),
    ("whole.max_e_y_w", "max e_y all [mm]", 1e3),
    ("whole.max_e_R", "max e_R all [mm]", 1e3),
    ("whole.peak_alpha_deg", "peak alpha [deg]", 1.0),
    ("whole.peak_beta_deg", "peak beta [deg]", 1.0),
    ("whole.rms_alpha_deg", "RMS alpha [deg]", 1.0),
    ("whole.rms_beta_deg", "RMS beta [deg]", 1.0),
    ("residual_swing_deg", "residual swing [deg]", 1.0),
    ("whole.rms_F_x", "RMS F_x [N]", 1.0),
    ("whole.rms_F_y", "RMS F_y [N]", 1.0),
    ("whole.rms_F_R", "RMS F_R [N]", 1.0),
    ("sat", "time at saturation, worst axis [%]", 100.0),
]


def metrics_table(runs, metrics, reading) -> str:
    head = "| run | status | " + " | ".join(c[1] for c in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for key, (spec, res) in runs.items():
        if not key.startswith(reading + "/"):
            continue
        m = metrics[key]
        cells = []
        for k, _, sc in COLUMNS:
            if k == "sat":
                v = max(m["whole.sat_x"], m["whole.sat_y"], m["whole.sat_R"])
            else:
                v = m[k]
            cells.append(_fmt(v, sc, 1 if sc == 1e3 or sc == 100.0 else 2))
        st = "ok" if res.ok else f"diverged at {res.time[-1]:.1f} s"
        lines.append(f"| {spec.label} | {st} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write(out: Path, setup, runs, metrics, verdicts, versions, analysed, animation=True,
          t_runs=0.0, checks=None, goals=None, progress=None):
    out = Path(out)
    (out / "runs").mkdir(exist_ok=True)
    sections = []
    extra = {}
    for rd in setup.readings:
        _, main = runs[f"{rd}/{MAIN}"]
        _, pid = runs[f"{rd}/{PID}"]
        tag = f" ({rd} gains)"
        fig_positions(main, out / f"fig4_4_positions_{rd}.png", "Fig. 4.4 Positions, PD + FCMAC" + tag)
        fig_angles(main, out / f"fig4_5_angles_fcmac_{rd}.png", "Fig. 4.5 Angles, PD + FCMAC" + tag)
        fig_forces(main, out / f"fig4_6_forces_{rd}.png", "Fig. 4.6 Control inputs, PD + FCMAC" + tag)
        fig_positions(pid, out / f"fig4_7_pid_positions_{rd}.png", "Fig. 4.7 Positions, PID" + tag)
        fig_angles(pid, out / f"fig4_8_pid_angles_{rd}.png", "Fig. 4.8 Angles, PID" + tag)
        fig_errors(runs, rd, out / f"errors_{rd}.png")
        a = analysed[rd]
        fig_fhat(main, a["f_true"], out / f"fhat_vs_true_{rd}.png",
                 "f_hat against the true uncertainty f(s)" + tag)
        fig_lyapunov(runs[f"{rd}/fcmac41+as"][1], a["lyapunov_series"], out / f"lyapunov_{rd}.png",
                     "Lyapunov function (4.22) along the Theorem 4.1 run, W0 fitted" + tag)
        extra[rd] = {"fhat_vs_true_last_lap": a["fhat_vs_true_last_lap"],
                     "lyapunov": a["lyapunov"]}
        if progress:
            progress(0.6 * (setup.readings.index(rd) + 1) / len(setup.readings))
    for key, (spec, res) in runs.items():
        res.save(out / "runs" / (key.replace("/", "__").replace("*", "x") + ".npz"))
    gif = None
    primary = setup.readings[-1]
    if animation:
        gif = f"crane_{primary}.gif"
        animate(runs[f"{primary}/{MAIN}"][1], out / gif, frames=setup.frames,
                title=f"PD + FCMAC + anti-swing, {primary}")
    if progress:
        progress(0.9)

    doc = {"setup": _setup_dict(setup), "versions": versions, "metrics": metrics,
           "claims": verdicts, "targets": goals or {}, "reading_checks": checks or {},
           "analysis": extra, "run_time_s": t_runs}
    atomic_write(out / "metrics.json", lambda fh: json.dump(doc, fh, indent=2, default=_num))
    tables = {rd: metrics_table(runs, metrics, rd) for rd in setup.readings}
    atomic_write(out / "metrics.md", lambda fh: fh.write("\n\n".join(
        f"## {rd} gain reading\n\n{t}\n" for rd, t in tables.items())))

    if checks:
        sections.append(_readings_section(setup, checks))
    for rd in setup.readings:
        sections.append(_section(rd, setup, tables[rd], verdicts[rd], extra[rd],
                                 (goals or {}).get(rd, [])))
    report = _report(setup, versions, sections, gif, t_runs)
    atomic_write(out / "REPORT.md", lambda fh: fh.write(report))
    if progress:
        progress(1.0)
    v = verdicts[primary]
    headline = "claims (" + primary + " gains): " + "; ".join(
        f"{c['claim']}: {c['verdict']}" for c in v)
    return {"headline": headline, "claims": verdicts}


def _num(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _setup_dict(setup):
    d = asdict(setup)
    from ..experiments.chapter import gains

    d["gains"] = {rd: {k: v.tolist() for k, v in gains(rd, setup).items()} for rd in READINGS_ALL}
    d["duration_s"] = setup.duration
    d["radius_m"] = setup.radius
    d["R_d_m"] = setup.R_d
    d["last_lap_s"] = list(setup.last_lap())
    d["t_stop_s"] = setup.reference().t_stop
    d["params"] = preset(setup.preset).as_dict()
    return d


from ..control import GAIN_READINGS as READINGS_ALL  # noqa: E402


def _readings_section(setup, checks):
    from ..experiments.chapter import gains

    lines = ["## The units of the gains", "",
             "The chapter prints its gains without units. Three readings, each checked:", "",
             "| reading | K_p [N/m] | K_d [N s/m] | |velocity-loop pole| at ts (x, y, R) | PD for 10 s "
             "| alpha mode, anti-swing off / on [1/s] | beta mode, off / on [1/s] |",
             "|---|---|---|---|---|---|---|"]
    for rd, c in checks.items():
        g = gains(rd, setup)
        so, sn = c["swing_off"], c["swing_on"]
        lines.append(f"| {rd} | {_vec(g['kp'])} | {_vec(g['kd'])} | "
                     + ", ".join(f"{v:.2f}" for v in c["velocity_pole"])
                     + f" | {c['pd_10s_status']}, {100 * c['pd_10s_saturated']:.0f} % of the "
                     f"time at saturation | {so['alpha'][0]:+.3f} / {sn['alpha'][0]:+.3f} "
                     f"| {so['beta'][0]:+.3f} / {sn['beta'][0]:+.3f} |")
    lines += ["",
              "A velocity-loop pole above 1 means the derivative gain alone makes the sampled "
              "loop unstable (the force held between samples against the smallest inertia each "
              "axis can show: rail M_s + M_w, cart M_w, line M_c; viscous friction included). "
              "Saturation keeps such a loop bounded: it chatters between the force limits. The swing modes are the real parts of the linearised closed loop's "
              "alpha and beta eigenvalues (position PD plus the anti-swing PD part of (4.9), "
              "Coulomb friction left out): negative is damped, positive grows.",
              "",
              "- `faithful` is stable, but its position gains are far too weak for the rig's "
              "friction: the tracking error is tens of centimetres and PD alone lets the line "
              "run out under the load.",
              "- `lambda` gives a working position loop, in which the compensator's effect can "
              "be measured; behind this stiff loop the chapter's anti-swing gains turn the "
              "alpha mode unstable (its real part above), which the runs show as a growing swing.",
              "- `pwm` is unstable at the 100 Hz sample time, as its velocity-loop poles say; "
              "only the force limits keep it bounded. It is not run further.", ""]
    return "\n".join(lines)


def _section(rd, setup, table, verdicts, extra, goals=()):
    lines = [f"## The {rd} gain reading", ""]
    from ..experiments.chapter import gains

    g = gains(rd, setup)
    lines.append("Position gains on (x_w, y_w, R): K_p = {} N/m, K_d = {} N s/m, K_i = {} N/(m s) "
                 "(PID only); Lambda = K_d^-1 K_p = {} 1/s.".format(
                     _vec(g["kp"]), _vec(g["kd"]), _vec(g["ki"]), _vec(g["kp"] / g["kd"])))
    lines += ["", "### Claims", "", "| # | claim | verdict | the numbers |", "|---|---|---|---|"]
    for c in verdicts:
        lines.append(f"| {c['claim']} | {c['text']} | **{c['verdict']}** | {c['evidence']} |")
    lines += ["", "Rules: " + " ".join(f"({c['claim']}) {c['rule']}." for c in verdicts), ""]
    if goals:
        lines += ["### Targets", "", "| target | measured | met |", "|---|---|---|"]
        for t in goals:
            vals = ", ".join(f"{k} {_fmt(v, 1.0, 4)}" for k, v in t["values"].items())
            lines.append(f"| {t['target']} | {vals} | {'yes' if t['met'] else 'no'} |")
        lines.append("")
    lines += ["### Metrics", "", table, ""]
    cmp = extra["fhat_vs_true_last_lap"]
    lines.append("f_hat against the true f(s) over the last lap (main run): " + "; ".join(
        f"{ax}: correlation {v['corr']:.2f}, RMS gap {v['rms_gap']:.2f} N (RMS f {v['rms_f']:.2f} N)"
        for ax, v in cmp.items()) + ".")
    ly = extra["lyapunov"]
    lines.append(f"Lyapunov function (4.22) along the Theorem 4.1 run ({ly['status']}), with W0 "
                 f"fitted to the true f(s) by ridge-regularised least squares: V(0) = "
                 f"{ly['V0']:.6g}, max V = {ly['V_max']:.6g}, V(end) = {ly['V_end']:.6g}; V fell "
                 f"at {100 * ly['frac_decreasing_when_r_large']:.0f} % of the samples where ||r|| "
                 f"was in its top fifth. (r here is the chapter's 5-vector, whose angle entries "
                 f"are the swing rates: a growing swing raises it.)")
    lines += ["", f"![Fig 4.4](fig4_4_positions_{rd}.png)", f"![Fig 4.5](fig4_5_angles_fcmac_{rd}.png)",
              f"![Fig 4.6](fig4_6_forces_{rd}.png)", f"![Fig 4.7](fig4_7_pid_positions_{rd}.png)",
              f"![Fig 4.8](fig4_8_pid_angles_{rd}.png)", f"![errors](errors_{rd}.png)",
              f"![f_hat](fhat_vs_true_{rd}.png)", f"![Lyapunov](lyapunov_{rd}.png)", ""]
    return "\n".join(lines)


def _vec(v):
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def _report(setup, versions, sections, gif, t_runs):
    ref = setup.reference()
    p = preset(setup.preset)
    t0, t1 = setup.last_lap()
    lines = [
        "# The chapter's experiment, reproduced on the simulated crane",
        "",
        "## Setup",
        "",
        f"- Crane: preset `{setup.preset}`: rail M_s = {p.M_s} kg, cart M_w = {p.M_w} kg, payload "
        f"M_c = {p.M_c} kg; friction (Coulomb, viscous) x: ({p.friction.fc_x} N, {p.friction.fv_x} N s/m), "
        f"y: ({p.friction.fc_y} N, {p.friction.fv_y} N s/m), R: ({p.friction.fc_R} N, {p.friction.fv_R} N s/m), "
        f"Coulomb smoothed over {p.friction.v_eps} m/s; force limits {p.limits.u_max} N.",
        f"- Reference: x_d = {setup.radius:g} sin(0.2 t), y_d = {setup.radius:g} cos(0.2 t)"
        + ("" if setup.radius == 0.5 else " (the chapter's 0.5 m radius reduced to fit the "
           "preset's travel)")
        + f", R_d = {setup.R_d} m, "
        f"{setup.laps:g} laps ({ref.period:.1f} s each), "
        + ("starting as printed (a step in reference velocity at t = 0)" if setup.ramp_in == 0
           else f"ramped in over {setup.ramp_in} s")
        + f"; then a {setup.ramp_out} s smooth ramp to rest at t = {ref.t_stop:.1f} s and a "
        f"{setup.hold} s hold. Run length {setup.duration:.1f} s. Last lap: {t0:.1f}-{t1:.1f} s.",
        f"- Start: at rest, payload hanging still under the circle's start point "
        f"(x_w, y_w) = {tuple(round(float(v), 3) for v in ref(0.0).q[:2])} m, R = R_d.",
        f"- Loop: controller every {setup.ts} s on the true state (positions, angles and "
        f"velocities), forces held, RK4 at h = {setup.h} s.",
        f"- Anti-swing PID (4.9): k_pa2 = 2.5, k_da2 = 18, k_ia2 = 0.01, k_pb2 = 15, k_db2 = 10, "
        f"k_ib2 = 0.6 (N/rad, N s/rad, N/(rad s)); scaled by {setup.antiswing_scales} for claim 4.",
        f"- FCMAC: three subsystems of {setup.n_rules} rules with the antecedents of (4.12), "
        f"inputs scaled into [0, 1] (ranges in `cranectl.control.pd_fcmac.InputRanges`), centres "
        f"and widths drawn in (0, 1), K_w = {setup.k_w}; learning-law sign +K_w r Phi^T (derived "
        f"from (4.22); the printed signs disagree). Seed {setup.seed} (subsystems seed, seed+1, seed+2).",
        "- Model-based baseline: LQR with integral action on x_w, y_w, R, designed (discrete, "
        "ZOH at ts) on the crane linearised at the hanging payload with viscous friction only; "
        "Q and R from tolerable deviations "
        + ", ".join(f"{k} {v}" for k, v in LQI_TOLERANCES.items())
        + " (m, rad, m/s, rad/s, N, m s). It knows the plant; the chapter's controllers do not.",
        "- Software: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".",
        f"- Time for all runs: {t_runs:.1f} s.",
        "",
    ]
    if gif:
        lines += [f"![animation]({gif})", ""]
    return "\n".join(lines + sections)
