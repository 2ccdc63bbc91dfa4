"""Stability margins of a controller configuration on its crane, per axis.

The loop is linearised at the nominal operating point: the payload hanging at rest on a
line of ``R_d``, viscous friction only (Coulomb's smoothed sign has no linearisation at
rest), the adaptation frozen where it starts (the FCMAC's and the feed-forward's outputs
are then constants, which move the operating point and not the loop). The plant is the
model's Jacobian (:meth:`cranectl.plant.CraneModel.linearize`) sampled with a zero-order
hold at ``ts`` (python-control's ``c2d``); the controller is the sampled law of the
config, stated below in z, together with what the conditions put in the loop:

- rates: measured, or estimated from the coordinates as the sensor does,
  ``E(z) = (1 - a) (1 - z^-1) / (ts (1 - a z^-1))``, ``a = exp(-ts / tau_v)``;
- PD / PID on (x_w, y_w, R): ``u = -(K_p + K_d E) q - K_i ts z^-1 / (1 - z^-1) q``
  (the integral holds the errors before the sample, as :func:`pid_law`);
- the swing damper's reference shift: with the lean estimate's high-pass
  ``H(z) = (1 - g_l)(1 - z^-1) / (1 - (1 - g_l) z^-1)`` on the angle, the shift
  ``delta = ts c z^-1 / (1 - (1 - ts / t_r) z^-1) H theta`` and its rate
  ``c H theta - delta / t_r`` enter the PD as a reference: ``u += K_p delta + K_d rate``
  (``c = 2 zeta sqrt(g R_d)``); in the force composition ``u += P theta + D theta_dot``
  with the rule's signed gains; the chapter's (4.9): ``u += k_p theta + k_d theta_dot +
  k_i ts z^-1 / (1 - z^-1) theta``;
- the drive: ``z^-d`` for a delay of d samples, a lag ``(1 - a_l) / (1 - a_l z^-1)``.

The loop is broken at one drive's input with the other two closed: with ``M = -K G``
(3 x 3; ``u = K y`` is the controller), ``L_i = M_ii + M_io (I - M_oo)^-1 M_oi``. The
gain and phase margins are python-control's (:func:`control.stability_margins` on
``L_i``'s frequency response up to the Nyquist frequency, read by its interpolating
frequency-response method; :func:`frd_margins` does the same reading with the
interpolant evaluated over the whole grid at once, and ``tests/analysis`` checks the two
agree); the delay margin is the phase margin over its crossover frequency, in
samples. Saturation, rate limits, the
clip on the damper's shift and the learning are not in it: these are the margins of
the loop the config starts with, small signals about the nominal.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ._layout import DEFAULT_TS

AXES = ("x_w", "y_w", "R")


@dataclass(frozen=True)
class Margins:
    axis: str
    gain_db: float  # inf: no phase crossover
    phase_deg: float  # inf: no gain crossover
    delay_samples: float
    w_gain: float  # rad/s, the phase crossover (where the gain margin is read)
    w_phase: float  # rad/s, the gain crossover


def _lin_plant(params, R_d: float, ts: float):
    import control

    from .plant import CraneModel

    lin = CraneModel(params.viscous_only())
    x0 = np.zeros(10)
    x0[4] = R_d
    A, B = lin.linearize(x0, lin.hanging_force())
    sysc = control.ss(A, B, np.eye(10), np.zeros((10, 3)))
    return control.c2d(sysc, ts, method="zoh")


@functools.lru_cache(maxsize=64)
def _plant_response(params, R_d: float, ts: float, n: int):
    """``(omega, z, G(z))`` of the sampled plant at ``n`` frequencies up to Nyquist (read
    only; kept for the next config on the same crane and line, as a search asks)."""
    G = _lin_plant(params, R_d, ts)
    w = np.logspace(-2, math.log10(math.pi / ts), n)
    w[-1] = math.pi / ts * (1 - 1e-9)
    z = np.exp(1j * w * ts)
    Gz = np.moveaxis(G(z), -1, 0)  # (n, 10, 3)
    for a in (w, z, Gz):
        a.flags.writeable = False
    return w, z, Gz


def _controller_response(cfg, params, R_d, ts, sensing, z):
    """K(z) (3 x 10) at the points ``z``: u = K y with y the full state's sample
    (positions, and rates where the sensor passes them)."""
    n = len(z)
    K = np.zeros((n, 3, 10), dtype=complex)
    zi = 1.0 / z
    if sensing is not None and sensing.estimate_rates:
        a = math.exp(-ts / sensing.tau_v)
        E = (1 - a) * (1 - zi) / (ts * (1 - a * zi))
    else:
        E = None

    def rate_of(i):  # (column, factor) pairs giving the rate of coordinate i
        return [(i, E)] if E is not None else [(5 + i, np.ones(n))]

    p, a_cfg = cfg.position, cfg.antiswing
    integ = ts * zi / (1 - zi)
    for k, i in enumerate((0, 1, 4)):
        K[:, k, i] += -p.kp[k] - (p.ki[k] * integ if p.kind == "pid" else 0.0)
        for col, f in rate_of(i):
            K[:, k, col] += -p.kd[k] * f
    if a_cfg.kind == "damper":
        g = params.g
        for k in range(2):
            c = 2.0 * a_cfg.zeta[k] * math.sqrt(g * R_d)
            ang = 2 + k
            if a_cfg.composition == "reference":
                tl = a_cfg.lean_filter
                gl = 0.0 if math.isinf(tl) else -math.expm1(-ts / tl)
                H = (1 - gl) * (1 - zi) / (1 - (1 - gl) * zi) if gl else np.ones(n)
                rho = 1.0 - ts / a_cfg.t_return
                D = ts * c * zi / (1 - rho * zi) * H
                rate = c * H - D / a_cfg.t_return
                K[:, k, ang] += p.kp[k] * D + p.kd[k] * rate
            else:
                w2 = g / R_d
                P, Dg = p.kd[k] * c, -p.kp[k] * c / w2
                K[:, k, ang] += P
                for col, f in rate_of(ang):
                    K[:, k, col] += Dg * f
    elif a_cfg.kind == "chapter":
        for k in range(2):
            ang = 2 + k
            K[:, k, ang] += a_cfg.kp[k] + a_cfg.ki[k] * integ
            for col, f in rate_of(ang):
                K[:, k, col] += a_cfg.kd[k] * f
    return K


def loop_responses(cfg, params, R_d: float = 0.6, ts: float = DEFAULT_TS,
                   conditions=None, n: int = 4000):
    """``(omega, L)``: the frequencies [rad/s] up to Nyquist and the three broken-loop
    responses ``L[:, i]`` (module docstring)."""
    from .sim.conditions import conditions as _conditions

    if getattr(cfg, "is_baseline", False):
        raise ValueError(f"the margins are worked out for a composite config; {cfg.name!r} is "
                         f"of kind {cfg.kind!r}")
    cond = _conditions(conditions)
    w, z, Gz = _plant_response(params, float(R_d), float(ts), int(n))
    K = _controller_response(cfg, params, R_d, ts, cond.sensing, z)
    Dly = np.ones(len(z), dtype=complex)
    d = cond.drive
    if d is not None:
        Dly = Dly * z ** (-d.delay)
        if d.tau > 0:
            al = math.exp(-ts / d.tau)
            Dly = Dly * (1 - al) / (1 - al / z)
    M = -np.einsum("nij,njk->nik", K, Gz) * Dly[:, None, None]
    L = np.empty((len(z), 3), dtype=complex)
    for i in range(3):
        o = [j for j in range(3) if j != i]
        Moo = M[:, o][:, :, o]
        inv = np.linalg.solve(np.eye(2)[None] - Moo, M[:, o, i][:, :, None])[:, :, 0]
        L[:, i] = M[:, i, i] + np.einsum("nj,nj->n", M[:, i, o], inv)
    return w, L


def margins(cfg, params, R_d: float = 0.6, ts: float = DEFAULT_TS,
            conditions=None, n: int = 4000) -> list[Margins]:
    """The gain, phase and delay margins of each axis (see the module docstring), read
    from the loop's response at ``n`` frequencies (1000 give the same margins to about
    1e-6 on the packaged configs, at a fifth of the cost)."""
    return list(_margins_of(cfg, params, R_d, ts, conditions, n, range(len(AXES))).values())


def frd_margins(resp, omega) -> tuple[float, float, float, float]:
    """``(gm, pm, w_pc, w_gc)`` of the SISO loop whose frequency response is ``resp`` at
    the increasing frequencies ``omega``: the gain margin (a ratio) and the phase margin
    [deg] with their crossover frequencies, as :func:`control.stability_margins` returns
    them for ``control.frd(resp, omega, smooth=True)``, read the same way: the same
    interpolating spline through the response's real and imaginary parts (scipy's
    ``splprep``, the weights and degree of python-control's ``FRD``), the crossings'
    brackets from the signs at the grid points, each crossing found by ``brentq`` on the
    spline, the margin nearest 0 dB / 0 deg kept. python-control evaluates the spline one
    frequency at a time; here the grid is evaluated in one call, about 20 times faster,
    which the stabiliser and the tuner's margins term need. The stability margin (the
    distance to -1), which nothing here reads, is not computed."""
    from scipy.interpolate import splev, splprep
    from scipy.optimize import brentq

    resp = np.asarray(resp, dtype=complex)
    omega = np.asarray(omega, dtype=float)
    tck, _u = splprep(u=omega, x=[resp.real, resp.imag], w=1.0 / (np.abs(resp) + 0.001),
                      s=0.0, k=3 if omega.size > 3 else omega.size - 1)

    def at(w):
        re, im = splev(w, tck, der=0)
        return np.asarray(re) + 1j * np.asarray(im)

    def arg(w):  # the phase from -180 deg
        return np.angle(-at(w))

    def mod(w):  # |L| - 1
        return np.abs(at(w)) - 1

    grid = at(omega)
    i = np.where(np.diff(np.sign(np.angle(-grid))))[0]
    i = i[np.real(grid[i]) <= 0]
    w180 = np.array([brentq(arg, omega[k], omega[k + 1]) for k in i])
    i = np.where(np.diff(np.sign(np.abs(grid) - 1)))[0]
    wc = np.array([brentq(mod, omega[k], omega[k + 1]) for k in i])
    with np.errstate(all="ignore"):  # |L| = 0 gives an infinite margin
        gm_all = 1.0 / np.abs(at(w180)) if w180.size else np.empty(0)
        if gm_all.size and not np.isinf(gm_all).all():
            j = int(np.flatnonzero(np.abs(np.log(gm_all))
                                   == np.min(np.abs(np.log(gm_all))))[0])
            gm, wpc = float(gm_all[j]), float(w180[j])
        else:
            gm, wpc = math.inf, math.nan
    if wc.size:
        pm_all = np.remainder(np.angle(at(wc), deg=True), 360.0) - 180.0
        j = int(np.flatnonzero(np.abs(pm_all) == np.min(np.abs(pm_all)))[0])
        pm, wgc = float(pm_all[j]), float(wc[j])
    else:
        pm, wgc = math.inf, math.nan
    return gm, pm, wpc, wgc


def _margins_of(cfg, params, R_d, ts, conditions, n, which) -> dict[int, Margins]:
    """:func:`margins` of the axes ``which`` only (indices into :data:`AXES`), by index:
    reading them is the cost (the loop's response is cheap), and a search that asks
    about one axis need not read the others."""
    w, L = loop_responses(cfg, params, R_d, ts, conditions, n=n)
    out = {}
    for i in sorted(which):
        gm, pm, wpc, wgc = frd_margins(L[:, i], w)
        # frd_margins gives floats: an infinite margin, a NaN frequency where none is read
        gm_db = 20 * math.log10(gm) if math.isfinite(gm) and gm > 0 else math.inf
        pm = pm if math.isfinite(pm) else math.inf
        wgc = wgc if math.isfinite(wgc) else math.nan
        dm = math.radians(pm) / wgc / ts if math.isfinite(pm) and wgc > 0 else math.inf
        out[i] = Margins(AXES[i], gm_db, pm, dm, wpc if math.isfinite(wpc) else math.nan, wgc)
    return out


def table(ms: list[Margins]) -> str:
    """The margins as a plain-text table."""
    lines = [f"{'axis':<6}{'gain margin [dB]':>18}{'phase margin [deg]':>20}"
             f"{'delay margin [samples]':>24}{'crossover [rad/s]':>19}"]
    for m in ms:
        lines.append(f"{m.axis:<6}{m.gain_db:>18.1f}{m.phase_deg:>20.1f}"
                     f"{m.delay_samples:>24.2f}{m.w_phase:>19.2f}")
    return "\n".join(lines)


def meets(ms: list[Margins], gain_db: float = 6.0, phase_deg: float = 30.0,
          delay_samples: float = 3.0) -> bool:
    """True when every axis has at least these margins."""
    return all(m.gain_db >= gain_db and m.phase_deg >= phase_deg
               and m.delay_samples >= delay_samples for m in ms)


#: The margins a loop should keep: gain [dB], phase [deg], delay [samples] (the tuner's
#: ``--margins`` default and what ``cranectl margins`` reports against).
TARGETS = (6.0, 30.0, 3.0)


def split_delay(conditions, targets=TARGETS):
    """``(conditions, targets)`` with the command delay taken out of the loop and put into
    the delay target, which becomes at least one sample over that delay: a loop that keeps
    ``d + 1`` samples of delay margin without the delay keeps one with it, and its gain
    and phase margins are read on the loop without the delay's phase. The conditions are
    a name, a :class:`~cranectl.sim.conditions.Conditions` or None (ideal)."""
    from dataclasses import replace

    from .sim.conditions import conditions as _conditions

    cond = _conditions(conditions)
    g, p, d = targets
    if cond.drive is not None and cond.drive.delay:
        delay = cond.drive.delay
        cond = replace(cond, drive=replace(cond.drive, delay=0),
                       name=f"{cond.name} without its delay")
        d = max(d, delay + 1.0)
    return cond, (g, p, d)


def operating_lines(params) -> tuple[float, ...]:
    """The shortest, the middle and the longest line of the crane's line range [m]: the
    lines the margins are read at for the whole range (the swing's frequency is highest at
    the shortest, the loop's coupling to it strongest where the pendulum nears the
    crossover)."""
    lo, hi = params.limits.R
    return tuple(sorted({float(lo), 0.5 * (lo + hi), float(hi)}))


def shortfalls(cfg, params, ts: float = DEFAULT_TS, conditions=None, targets=TARGETS,
               lines=None, n: int = 1000) -> list[str]:
    """The margins ``cfg`` misses on crane ``params`` under ``conditions``, read at
    ``lines`` (default :func:`operating_lines`) with the delay handled by
    :func:`split_delay`: one line per (line, axis) that misses a target, naming the
    margins; empty when every axis keeps them at every line. Small-signal margins about the
    hanging payload with the adaptation frozen: a loop that misses them may still run
    (the drives' saturation and the learning are not in them), one that keeps them is not
    proven to (see the module docstring)."""
    cond, (g, p, d) = split_delay(conditions, targets)
    out = []
    for R in (operating_lines(params) if lines is None else lines):
        for m in margins(cfg, params, R, ts, cond, n=n):
            miss = []
            if not m.gain_db >= g:
                miss.append(f"gain {m.gain_db:.2f} dB < {g:g}")
            if not m.phase_deg >= p:
                miss.append(f"phase {m.phase_deg:.2f} deg < {p:g}")
            if not m.delay_samples >= d:
                miss.append(f"delay {m.delay_samples:.2f} samples < {d:g}")
            if miss:
                out.append(f"{m.axis} at a {R:g} m line: " + ", ".join(miss))
    return out


#: The margins :func:`stabilise` gives a loop it retunes: gain [dB], phase [deg], delay
#: [samples over the conditions' own]; a stable loop with a little room, not the
#: :data:`TARGETS` a tuned loop should keep.
STABLE = (2.0, 10.0, 1.0)


def stabilise(cfg, params, ts: float = DEFAULT_TS, conditions=None, targets=STABLE,
              lines=None, n: int = 300):
    """``(config, changes)``: ``cfg`` with the position gains lowered on every axis whose
    loop is unstable on crane ``params`` under ``conditions`` at some line of ``lines``
    (default :func:`operating_lines`), until it keeps ``targets`` there; ``changes`` says
    what moved, one line per axis (empty: every loop was stable, the config is as it was).

    An axis's loop is unstable when its gain or phase margin is not above 0 or its delay
    margin (without the conditions' delay) is under that delay. Its gains are read as a
    natural frequency and a damping ratio on the mass ``m`` its drive moves, the drive's
    viscous friction ``b`` included: ``w = sqrt(K_p / m)``, ``zeta = (K_d + b) / (2 sqrt(K_p
    m))``. They are lowered along ``w x 0.85^i`` (i = 0, 1, ...), and at each ``w`` the
    damping tried at ``zeta``, then at most 1, then at most 0.7 (a loop damped hard through
    an estimated rate is a stiff loop above the estimate's bandwidth), the first that keeps
    the targets taken: ``K_p = m w^2``, ``K_d = max(2 zeta m w - b, 2 zeta m w / 20)``,
    ``K_i x (w / w_0)^3``. The axes are lowered together, one step at a time each while it
    misses, since each loop's margins are read with the other two closed. Composite
    configs only (the margins are worked out for them)."""
    from dataclasses import replace

    from .control.fit import moved_masses

    if getattr(cfg, "is_baseline", False):
        return cfg, []
    from .sim.conditions import conditions as _conditions

    given = _conditions(conditions)
    delay = float(given.drive.delay) if given.drive is not None else 0.0
    cond, (g, p, d) = split_delay(given, targets)
    lines = operating_lines(params) if lines is None else tuple(lines)
    m = moved_masses(params)
    b = tuple(float(v) for v in params.friction.viscous)
    pos = cfg.position
    w0 = [math.sqrt(k / mk) for k, mk in zip(pos.kp, m)]
    z0 = [(kd + bk) / (2 * math.sqrt(kp * mk)) for kp, kd, bk, mk in zip(pos.kp, pos.kd, b, m)]
    cands = [[(0.85 ** i, z) for i in range(60)
              for z in sorted({z0[k], min(z0[k], 1.0), min(z0[k], 0.7)}, reverse=True)]
             for k in range(3)]

    def design(idx):
        kp, kd, ki = [], [], []
        for k in range(3):
            if idx[k] == 0:  # as it was, exactly
                kp.append(pos.kp[k])
                kd.append(pos.kd[k])
                ki.append(pos.ki[k])
                continue
            s, z = cands[k][idx[k]]
            w = w0[k] * s
            kp.append(m[k] * w * w)
            kd.append(max(2 * z * m[k] * w - b[k], 2 * z * m[k] * w / 20))
            ki.append(pos.ki[k] * s ** 3)
        return replace(cfg, position=replace(pos, kp=tuple(kp), kd=tuple(kd), ki=tuple(ki)))

    def axes(c, bad, among=range(3)) -> set[int]:
        # the axes of ``among`` where ``bad`` holds at some line; an axis found is not
        # read at the lines after (the answer is the same, for a third of the reading)
        found, left = set(), set(among)
        for R in lines:
            if not left:
                break
            found |= {k for k, mg in _margins_of(c, params, R, ts, cond, n, left).items()
                      if bad(mg)}
            left -= found
        return found

    def unstable(mg):
        return not (mg.gain_db > 0 and mg.phase_deg > 0 and mg.delay_samples >= delay)

    def misses(mg):
        return not meets([mg], g, p, d)

    idx = [0, 0, 0]
    need = axes(cfg, unstable)
    if not need:
        return cfg, []
    new = design(idx)
    while True:
        short = axes(new, misses, need)
        movable = {k for k in short if idx[k] < len(cands[k]) - 1}
        if not movable:
            break
        for k in movable:
            idx[k] += 1
        new = design(idx)
    changes = []
    for k in sorted(need):
        s, z = cands[k][idx[k]]
        changes.append(f"{AXES[k]}: unstable under the {given.name} "
                       f"conditions; natural frequency {w0[k]:.3g} -> {w0[k] * s:.3g} rad/s, "
                       f"damping ratio {z0[k]:.3g} -> {z:.3g} (K_p {pos.kp[k]:.4g} -> "
                       f"{new.position.kp[k]:.4g} N/m, K_d {pos.kd[k]:.4g} -> "
                       f"{new.position.kd[k]:.4g} N s/m)"
                       + ("" if not short or k not in short else
                          "; still short of the margins at the lowest step"))
    return new, changes
