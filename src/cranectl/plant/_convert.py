"""Conversions between the chapter's swing angles and the InTeCo rig's.

The rig defines alpha_I as the angle between the Y axis and the line, and beta_I as
the angle between -Z and the line's projection on the X-Z plane (hanging payload:
alpha_I = pi/2, beta_I = 0). With the chapter's (alpha, beta)::

    alpha = beta_I,   beta = pi/2 - alpha_I
"""

from __future__ import annotations

import numpy as np

HALF_PI = np.pi / 2


def to_manual_angles(alpha, beta):
    """(alpha, beta) -> (alpha_I, beta_I)."""
    return HALF_PI - np.asarray(beta), np.asarray(alpha)


def from_manual_angles(alpha_I, beta_I):
    """(alpha_I, beta_I) -> (alpha, beta)."""
    return np.asarray(beta_I), HALF_PI - np.asarray(alpha_I)


def to_manual_state(x):
    """Our state [x_w, y_w, alpha, beta, R, rates] -> the manual's
    [x_w, y_w, alpha_I, beta_I, R, rates] (same order of positions)."""
    x = np.array(x, dtype=float)
    out = x.copy()
    out[..., 2], out[..., 3] = to_manual_angles(x[..., 2], x[..., 3])
    out[..., 7], out[..., 8] = -x[..., 8], x[..., 7]
    return out


def from_manual_state(xi):
    xi = np.array(xi, dtype=float)
    out = xi.copy()
    out[..., 2], out[..., 3] = from_manual_angles(xi[..., 2], xi[..., 3])
    out[..., 7], out[..., 8] = xi[..., 8], -xi[..., 7]
    return out


def to_manual_force(F_R):
    """Our F_R (positive pays out) -> the manual's (positive winds up)."""
    return -np.asarray(F_R)


from_manual_force = to_manual_force
