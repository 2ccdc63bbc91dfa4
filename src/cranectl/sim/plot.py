"""The figure of a run (:meth:`SimResult.plot`) and how every figure of the package is
written. Matplotlib with the non-interactive Agg backend; every axis has units. Figures
are written atomically (through a temporary file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_write


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi=120):
    """Write ``fig`` cropped to its tight bounding box (``savefig(bbox_inches="tight")``)
    and close it. The box is measured here, on a renderer at ``dpi``, and handed to
    ``savefig``: savefig's own "tight" would first draw the whole figure without
    rendering to find it (needed there for a constrained layout, which these figures do
    not use; a test checks the bytes are savefig's)."""
    from matplotlib import rcParams
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    path = Path(path)
    fmt = path.suffix.lstrip(".") or "png"
    bbox = "tight"
    if isinstance(fig.get_layout_engine(), (type(None), PlaceHolderLayoutEngine)):
        dpi0 = fig.dpi
        fig.set_dpi(dpi)
        try:
            bbox = fig.get_tightbbox(fig.canvas.get_renderer()).padded(
                rcParams["savefig.pad_inches"])
        finally:
            fig.set_dpi(dpi0)
        fig.set_layout_engine(None)  # the placeholder tight_layout leaves would draw again
    atomic_write(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi, bbox_inches=bbox),
                 mode="wb")
    _plt().close(fig)
    return path


def plot_run(res, path=None, title=None):
    """Positions with their references, swing angles and forces, against time."""
    plt = _plt()
    t = res.time
    fig, ax = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    for name, col in (("x_w", "C0"), ("y_w", "C1"), ("R", "C2")):
        ax[0].plot(t, res[name], col, label=name)
        ax[0].plot(t, res[name + "_ref"], col + "--", lw=1, label=name + " ref")
    ax[0].set_ylabel("position [m]")
    ax[0].legend(ncol=3, fontsize=8)
    ax[1].plot(t, np.degrees(res["alpha"]), label="alpha")
    ax[1].plot(t, np.degrees(res["beta"]), label="beta")
    ax[1].set_ylabel("swing angle [deg]")
    ax[1].legend(fontsize=8)
    for name in ("F_x", "F_y", "F_R"):
        ax[2].plot(t, res[name], label=name)
    ax[2].set_ylabel("force [N]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(ncol=3, fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    head = title or f"{res.meta.get('controller', '')} on {res.meta.get('preset', '')}"
    if not res.ok:
        head += f"  [{res.status}]"
    fig.suptitle(head, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
