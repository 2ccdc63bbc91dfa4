"""Metrics of a run, each defined once with its unit."""

from __future__ import annotations

import numpy as np

AXES = ("x_w", "y_w", "R")  # tracked axes [m]
ANGLES = ("alpha", "beta")  # swing angles [rad]


def _rms(v):
    v = np.asarray(v)
    return float(np.sqrt(np.mean(v * v))) if v.size else float("nan")


def _max(v):
    v = np.asarray(v)
    return float(np.max(np.abs(v))) if v.size else float("nan")


def tracking_error(res, axis: str) -> np.ndarray:
    """e = actual - reference on a tracked axis [m]."""
    return res[axis] - res[axis + "_ref"]


def summary(res, t0: float = 0.0, t1: float | None = None) -> dict[str, float]:
    """RMS and max tracking error per axis [m], peak and RMS swing [deg], RMS force [N]
    and the fraction of samples at saturation per axis, over t0 <= t < t1."""
    w = res.window(t0, t1)
    out: dict[str, float] = {}
    for a in AXES:
        e = tracking_error(w, a)
        out[f"rms_e_{a}"] = _rms(e)
        out[f"max_e_{a}"] = _max(e)
    for a in ANGLES:
        out[f"peak_{a}_deg"] = float(np.degrees(_max(w[a])))
        out[f"rms_{a}_deg"] = float(np.degrees(_rms(w[a])))
    for f in ("F_x", "F_y", "F_R"):
        out[f"rms_{f}"] = _rms(w[f])
        out[f"sat_{f[2:]}"] = float(np.mean(w["sat_" + f[2:]])) if len(w) else float("nan")
    return out


def residual_swing(res, t_from: float) -> float:
    """Peak swing max(|alpha|, |beta|) [deg] from t_from to the end of the run."""
    w = res.window(t_from)
    if len(w) == 0:
        return float("nan")
    return float(np.degrees(max(_max(w["alpha"]), _max(w["beta"]))))
