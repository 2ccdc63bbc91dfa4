"""What a finished campaign writes: the rows (Parquet or CSV), the samples' factors,
a Markdown summary (quantiles per controller, paired comparisons against the reference)
and box plots per metric."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from ..metrics import RUN_METRICS
from .stats import paired, quantiles

FORMATS = ("auto", "parquet", "csv")
COLUMNS = ("sample", "manoeuvre", "controller", *RUN_METRICS, "status", "wall_s",
           "compiled", "ctrl_ms_per_sample")


def _horizontal() -> dict:
    """``boxplot``'s horizontal boxes: ``orientation`` from Matplotlib 3.10 (``vert`` is
    deprecated from 3.11), ``vert`` before."""
    import matplotlib

    major, minor = (int(v) for v in matplotlib.__version__.split(".")[:2])
    return {"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False}


def _have_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def write_table(rows, path: Path, fmt: str) -> Path:
    """``rows`` as ``path`` + .parquet (pyarrow) or .csv; written whole or not at all."""
    from .._io import atomic_write

    if fmt not in FORMATS:
        raise ValueError(f"unknown results format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if fmt == "parquet" and not _have_pyarrow():
        raise ImportError("Parquet output needs pyarrow: pip install 'cranectl[campaign]'")
    cols = list(rows[0]) if rows else list(COLUMNS)
    if fmt == "parquet" or (fmt == "auto" and _have_pyarrow()):
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: [r.get(c) for r in rows] for c in cols})
        dest = path.with_suffix(".parquet")
        atomic_write(dest, lambda fh: pq.write_table(table, fh), mode="wb")
        return dest
    dest = path.with_suffix(".csv")

    def w(fh):
        wr = csv.DictWriter(fh, fieldnames=cols)
        wr.writeheader()
        for r in rows:
            wr.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})

    atomic_write(dest, w)
    return dest


def read_table(path) -> list[dict]:
    """Rows of a results file written by :func:`write_table` (either format)."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        t = pq.read_table(path).to_pydict()
        n = len(next(iter(t.values()))) if t else 0
        return [{k: v[i] for k, v in t.items()} for i in range(n)]
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row = {}
            for k, v in r.items():
                if k in ("sample",):
                    row[k] = int(v)
                elif k in ("manoeuvre", "controller", "status"):
                    row[k] = v
                else:
                    row[k] = float(v)
            out.append(row)
    return out


def _fmt(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    a = abs(v)
    if a != 0 and (a < 1e-3 or a >= 1e4):
        return f"{v:.2e}"
    return f"{v:.4g}"


def quantile_table(rows, cfg, manoeuvre: str) -> list[str]:
    mets = list(RUN_METRICS)
    head = ("| controller | kind | n | " + " | ".join(f"{m} [{RUN_METRICS[m]}]" for m in mets)
            + " |")
    lines = [head, "|---|---|---|" + "---|" * len(mets)]
    for c in cfg.controllers:
        rs = [r for r in rows if r["controller"] == c and r["manoeuvre"] == manoeuvre]
        cells = []
        for m in mets:
            if m == "diverged":
                cells.append(f"{sum(r[m] for r in rs):g} of {len(rs)}")
            else:
                p50, p90 = quantiles([r[m] for r in rs])
                cells.append(f"{_fmt(p50)} / {_fmt(p90)}")
        kind = ("model-based" if cfg.model_based(c)
                else "config, model-free" if cfg.is_config(c)
                else "policy, model-free" if cfg.is_policy(c) else "model-free")
        lines.append(f"| {c} | {kind} | {len(rs)} | " + " | ".join(cells) + " |")
    return lines


def paired_table(rows, cfg, manoeuvre: str, reference: str, metrics=None,
                 controllers=None) -> list[str]:
    metrics = list(metrics or [m for m in RUN_METRICS if m != "diverged"])
    controllers = [c for c in (controllers or cfg.controllers) if c != reference]
    lines = ["| controller | metric | n | median diff [95 % CI] | better in | Wilcoxon p |",
             "|---|---|---|---|---|---|"]
    for c in controllers:
        for m in metrics:
            p = paired(rows, c, reference, manoeuvre, m)
            nf = f" (+{p['n_nonfinite']} inf)" if p["n_nonfinite"] else ""
            lines.append(f"| {c} | {m} [{RUN_METRICS[m]}] | {p['n']}{nf} | "
                         f"{_fmt(p['median_diff'])} [{_fmt(p['ci_lo'])}, {_fmt(p['ci_hi'])}] | "
                         f"{_fmt(100 * p['better_frac'])} % | {_fmt(p['p_wilcoxon'])} |")
    return lines


def summary_markdown(rows, cfg, info: dict | None = None) -> str:
    from .design import __doc__ as design_doc  # noqa: F401 (the factors are documented there)

    L = ["# Campaign summary", ""]
    L.append(f"{cfg.samples} samples (seed {cfg.seed}) of the uncertain factors on the "
             f"`{cfg.preset}` preset, replayed for {len(cfg.controllers)} controllers on "
             f"{len(cfg.manoeuvres)} manoeuvres ({', '.join(cfg.manoeuvres)}): "
             f"{len(rows)} runs. Sample time {cfg.ts} s, integration step {cfg.h} s.")
    if cfg.time_scale != 1:
        L.append(f"Manoeuvre durations scaled by {cfg.time_scale}: faster moves than "
                 "specified, a different (harder) campaign.")
    for c, n in cfg.limits:
        L.append(f"`{c}` ran on the first {n} samples only; its comparisons use those.")
    for label, text in cfg.configs:
        head = [ln[1:].strip() for ln in text.splitlines() if ln.startswith("#")][:1]
        L.append(f"`{label}` is a controller configuration (its TOML is kept in "
                 f"campaign.json){': ' + head[0] if head else ''}.")
    L += ["", "Factors: payload x U(0.5, 1.5), line length over the working range, "
          "friction x log-U(0.5, 2), sensor noise and quantisation, a push on the payload "
          "at a random time, wind-like force noise (cranectl.campaigns.design). "
          "Baselines and model-based controllers are designed on the nominal crane.", ""]
    L += ["Cells are `median / 90th percentile` over the samples; `diverged` counts runs "
          "that lost the load or left the travel. Settling time is infinite for a run "
          "still outside the 2 cm band at the end.", ""]
    for m in cfg.manoeuvres:
        L += [f"## {m}", ""] + quantile_table(rows, cfg, m) + [""]
    L += [f"## Paired differences against `{cfg.reference}`", "",
          "d = controller - reference per sample (negative: the controller did better); "
          "median with a 95 % percentile-bootstrap interval (2000 resamples), share of "
          "samples where the controller did better, two-sided Wilcoxon signed-rank p "
          "(SciPy; '-' with fewer than 6 non-zero differences). Pairs with an infinite "
          "value are counted, not differenced.", ""]
    for m in cfg.manoeuvres:
        L += [f"### {m}", ""] + paired_table(rows, cfg, m, cfg.reference) + [""]
    walls = [r["wall_s"] for r in rows]
    L += ["## Compute", "", f"Wall time of the runs (this machine; sum over workers): "
          f"{sum(walls):.1f} s, median {np.median(walls):.2f} s per run; "
          f"{int(sum(r.get('compiled', 0) for r in rows))} of {len(rows)} runs on the compiled "
          "loop."]
    if not cfg.sensor:
        L.append("Sensor factor off: exact measurements (`sensor = False`).")
    if getattr(cfg, "conditions", ""):
        from ..sim.conditions import conditions as _conditions

        c = _conditions(cfg.conditions)
        L.append(f"Every run under the `{c.name}` conditions ({c.summary()}): their sensing "
                 "in place of the sampled sensor noise, their drive and wind on top of the "
                 "sample.")
    ms = {}
    for r in rows:
        v = r.get("ctrl_ms_per_sample")
        if v is not None and not math.isnan(v):
            ms.setdefault(r["controller"], []).append(v)
    for c, v in ms.items():
        L.append(f"`{c}` compute per control sample: median {np.median(v):.1f} ms, "
                 f"max {np.max(v):.1f} ms (sample time {1e3 * cfg.ts:g} ms).")
    if info:
        L.append(f"Campaign wall time {info.get('wall_s', math.nan):.1f} s "
                 f"({info.get('run_now', 0)} runs now, {info.get('found_done', 0)} found done).")
    return "\n".join(L) + "\n"


def box_plots(rows, cfg, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .._io import atomic_write

    paths = []
    for met, unit in RUN_METRICS.items():
        if met == "diverged":
            continue
        fig, axes = plt.subplots(1, len(cfg.manoeuvres), figsize=(4.5 * len(cfg.manoeuvres),
                                                                  0.35 * len(cfg.controllers) + 1.8),
                                 squeeze=False, sharey=True)
        for ax, m in zip(axes[0], cfg.manoeuvres):
            data = []
            for c in cfg.controllers:
                v = [r[met] for r in rows if r["controller"] == c and r["manoeuvre"] == m]
                data.append([x for x in v if math.isfinite(x)] or [math.nan])
            ax.boxplot(data, showfliers=True, flierprops={"markersize": 2}, **_horizontal())
            ax.set_yticks(range(1, len(cfg.controllers) + 1), cfg.controllers, fontsize=7)
            ax.set_title(m, fontsize=9)
            ax.set_xlabel(f"{met} [{unit}]", fontsize=8)
            ax.tick_params(axis="x", labelsize=7)
        fig.tight_layout()
        dest = out / f"box_{met}.png"
        atomic_write(dest, lambda fh, fig=fig: fig.savefig(fh, format="png", dpi=110), mode="wb")
        plt.close(fig)
        paths.append(dest)
    return paths


def write_outputs(cfg, out, rows, fmt: str = "auto", plots: bool = True, info=None) -> dict:
    """The campaign's tables, summary and plots in ``out``, from its finished ``rows``
    (in cell order: :func:`cranectl.campaigns.engine.results`)."""
    from .._io import atomic_write
    from .design import draw_sample

    out = Path(out)
    paths = {"results": str(write_table(rows, out / "results", fmt))}
    nominal = cfg.nominal()
    samp = [draw_sample(cfg.seed, i, nominal).as_row() for i in range(cfg.samples)]
    paths["samples"] = str(write_table(samp, out / "samples", fmt))
    atomic_write(out / "summary.md", lambda fh: fh.write(summary_markdown(rows, cfg, info)))
    paths["summary"] = str(out / "summary.md")
    if plots:
        paths["plots"] = [str(p) for p in box_plots(rows, cfg, out)]
    atomic_write(out / "outputs.json", lambda fh: json.dump(paths, fh, indent=2))
    return paths
