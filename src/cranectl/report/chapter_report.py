"""The chapter job's output: figures (numbered as in the chapter), the extra figures,
the animation, the metrics table (Markdown and JSON) and REPORT.md.

The writer is handed the experiment's results object (``ChapterResults``: setup, runs,
metrics, verdicts, targets, checks, analysis, and the roles of the runs) and only draws
and writes: it imports nothing from the experiment, and its prose follows from the
numbers it is given."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .._io import atomic_write, default_mode
from ..plant import CraneModel, preset
from .figures import _plt, save_figure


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
    return type(res)(res.time[::k], {n: v[::k] for n, v in res.channels.items()}, res.units,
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


def fig_errors(results, reading, path):
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for key in results.compared:
        if results.key(reading, key) not in results.runs:
            continue  # not run under this reading (the tuned reading repeats no Albus/LQR)
        spec, res = results.run(reading, key)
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


def _clear_of_frame(line, dpi, margin=4.0) -> bool:
    """True if every point of ``line``, with its width or marker and ``margin`` pixels
    more, lies inside its axes' box: no spine or tick can share a pixel with it."""
    xy = np.asarray(line.get_xydata(), float)
    if xy.size == 0:
        return True
    if not np.all(np.isfinite(xy)):
        return False
    ax = line.axes
    p = ax.transData.transform(xy)
    size = max(line.get_linewidth(), line.get_markersize() if line.get_marker() not in
               (None, "None", "", " ") else 0.0) + line.get_markeredgewidth()
    r = 0.5 * size * dpi / 72 + margin
    b = ax.bbox
    return bool(p[:, 0].min() - r > b.x0 and p[:, 0].max() + r < b.x1
                and p[:, 1].min() - r > b.y0 and p[:, 1].max() + r < b.y1)


def animate(res, path, frames=48, title="", dpi=80, fps=10, payload=None, full=False) -> int:
    """GIF of the crane from above (X-Y) and from the side (X-Z). ``payload``: the
    payload's world position at every sample (N, 3) [m], if the caller has it
    (:func:`cranectl.experiments.analysis.payload_path`); else it is computed here.
    Returns how many frames were drawn in full (all of them with ``full``).

    The axes, their ticks and labels and the reference are drawn once; a frame whose
    moving parts (rail, cart, payload, trail, line) all stay clear of the axes' frame
    redraws only those and the time over them, which gives the image a full redraw
    gives (nothing drawn after them in a full redraw touches their pixels); a frame with
    any of them near the frame, where a spine or tick is drawn over them, is drawn in
    full (a test compares the two ways)."""
    plt = _plt()
    from PIL import Image

    model = CraneModel(preset(res.meta.get("preset", "chapter")))
    lim = model.params.limits
    pad = 0.05  # m around the travel
    idx = np.linspace(0, len(res) - 1, frames).astype(int)
    X = res.states
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8, 3.8))
    try:
        a1.plot(res["x_w_ref"], res["y_w_ref"], "k--", lw=0.8)
        a1.set_xlim(lim.x[0] - pad, lim.x[1] + pad)
        a1.set_ylim(lim.y[0] - pad, lim.y[1] + pad)
        a1.set_aspect("equal")
        a1.set_xlabel("X [m]")
        a1.set_ylabel("Y [m]")
        a1.set_title("from above", fontsize=9)
        a2.set_xlim(lim.x[0] - pad, lim.x[1] + pad)
        zmax = float(np.max(X[:, 4])) + 2 * pad
        a2.set_ylim(-zmax, 2 * pad)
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
        moving = (rail, cart, load1, trail, line2, cart2, load2)
        txt = fig.suptitle("", fontsize=9)
        pts = (np.array([model.payload(X[k])[0] for k in range(len(res))]) if payload is None
               else np.asarray(payload, float))

        def draw(k):
            x = X[k]
            rail.set_data([x[0], x[0]], [lim.y[0], lim.y[1]])
            cart.set_data([x[0]], [x[1]])
            load1.set_data([pts[k, 0]], [pts[k, 1]])
            lo = max(0, k - 300)
            trail.set_data(pts[lo:k + 1, 0], pts[lo:k + 1, 1])
            line2.set_data([x[0], pts[k, 0]], [0.0, pts[k, 2]])
            cart2.set_data([x[0]], [0.0])
            load2.set_data([pts[k, 0]], [pts[k, 2]])
            txt.set_text(f"{title}   t = {res.time[k]:5.1f} s")

        fig.set_dpi(dpi)
        size = tuple(int(v * dpi + 1e-8) for v in fig.get_size_inches())
        canvas = fig.canvas
        for a in moving:
            a.set_visible(False)
        canvas.draw()  # everything that stays
        still = canvas.copy_from_bbox(fig.bbox)
        for a in moving:
            a.set_visible(True)
        images = []
        n_full = 0
        for k in idx:
            draw(k)
            if not full and all(_clear_of_frame(a, dpi) for a in moving):
                canvas.restore_region(still)
                for a in moving:
                    a.axes.draw_artist(a)
                fig.draw_artist(txt)
            else:
                canvas.draw()
                n_full += 1
            im = Image.frombuffer("RGBA", size, bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1)
            images.append(im if im.getextrema()[3][0] < 255 else im.convert("RGB"))
    finally:
        plt.close(fig)
    tmp = Path(path).with_name("." + Path(path).name + ".tmp.gif")
    try:
        images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps),
                       loop=0)
        tmp.chmod(default_mode())
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return n_full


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


#: The metrics table in parts of at most 8 columns (a table as wide as COLUMNS does not
#: fit a page); each part: its caption and its COLUMNS, in COLUMNS' order.
COLUMN_GROUPS = [
    ("RMS tracking error", COLUMNS[0:6]),
    ("Largest tracking error", COLUMNS[6:12]),
    ("Swing", COLUMNS[12:17]),
    ("Forces", COLUMNS[17:21]),
]


def metrics_table(results, reading) -> str:
    """The metrics of ``reading``'s runs as Markdown: one table per :data:`COLUMN_GROUPS`
    entry, each headed by its caption, the first with the runs' status."""
    rows = []
    for key, (spec, res) in results.runs.items():
        if not key.startswith(reading + "/"):
            continue
        m = results.metrics[key]
        cells = {}
        for k, _, sc in COLUMNS:
            if k == "sat":
                v = max(m["whole.sat_x"], m["whole.sat_y"], m["whole.sat_R"])
            else:
                v = m[k]
            cells[k] = _fmt(v, sc, 1 if sc == 1e3 or sc == 100.0 else 2)
        st = "ok" if res.ok else f"diverged at {res.time[-1]:.1f} s"
        rows.append((spec.label, st, cells))
    parts = []
    for i, (caption, cols) in enumerate(COLUMN_GROUPS):
        status = ("status | ", "---|") if i == 0 else ("", "")
        lines = [f"{caption}:", "", "| run | " + status[0] + " | ".join(c[1] for c in cols) + " |",
                 "|---|" + status[1] + "---|" * len(cols)]
        for label, st, cells in rows:
            lines.append(f"| {label} | " + (f"{st} | " if i == 0 else "")
                         + " | ".join(cells[k] for k, _, _ in cols) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def drawing_tasks(out: Path, results, animation=True) -> list:
    """Every figure, the animation and every run's archive of ``results`` as a task (a
    call without arguments that writes one file into ``out``), the longest first."""
    from functools import partial as task

    setup = results.setup
    primary = _primary(setup)
    first, figures, archives = [], [], []
    if animation:
        first.append(task(animate, results.run(primary, "main")[1], out / f"crane_{primary}.gif",
                          frames=setup.frames, title=f"PD + FCMAC + anti-swing, {primary}",
                          payload=results.analysis.get(primary, {}).get("payload")))
    for rd in setup.readings:
        main_spec, main = results.run(rd, "main")
        pid_spec, pid = results.run(rd, "pid")
        tag = f" ({rd} gains)"
        m, q = main_spec.label, pid_spec.label  # each title names the run it shows
        a = results.analysis[rd]
        first.append(task(fig_errors, results, rd, out / f"errors_{rd}.png"))
        first.append(task(fig_lyapunov, results.run(rd, "lyapunov")[1], a["lyapunov_series"],
                          out / f"lyapunov_{rd}.png",
                          "Lyapunov function (4.22) along the Theorem 4.1 run, W0 fitted" + tag))
        figures += [
            task(fig_positions, main, out / f"fig4_4_positions_{rd}.png",
                 f"Fig. 4.4 Positions, {m}" + tag),
            task(fig_angles, main, out / f"fig4_5_angles_fcmac_{rd}.png",
                 f"Fig. 4.5 Angles, {m}" + tag),
            task(fig_forces, main, out / f"fig4_6_forces_{rd}.png",
                 f"Fig. 4.6 Control inputs, {m}" + tag),
            task(fig_positions, pid, out / f"fig4_7_pid_positions_{rd}.png",
                 f"Fig. 4.7 Positions, {q}" + tag),
            task(fig_angles, pid, out / f"fig4_8_pid_angles_{rd}.png", f"Fig. 4.8 Angles, {q}" + tag),
            task(fig_fhat, main, a["f_true"], out / f"fhat_vs_true_{rd}.png",
                 f"f_hat against the true uncertainty f(s), {m}" + tag)]
    comparison = getattr(results, "structure", None)
    if comparison:
        figures.append(task(fig_switching, comparison["switching_run"],
                            comparison["rows"]["switching"]["names"],
                            out / "structure_switching.png",
                            "Switching ensemble: driver and performance indices"))
    for key, (_spec, res) in results.runs.items():
        archives.append(task(res.save, out / "runs" / (key.replace("/", "__").replace("*", "x")
                                                       + ".npz")))
    return [_quiet(t) for t in first + figures + archives]


def _quiet(t):
    """The task, returning nothing (a worker sends back only that it is done)."""
    return lambda: (t(), None)[1]


def _primary(setup) -> str:
    """The chapter's controller as reproduced: the lambda reading when it was run."""
    return "lambda" if "lambda" in setup.readings else setup.readings[-1]


def write(out: Path, results, animation=True, progress=None, workers=1):
    """Write the figures, the animation, the runs, metrics.json, metrics.md and REPORT.md
    of ``results`` into ``out``; returns the headline and the verdicts. The figures, the
    animation and the runs' archives are drawn and written by ``workers`` processes
    (forked: they share ``results``; each file is written atomically)."""
    import contextlib

    from .._pool import map_forked

    out = Path(out)
    setup = results.setup
    (out / "runs").mkdir(exist_ok=True)
    sections = []
    extra = {rd: {"fhat_vs_true_last_lap": results.analysis[rd]["fhat_vs_true_last_lap"],
                  "lyapunov": results.analysis[rd]["lyapunov"]} for rd in setup.readings}
    tasks = drawing_tasks(out, results, animation)
    with contextlib.closing(map_forked(tasks, workers)) as done:
        for n, _ in enumerate(done, 1):
            if progress:
                progress(0.9 * n / len(tasks))
    primary = _primary(setup)
    gif = f"crane_{primary}.gif" if animation else None

    doc = {"setup": results.setup_dict(), "versions": results.versions,
           "metrics": results.metrics, "claims": results.verdicts,
           "targets": results.goals or {}, "reading_checks": results.checks or {},
           "analysis": extra, "run_time_s": results.t_runs}
    if getattr(results, "structure", None):
        doc["structure"] = {k: v for k, v in results.structure.items() if k != "switching_run"}
    if getattr(results, "realistic", None):
        doc["realistic"] = results.realistic
    atomic_write(out / "metrics.json", lambda fh: json.dump(doc, fh, indent=2, default=_num))
    tables = {rd: metrics_table(results, rd) for rd in setup.readings}
    atomic_write(out / "metrics.md", lambda fh: fh.write("\n\n".join(
        f"## {rd} gain reading\n\n{t}\n" for rd, t in tables.items())))

    if results.checks:
        sections.append(_readings_section(results))
    for rd in setup.readings:
        sections.append(_section(rd, results, tables[rd], extra[rd]))
    comparison = getattr(results, "structure", None)
    if comparison:
        sections.append(structure_section(out, comparison, draw=False))
    if getattr(results, "realistic", None):
        sections.append(realistic_section(results.realistic))
    archives = sorted((out / "runs").glob("*.npz"))
    report = _report(results, sections, gif, runs=(len(archives),
                                                    sum(f.stat().st_size for f in archives)))
    atomic_write(out / "REPORT.md", lambda fh: fh.write(report))
    if progress:
        progress(1.0)
    headline = "; ".join(
        f"claims ({rd} gains): " + ", ".join(f"{c['claim']}: {c['verdict']}"
                                            for c in results.verdicts[rd])
        for rd in dict.fromkeys([primary] + [r for r in setup.readings if r == "tuned"]))
    return {"headline": headline, "claims": results.verdicts}


def _num(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def reading_findings(rd, check, ts, ran: bool, pd_metrics=None) -> str:
    """What the checks of one gain reading say, in words that follow from the numbers:
    the velocity-loop poles against the unit circle, the saturation of the short PD run,
    the swing modes' real parts with and without the anti-swing PID, and, where the
    reading was run in full, how PD alone fared."""
    poles = check["velocity_pole"]
    worst = max(poles)
    parts = []
    if worst > 1:
        parts.append(f"its sampled velocity loop is unstable at ts = {ts:g} s (largest "
                     f"|pole| {worst:.2f} > 1)")
    else:
        parts.append(f"its sampled velocity loop is stable at ts = {ts:g} s (largest |pole| "
                     f"{worst:.2f})")
    sat = check["pd_10s_saturated"]
    pd_state = ("ran" if check["pd_10s_status"] == "ok" else check["pd_10s_status"])
    parts.append(f"PD for 10 s {pd_state}, at the force limits {100 * sat:.0f} % of the time"
                 + ("; only the limits keep it bounded" if worst > 1 and sat > 0.5 else ""))
    for ang in ("alpha", "beta"):
        off, on = check["swing_off"][ang][0], check["swing_on"][ang][0]
        if on > 0 >= off:
            parts.append(f"the chapter's anti-swing gains turn the {ang} mode unstable "
                         f"(real part {off:+.3f} -> {on:+.3f} 1/s)")
        elif on > 0:
            parts.append(f"the {ang} mode is unstable with and without the anti-swing gains "
                         f"({off:+.3f} / {on:+.3f} 1/s)")
        elif on < off:
            parts.append(f"the anti-swing gains damp the {ang} mode ({off:+.3f} -> {on:+.3f} 1/s)")
        else:
            parts.append(f"the anti-swing gains do not damp the {ang} mode ({off:+.3f} -> "
                         f"{on:+.3f} 1/s)")
    if ran and pd_metrics is not None:
        e = math.hypot(pd_metrics["whole.rms_e_x_w"], pd_metrics["whole.rms_e_y_w"])
        st = pd_metrics["status"]
        parts.append(f"PD alone over the whole run: planar RMS error {1e3 * e:.0f} mm, "
                     + ("ran to the end" if st == "ok" else st))
    else:
        parts.append("it is not run further")
    return f"- `{rd}`: " + "; ".join(parts) + "."


def _readings_section(results):
    setup, checks = results.setup, results.checks
    lines = ["## The units of the gains", "",
             f"The chapter prints its gains without units. {len(checks)} readings, each "
             "checked:", "",
             "| reading | K_p [N/m] | K_d [N s/m] | |velocity-loop pole| at ts (x, y, R) | PD for 10 s "
             "| alpha mode, anti-swing off / on [1/s] | beta mode, off / on [1/s] |",
             "|---|---|---|---|---|---|---|"]
    for rd, c in checks.items():
        g = results.gains(rd)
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
              "Saturation keeps such a loop bounded: it chatters between the force limits. The "
              "swing modes are the real parts of the linearised closed loop's "
              "alpha and beta eigenvalues (position PD plus the anti-swing PD part of (4.9), "
              "Coulomb friction left out): negative is damped, positive grows.",
              ""]
    for rd, c in checks.items():
        ran = rd in setup.readings
        pd = results.metrics.get(results.key(rd, "pd")) if ran else None
        lines.append(reading_findings(rd, c, setup.ts, ran, pd))
    lines.append("")
    return "\n".join(lines)


def _section(rd, results, table, extra):
    verdicts, goals = results.verdicts[rd], (results.goals or {}).get(rd, [])
    lines = [f"## The {rd} gain reading", ""]
    if rd == "tuned" and results.tuned:
        lines += _tuned_text(results.tuned)
    g = results.gains(rd)
    lines.append("Position gains on (x_w, y_w, R): K_p = {} N/m, K_d = {} N s/m, K_i = {} N/(m s) "
                 "(PID only); Lambda = K_d^-1 K_p = {} 1/s.".format(
                     _vec(g["kp"]), _vec(g["kd"]), _vec(g["ki"]), _vec(g["kp"] / g["kd"])))
    if rd == "tuned":
        lines += ["", ("Under this reading 'anti-swing' is the swing damper, 'PID' is PID "
                       "with it, and claim 4's coupling is the damper's zeta scaled.")]
    lines += ["", "### Claims", "", "| # | claim | verdict | the numbers |", "|---|---|---|---|"]
    for c in verdicts:
        note = claim4_margins(c["values"])[0] if c["claim"] == 4 else ""
        lines.append(f"| {c['claim']} | {c['text']} | **{c['verdict']}** | {c['evidence']}"
                     + (f"; {note}" if note else "") + " |")
    lines += ["", "Rules: " + " ".join(f"({c['claim']}) {c['rule']}." for c in verdicts)
              + f" Claim 4's tolerance: {CLAIM4_RULE}.", ""]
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
                 f"are the swing rates: a growing swing raises it.) V is a diagnostic, not a "
                 f"proof of stability here: Theorems 4.1/4.2 need K > 0 on all five "
                 f"coordinates, and the crane's swing angles have no actuator.")
    lines += ["", f"![Fig 4.4](fig4_4_positions_{rd}.png)", f"![Fig 4.5](fig4_5_angles_fcmac_{rd}.png)",
              f"![Fig 4.6](fig4_6_forces_{rd}.png)", f"![Fig 4.7](fig4_7_pid_positions_{rd}.png)",
              f"![Fig 4.8](fig4_8_pid_angles_{rd}.png)", f"![errors](errors_{rd}.png)",
              f"![f_hat](fhat_vs_true_{rd}.png)", f"![Lyapunov](lyapunov_{rd}.png)", ""]
    return "\n".join(lines)


def _vec(v):
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


_LAW_NAMES = {"weights": "weights (Thm 4.1)", "full": "weights, centres, widths (Thm 4.2)"}


def _tuned_text(t) -> list[str]:
    """The tuned reading's preamble: what changed from the chapter and why, the config."""
    lines = ["The redesigned controller, not a reading of the chapter's numbers: PD + FCMAC + "
             f"swing damper from the committed config `{t['name']}` (damper zeta "
             f"{_vec(t['zeta'])} on (alpha, beta), shift return time {t['t_return']:.3g} s, "
             + (f"entry over {t['entry_time']:.3g} s, " if t.get("entry_time", 0) > 0
                else "no entry (the printed step start), ")
             + f"K_w {_vec([round(k, 3) for k in t['k_w']])} on (x_w, y_w, R), learning law "
             + ", ".join(f"{a}: {_LAW_NAMES.get(v, v)}" for a, v in t.get("laws", {}).items())
             + f"; line-network weights starting at {t['w_init_R']:.3g} N). Regenerate it with:",
             "",
             f"    {t['command']}", "", "What was changed from the chapter, and why:", ""]
    lines += [f"- {c}" for c in t["changes"]]
    lines += ["", "Network inputs: " + "; ".join(f"{a}: {', '.join(v)}"
                                                 for a, v in t["inputs"].items()) + ".", ""]
    return lines


def _antiswing_text(g) -> str:
    """The anti-swing gains (4.9) as the chapter names them, from the numbers used."""
    names = (("k_pa2", "kp", 0), ("k_da2", "kd", 0), ("k_ia2", "ki", 0),
             ("k_pb2", "kp", 1), ("k_db2", "kd", 1), ("k_ib2", "ki", 1))
    return ", ".join(f"{n} = {g[k][i]:g}" for n, k, i in names)


#: Claim 4 compares two errors ("faster", "worse"); a difference smaller than this
#: fraction of the smaller error is stated as too close to decide (the verdict, judged
#: by the rule as it is, is kept and marked).
CLAIM4_TOLERANCE = 0.05
CLAIM4_RULE = (f"a comparison whose errors differ by less than {100 * CLAIM4_TOLERANCE:g} % "
               "of the smaller one is too close to decide, and its verdict is marked so")


def claim4_margins(values: dict, tol: float = CLAIM4_TOLERANCE) -> tuple[str, bool]:
    """What claim 4's two comparisons rest on: the relative difference of the first-lap
    errors (small coupling) and of the last-lap errors (large coupling), each against
    :data:`CLAIM4_TOLERANCE`. Returns the text and whether a comparison is within it.

    >>> claim4_margins({"first_lap_err_pid_small": 0.05, "first_lap_err_fcmac_small": 0.1,
    ...                 "lap_err_pid_large": 0.0669, "lap_err_fcmac_large": 0.0668})[1]
    True
    """
    pairs = (("first lap", values["first_lap_err_pid_small"],
              values["first_lap_err_fcmac_small"]),
             ("last lap", values["lap_err_pid_large"], values["lap_err_fcmac_large"]))
    parts, close = [], False
    for name, pid, fc in pairs:
        if not (math.isfinite(pid) and math.isfinite(fc)) or min(pid, fc) <= 0:
            continue  # a diverged run: no margin to state
        d = abs(pid - fc) / min(pid, fc)
        within = d < tol
        close = close or within
        pct = f"{100 * d:.1f}" if d >= 0.01 else f"{100 * d:.2f}"  # 0.15 %, not 0.1 %
        parts.append(f"{name}: the errors differ by {pct} %"
                     + (f", within the {100 * tol:g} % tolerance: too close to decide"
                        if within else ""))
    return "; ".join(parts), close


def verdict_summary(results) -> list[str]:
    """The verdicts of every reading in one table (claims by readings), and how many of
    each reading's targets are met: the top of REPORT.md."""
    rds = list(results.setup.readings)
    claims = {c["claim"]: c["text"] for rd in rds for c in results.verdicts[rd]}
    lines = ["## Verdicts", "",
             "Each of the chapter's claims judged under each reading of its gains (the "
             "numbers and the rule of each verdict: the reading's section below; a reading "
             "is a guess at the units the chapter left out, `tuned` is the redesigned "
             "controller).", "",
             "| claim | " + " | ".join(rds) + " |", "|---|" + "---|" * len(rds)]
    marked = False
    for n, text in claims.items():
        cells = []
        for rd in rds:
            c = next(c for c in results.verdicts[rd] if c["claim"] == n)
            mark = n == 4 and claim4_margins(c["values"])[1]
            marked = marked or mark
            cells.append(f"**{c['verdict']}**" + (" (too close to decide)" if mark else ""))
        lines.append(f"| {n}. {text} | " + " | ".join(cells) + " |")
    lines.append("")
    if marked:
        lines += [f"Claim 4's tolerance: {CLAIM4_RULE}.", ""]
    goals = results.goals or {}
    met = [f"{rd} {sum(t['met'] for t in goals[rd])} of {len(goals[rd])}"
           for rd in rds if goals.get(rd)]
    if met:
        lines += ["Targets met: " + ", ".join(met) + " (the tables: each reading's section).",
                  ""]
    return lines


def _banner(setup) -> list[str]:
    """The title, and for a ``--quick`` run the statement that it is a smoke run."""
    if not getattr(setup, "quick", False):
        return ["# The chapter's experiment, reproduced on the simulated crane", ""]
    return ["# Smoke run of the chapter's experiment (`--quick`): not the reproduction", "",
            f"> **A smoke run.** {setup.laps:g} lap(s) instead of the experiment's 3, a "
            f"{setup.ramp_out:g} s ramp-out and a {setup.hold:g} s hold, anti-swing scales "
            f"{setup.antiswing_scales}, {setup.frames} animation frames: it checks that the "
            "job runs end to end. Its numbers and verdicts are not the reproduction's and "
            "differ from a full run's; for those run `cranectl chapter` without `--quick`.",
            ""]


def _report(results, sections, gif, runs=None):
    setup, versions, t_runs = results.setup, results.versions, results.t_runs
    ref = setup.reference()
    p = preset(setup.preset)
    t0, t1 = setup.last_lap()
    lines = _banner(setup) + verdict_summary(results) + [
        "## Setup",
        "",
        f"- Crane: preset `{setup.preset}`: rail M_s = {p.M_s} kg, cart M_w = {p.M_w} kg, payload "
        f"M_c = {p.M_c} kg; friction (Coulomb, viscous) x: ({p.friction.fc_x} N, {p.friction.fv_x} N s/m), "
        f"y: ({p.friction.fc_y} N, {p.friction.fv_y} N s/m), R: ({p.friction.fc_R} N, {p.friction.fv_R} N s/m), "
        f"Coulomb smoothed over {p.friction.v_eps} m/s; force limits {p.limits.u_max} N.",
        f"- Reference: x_d = {ref.radius:g} sin({ref.omega:g} t), y_d = {ref.radius:g} "
        f"cos({ref.omega:g} t)"
        + ("" if ref.radius == 0.5 else " (the chapter's 0.5 m radius reduced to fit the "
           "preset's travel)")
        + f", R_d = {setup.R_d} m, "
        f"{setup.laps:g} laps ({ref.period:.1f} s each), "
        + ("starting as printed (a step in reference velocity at t = 0)" if setup.ramp_in == 0
           else f"ramped in over {setup.ramp_in} s")
        + f"; then a {setup.ramp_out} s smooth ramp to rest at t = {ref.t_stop:.1f} s and a "
        f"{setup.hold} s hold. Run length {setup.duration:.1f} s. Window of the 'lap' "
        f"metrics: {setup.lap_label()}, {t0:.1f}-{t1:.1f} s.",
        f"- Start: at rest, payload hanging still under the circle's start point "
        f"(x_w, y_w) = {tuple(round(float(v), 3) for v in ref(0.0).q[:2])} m, R = R_d.",
        f"- Loop: controller every {setup.ts} s on the true state (positions, angles and "
        f"velocities), forces held, RK4 at h = {setup.h} s.",
        f"- Anti-swing PID (4.9): {_antiswing_text(results.antiswing)} "
        f"(N/rad, N s/rad, N/(rad s)); scaled by {setup.antiswing_scales} for claim 4.",
        f"- FCMAC: three subsystems of {setup.n_rules} rules with the antecedents of (4.12), "
        f"inputs scaled into [0, 1] (ranges in `cranectl.control.pd_fcmac.InputRanges`), centres "
        f"and widths drawn in (0, 1), K_w = {setup.k_w}; learning-law sign +K_w r Phi^T (derived "
        f"from (4.22); the printed signs disagree). Seed {setup.seed} (subsystems seed, seed+1, seed+2).",
        "- Model-based baseline: LQR with integral action on x_w, y_w, R, designed (discrete, "
        "ZOH at ts) on the crane linearised at the hanging payload with viscous friction only; "
        "Q and R from tolerable deviations "
        + ", ".join(f"{k} {v}" for k, v in results.baseline_tolerances.items())
        + " (m, rad, m/s, rad/s, N, m s). It knows the plant; the chapter's controllers do not.",
        ("- Fixed baselines (claim 2 and every reading's targets compare with these same "
         "runs by one rule): ") + "; ".join(f"{role}: {desc} (`{key}`)" for role, (key, desc)
                                         in results.baselines.items()) + ".",
        ("- Scope of the chapter's theorems: Theorems 4.1/4.2 need K > 0 on all five "
         "coordinates (conditions (4.20) and the like); the crane is underactuated (no force "
         "on alpha, beta: K_d1 = diag[80, 80, 0, 0, 10]), so they do not strictly cover it. "
         "The Lyapunov function V is shown as a diagnostic, not as a certificate."),
        "- Software: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".",
        f"- Time for all runs: {t_runs:.1f} s.",
    ]
    if runs is not None:
        n, size = runs
        lines.append(f"- `runs/` holds the {n} runs' archives ({size / 1e6:.0f} MB: every "
                     "channel of every run at every sample; read one with "
                     "`cranectl.sim.SimResult.load`). The figures and tables need none of "
                     "them: delete the folder to save the space.")
    lines += [
        "",
    ]
    if gif:
        lines += [f"![animation]({gif})", ""]
    return "\n".join(lines + sections)


# ---- the structure comparison (Section 4.6's open question) ----------------------------


def fig_switching(res, names, path, title):
    """Which candidate drove, and every candidate's index J_i (log scale)."""
    plt = _plt()
    res = _thin(res)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True,
                           gridspec_kw={"height_ratios": [1, 2]})
    ax[0].step(res.time, res["ctrl.driver"], where="post", color="k", lw=1.2)
    ax[0].set_yticks(range(len(names)))
    ax[0].set_yticklabels(names, fontsize=8)
    ax[0].set_ylabel("driving")
    for i, n in enumerate(names):
        ax[1].semilogy(res.time, np.maximum(res[f"ctrl.J_{n}"], 1e-12), lw=1, label=n,
                       color=f"C{i}")
    ax[1].set_ylabel("index J_i [N^2]")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(fontsize=8, ncol=3)
    for a in ax:
        a.grid(alpha=0.3)
    _finish(fig, path, title)


def structure_section(out: Path, comparison: dict, draw: bool = True) -> str:
    """The structure comparison of the job (computed by the experiment in short runs) as
    a Markdown section, with a figure of the switching ensemble (drawn here unless
    ``draw`` is false: :func:`write` draws it with the other figures); the prose follows
    from the rows."""
    rows = comparison["rows"]
    singles = [s for s in rows if s != "switching"]
    sw = rows.get("switching")
    if draw:
        fig_switching(comparison["switching_run"], sw["names"], out / "structure_switching.png",
                      "Switching ensemble: driver and performance indices")

    def err(r):  # one tracking number: RMS over the three axes' RMS errors [m]
        return math.sqrt(sum(r[f"rms_e_{a}"] ** 2 for a in ("x_w", "y_w", "R")) / 3)

    ok = [s for s in singles if rows[s]["ok"]]
    t0, t1 = comparison["window"]
    lines = ["## The compensator's structure (Section 4.6's open question)", "",
             f"Each structure alone and the switching ensemble of all six (Narendra and "
             f"Balakrishnan's multiple models: every candidate learns from its own "
             f"identification error e_i = K r + f_hat_driver - f_hat_i, the one with the "
             f"smallest J_i = e_i^2 + int exp(-0.1 (t - tau)) e_i^2 drives, hysteresis 10 %, "
             f"dwell 2 s), with PD (4.14) and no anti-swing law, {comparison['reading']} gains, "
             f"in short runs inside this job ({comparison['laps']:g} lap(s), "
             f"{comparison['duration']:.0f} s); metrics over t = {t0:.1f} ... {t1:.1f} s "
             f"(learning included). The full answer over payloads, line lengths and seeds is "
             f"`python benchmarks/bench_structure.py`."
             + (f" us/sample is the median wall time of one controller call from Python "
                f"over the first {comparison['timing_window']:g} s of the run (per-sample "
                f"loop; the metrics may come from the compiled loop, which agrees bit for "
                f"bit)." if "timing_window" in comparison else ""), "",
             "| structure | status | e_x [mm] | e_y [mm] | e_R [mm] | peak swing [deg] | "
             "corr x | corr R | gap x [N] | gap R [N] | us/sample (median, wall) | "
             "memory [kB] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s, r in rows.items():
        lines.append(
            f"| {s} | {r['status'] if not r['ok'] else 'ok'} | {_fmt(r['rms_e_x_w'], 1e3, 1)} | "
            f"{_fmt(r['rms_e_y_w'], 1e3, 1)} | {_fmt(r['rms_e_R'], 1e3, 1)} | "
            f"{_fmt(r['peak_swing_deg'], 1, 2)} | {_fmt(r['corr_x'], 1, 2)} | "
            f"{_fmt(r['corr_R'], 1, 2)} | {_fmt(r['gap_x'], 1, 2)} | {_fmt(r['gap_R'], 1, 2)} | "
            f"{r['us_per_sample']:.0f} | {r['param_kB']:.1f} |")
    lines.append("")
    if ok and sw is not None and sw["ok"]:
        best = min(ok, key=lambda s: err(rows[s]))
        worst = max(singles, key=lambda s: err(rows[s]) if rows[s]["ok"] else math.inf)
        e_sw, e_b = err(sw), err(rows[best])
        e_w = err(rows[worst]) if rows[worst]["ok"] else math.inf
        shares = ", ".join(f"{n} {100 * v:.0f} %" for n, v in sw["shares"].items() if v > 0)
        cheapest = min(singles, key=lambda s: rows[s]["us_per_sample"])
        lines += [
            f"On this run the best single structure (after the fact, by the RMS of the three "
            f"axes' tracking errors) is **{best}** ({1e3 * e_b:.1f} mm) and the worst "
            f"**{worst}** ({'diverged' if math.isinf(e_w) else f'{1e3 * e_w:.1f} mm'}); the "
            f"switching ensemble reaches {1e3 * e_sw:.1f} mm, "
            f"{e_sw / e_b:.2f} times the best"
            + (f"; the worst's error is {e_w / e_sw:.2f} times the ensemble's"
               if math.isfinite(e_w) else "") + ". "
            f"It switched {len(sw['switches'])} time(s); the drivers' shares of the run: "
            f"{shares}. Its cost: {sw['us_per_sample']:.0f} us of controller time per sample "
            f"against {rows[cheapest]['us_per_sample']:.0f} us for {cheapest} "
            f"({sw['us_per_sample'] / rows[cheapest]['us_per_sample']:.1f}x), and "
            f"{sw['param_kB']:.0f} kB of learned parameters against "
            f"{rows['dense20']['param_kB']:.1f} kB for the chapter's 20 rules.", ""]
    else:
        lines += ["The ensemble or every single structure diverged in this run: no "
                  "comparison is drawn.", ""]
    lines += ["![switching](structure_switching.png)", ""]
    return "\n".join(lines)


# ---- realistic conditions (not the reproduction: how the controllers fare on a drive) --


def realistic_section(realistic: dict) -> str:
    """The runs under realistic conditions and the configs' margins, as Markdown."""
    lines = ["## Under realistic conditions (beyond the chapter)", "",
             "Not part of the reproduction: the job's circle run through the noisy sensor "
             "(`noisy`: the rig's encoders + 0.5 mm / 2 mrad noise + rates estimated from the "
             "coordinates) and the same behind a 20 ms command delay (`noisy-delay`). `tuned` "
             "is the tuned reading's config, `drive` the packaged `chapter-drive` (gains the "
             "sensing and delay allow, the adaptation doing the tracking). TV: the commands' "
             "total variation; at limit: samples after the first second with a command at a "
             "force limit; steps > 5 N: samples where a command steps by more. The held-out "
             "scenarios are measured by `python benchmarks/bench_realistic.py` "
             "(docs/measurements/realistic.md).", "",
             "| controller | conditions | status | TV [N/s] | at limit [%] | steps > 5 N [%] "
             "| ISE [m^2 s] | peak swing [deg] | residual swing [deg] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in realistic.get("rows", []):
        lines.append(f"| {r['controller']} | {r['conditions']} | {r['status']} | "
                     f"{r['tv']:.0f} | {100 * r['at_limit']:.1f} | {100 * r['steps5']:.1f} | "
                     f"{r['ise']:.3g} | {r['peak']:.2f} | {r['residual']:.3f} |")
    m = realistic.get("margins") or {}
    if m:
        lines += ["", "Stability margins (`cranectl margins`: the loop linearised at the "
                  "hanging payload with the rig's encoders and estimated rates, the adaptation "
                  "frozen at its start; each drive's loop broken with the other two closed). "
                  "Targets: gain >= 6 dB, phase >= 30 deg, delay >= 3 samples.", "",
                  "| config | axis | gain margin [dB] | phase margin [deg] | "
                  "delay margin [samples] | crossover [rad/s] |", "|---|---|---|---|---|---|"]
        for name, axes in m.items():
            for a in axes:
                lines.append(f"| {name} | {a['axis']} | {a['gain_db']:.1f} | "
                             f"{a['phase_deg']:.1f} | {a['delay_samples']:.2f} | "
                             f"{a['w_phase']:.2f} |")
    return "\n".join(lines) + "\n"
