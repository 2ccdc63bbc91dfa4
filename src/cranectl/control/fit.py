"""Does a controller config fit a crane, and carrying a config onto another crane.

A :class:`~cranectl.control.config.ControllerConfig` is made for one crane: its force
limits, compensator input ranges, gains and priors are in that crane's newtons and
metres. :func:`check_fit` compares a config with the crane it is about to run on and
returns what does not fit, each as a :class:`Misfit` of level ``error`` (the run is
refused: the config counts on force the drives cannot give, cannot hold the load, or
its compensator does not see the crane's travel) or ``warning`` (suspicious: it may
still run). :func:`adapt_config` carries a config made for crane A onto crane B by the
rule stated in its docstring (the guide "Configs and tuning" repeats it).

The checks (``m`` the moved mass of an axis: rail ``M_s + M_w + M_c``, cart
``M_w + M_c``, line ``M_c``):

- *drives* (error): a config force limit beyond the crane's drive limit on that axis; a
  hoist limit (config or drive) that cannot hold the payload's weight ``M_c g``;
  (warning) a config that uses under 10 % of a drive;
- *ranges* (error): under half of the crane's travel, line range or speed range inside
  the compensator's input range; (warning) under 95 %, or the input range over five
  times the crane's (its rules cannot tell the crane's states apart); the config's own
  travel, line range and speeds differing from the crane's by more than 1 %;
- *prior* (warning): a line network's initial weight ``w_init`` (its prior on the
  payload's weight) off the crane's ``M_c g`` by more than half;
- *sample time* (error): fewer than 4 samples per period of the swing at the shortest
  line, ``2 pi sqrt(R_lo / g)``; (warning) fewer than 20;
- *gains* (warning): a position loop faster than its sampling, ``sqrt(K_p / m) ts > 2``
  (gains made for a lighter crane; the drive's saturation and friction can still hold
  such a loop, so it is not refused).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .._layout import DEFAULT_TS

AXES = ("x", "y", "R")


@dataclass(frozen=True)
class Misfit:
    """One thing about a config that does not fit the crane: ``level`` ``"error"``
    (refused) or ``"warning"``, and what, in one line naming the value."""

    level: str
    what: str

    def __str__(self) -> str:
        return self.what


def moved_masses(params) -> tuple[float, float, float]:
    """Mass [kg] each drive moves: rail (everything), cart (cart and payload), line
    (payload and the hoist's inertia referred to the line, ``J_R``)."""
    return (params.M_s + params.M_w + params.M_c, params.M_w + params.M_c,
            params.M_c + getattr(params, "J_R", 0.0))


def swing_period(params) -> float:
    """Period [s] of the swing at the crane's shortest line (the fastest swing)."""
    return 2 * math.pi * math.sqrt(params.limits.R[0] / params.g)


def _crane_ranges(params) -> dict[str, tuple[float, float]]:
    lim = params.limits
    v = lim.v_max
    return {"x_w": lim.x, "y_w": lim.y, "R": lim.R, "x_w_dot": (-v[0], v[0]),
            "y_w_dot": (-v[1], v[1]), "R_dot": (-v[2], v[2])}


def check_fit(cfg, params, ts: float = DEFAULT_TS) -> list[Misfit]:
    """What of ``cfg`` does not fit the crane ``params`` at sample time ``ts`` [s] (see
    the module docstring); empty if everything fits."""
    if not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts > 0):
        raise ValueError(f"ts must be a sample time > 0 s, got {ts!r}")
    out: list[Misfit] = []

    def err(msg):
        out.append(Misfit("error", msg))

    def warn(msg):
        out.append(Misfit("warning", msg))

    lim, drv = cfg.limits, params.limits.u_max
    weight = params.M_c * params.g
    for k, a in enumerate(AXES):
        top = max(abs(lim.u_min[k]), abs(lim.u_max[k]))
        for key, v in ((f"u_max[{k}]", lim.u_max[k]), (f"u_min[{k}]", lim.u_min[k])):
            if abs(v) > drv[k] * (1 + 1e-9):
                err(f"limits.{key} = {v:g} N is beyond the crane's {a} drive limit {drv[k]:g} N")
        if top < 0.1 * drv[k]:
            warn(f"limits on {a} (|u| <= {top:g} N) use under 10 % of the crane's drive "
                 f"({drv[k]:g} N): a config for a smaller crane?")
    if drv[2] < weight:
        err(f"the crane's hoist drive ({drv[2]:g} N) cannot hold the payload's weight "
            f"M_c g = {weight:g} N")
    elif lim.u_min[2] > -weight:
        err(f"limits.u_min[2] = {lim.u_min[2]:g} N cannot hold the payload's weight "
            f"M_c g = {weight:g} N (F_R = -M_c g holds it)")
    crane = _crane_ranges(params)
    for a in AXES:
        net = getattr(cfg.compensator, a)
        if cfg.is_baseline or cfg.position.kind not in ("pd+fcmac", "pd+switching"):
            break
        for name, lo, hi in zip(net.inputs, net.lo, net.hi):
            if name not in crane:
                continue
            c0, c1 = crane[name]
            inside = max(0.0, min(hi, c1) - max(lo, c0)) / (c1 - c0)
            what = (f"compensator.{a}: input {name}'s range [{lo:g}, {hi:g}] covers "
                    f"{100 * inside:.0f} % of the crane's [{c0:g}, {c1:g}]")
            if inside < 0.5:
                err(what)
            elif inside < 0.95:
                warn(what)
            elif (hi - lo) > 5 * (c1 - c0):
                warn(f"compensator.{a}: input {name}'s range [{lo:g}, {hi:g}] is "
                     f"{(hi - lo) / (c1 - c0):.3g} times the crane's [{c0:g}, {c1:g}]: its "
                     f"rules cannot tell the crane's states apart")
        if a == "R" and net.w_init != 0 and abs(net.w_init - weight) > 0.5 * weight:
            warn(f"compensator.R.w_init = {net.w_init:g} N (the line network's prior) is far "
                 f"from this payload's weight M_c g = {weight:g} N")
    aff = cfg.adaptive_ff
    if aff.active:
        for k, (m0, m) in enumerate(zip(aff.m0, moved_masses(params))):
            if m0 != 0 and abs(m0 - m) > 0.5 * m:
                warn(f"adaptive_ff.m0[{k}] = {m0:g} kg (the feed-forward's prior) is far from "
                     f"the mass this crane's {AXES[k]} drive moves, {m:g} kg")
    pl = params.limits
    for key, mine, theirs in (("x", lim.x, pl.x), ("y", lim.y, pl.y), ("R", lim.R, pl.R),
                              ("v_max", lim.v_max, pl.v_max)):
        scale = max(abs(v) for v in theirs)
        if any(abs(p - q) > 0.01 * scale for p, q in zip(mine, theirs)):
            warn(f"limits.{key} = {list(mine)} differs from the crane's {list(theirs)}: the "
                 f"config was made for another crane")
    T = swing_period(params)
    n = T / ts
    if n < 4:
        err(f"ts = {ts:g} s gives {n:.2g} samples per swing period ({T:.3g} s at the shortest "
            f"line, {pl.R[0]:g} m): under 4, the swing cannot be controlled")
    elif n < 20:
        warn(f"ts = {ts:g} s gives {n:.2g} samples per swing period ({T:.3g} s at the shortest "
             f"line, {pl.R[0]:g} m): under 20")
    p = cfg.position
    for k, (a, m) in enumerate(zip(AXES, moved_masses(params))):
        if cfg.kind in ("lqr+i", "smc"):
            break  # no position gains: designed on the crane it runs on
        w = math.sqrt(p.kp[k] / m) * ts
        if w > 2:
            warn(f"position.kp[{k}] = {p.kp[k]:g} N/m on the {m:g} kg the {a} drive moves: "
                 f"sqrt(K_p / m) ts = {w:.3g} at ts = {ts:g} s, above 2: beyond what the "
                 f"sampled loop can follow (gains made for a lighter crane?)")
    return out


def errors(misfits) -> list[Misfit]:
    return [m for m in misfits if m.level == "error"]


def fit_message(cfg, params, misfits) -> str:
    """One line refusing ``cfg`` on ``params`` for its errors."""
    errs = errors(misfits)
    return (f"config {cfg.name!r} does not fit crane {params.name!r}: "
            + "; ".join(str(e) for e in errs)
            + " (carry it over with: cranectl config adapt CONFIG --plant CRANE --from ITS_CRANE)")


def adapt_config(cfg, source, target):
    """``cfg``, made for crane ``source``, carried onto crane ``target`` (both
    :class:`~cranectl.plant.CraneParams`). The rule, per axis ``k`` with ``r_k`` the
    ratio (target over source) of the moved mass (:func:`moved_masses`), ``f_k`` of the
    drive limit, ``L_k`` of the travel (line range on R), ``v_k`` of the top speed:

    - *limits from the drives*: force limits the same fraction of the drive as before
      (``u x f_k``), force-rate limits ``x f_k`` (the same time to full force); the
      travel, line range and speeds the target's;
    - *gains scaled by moved mass, for the same bandwidth and damping*: ``K_p, K_i x r_k``
      (the same ``sqrt(K_p / m)``), ``K_d -> r_k (K_d + b_k) - b'_k`` with ``b, b'`` the
      source's and the target's viscous friction on that axis (the loop's damping ratio
      ``(K_d + b) / (2 sqrt(K_p m))``, the drive's own friction included, the same; never
      under ``r_k K_d / 20``), the chapter anti-swing law's gains ``x r`` of its axis, the
      constant feed-forward ``x f_k``;
    - *ranges from the travel and line range*: a position input (x_w, y_w, R) mapped
      affinely from the source's travel onto the target's, a speed input ``x v_k``, an
      error input ``x L_k``, swing angles as they are and their rates ``x`` the ratio of
      the swing frequencies at the middle of the line ranges;
    - *learning*: ``k_w x f_k / L_k`` (the same fraction of the force range learned in
      the same time at the same fraction of the error range), ``k_c, k_b x 1 / f_k^2``
      (the premise gains' scaling with the output's spread);
    - *priors from the payload's weight*: the line network's ``w_init x`` the ratio of
      the payloads' weights ``M_c g``, the X and Y networks' ``x f_k``;
    - the adaptive feed-forward's prior (``adaptive_ff.m0, fv0, fc0, b0``): the masses
      ``x r_k``, the friction ``x`` the ratio of the cranes' friction coefficients on
      that axis (as they are where the source has none), the constant force ``x f_k``;
      its adaptation times ``tau x max(1, T)``, ``T`` the ratio of the swing periods at
      the middle of the line ranges (``1 / w`` below): the law's regressor has no swing
      in it, so the swing is what it must not chase, and its times must stay long beside
      the swing's period. On a crane with a slower swing they are lengthened with it; on
      one with a faster swing they stay as they are. That they then could be shorter is
      the tuner's to find, not the rule's (so adapting there and back lengthens them by
      the larger of the two ratios);
    - the damper's damping ratios and times as they are, its ``max_shift x`` the travel
      ratio; the name gets ``-on-<target>``.

    The baseline kinds (:data:`cranectl.control.config.KINDS`) take the same rule where
    it applies (limits; the PID's gains of ``pid+ff`` and the shapers ``x r_k``, ``K_d``
    too: their drive feed-forward cancels the nominal friction, so ``K_d`` alone damps the
    loop; that is how :func:`cranectl.campaigns.baselines.pid_ff_gains` sets them on any
    crane; the shaper's V as it is) and, for their own sections:

    - ``lqr+i``: each tolerance ``x`` Bryson's tolerance on the adapted limits over
      Bryson's on the config's own (:func:`cranectl.control.registry.lqi_tolerances`):
      weights by Bryson's rule become Bryson's rule on the target's limits, a tolerance
      set by hand keeps its ratio to the rule's;
    - ``smc``: its law is written in accelerations on the nominal model it is built on
      (the target's masses, friction and g), so its rates ``c1, c2, kappa, c_R,
      kappa_R`` and ``margin`` stay; ``a`` [rad/m] ``x 1 / L`` (``L`` the shorter of the
      two travel ratios), the line's ``eta_R`` [m/s^2] and ``phi_R`` [m/s] ``x v_R``, the
      swing's ``phi`` [rad/s] ``x w`` and ``eta`` [rad/s^2] ``x w^2`` (``w`` the ratio
      of the swing frequencies above).
    """
    from .config import LimitsConfig

    sl, tl = source.limits, target.limits
    r = [t / s for t, s in zip(moved_masses(target), moved_masses(source))]
    f = [t / s for t, s in zip(tl.u_max, sl.u_max)]
    span = lambda rng: rng[1] - rng[0]  # noqa: E731
    L = [span(tl.x) / span(sl.x), span(tl.y) / span(sl.y), span(tl.R) / span(sl.R)]
    v = [t / s for t, s in zip(tl.v_max, sl.v_max)]
    mid = lambda lim, g: math.sqrt(g / ((lim.R[0] + lim.R[1]) / 2))  # noqa: E731
    w_swing = mid(tl, target.g) / mid(sl, source.g)
    weight = (target.M_c * target.g) / (source.M_c * source.g)

    def mul(vals, fac):
        return tuple(float(a) * b for a, b in zip(vals, fac))

    p = cfg.position
    b_s, b_t = source.friction.viscous, target.friction.viscous
    if cfg.is_baseline:  # its feed-forward cancels the nominal friction: K_d is the damping
        kd = mul(p.kd, r)
    else:
        kd = tuple(max(rk * d / 20, rk * (d + bs) - bt)
                   for rk, d, bs, bt in zip(r, p.kd, b_s, b_t))
    pos = replace(p, kp=mul(p.kp, r), kd=kd, ki=mul(p.ki, r),
                  feedforward=mul(p.feedforward, f))
    lim = cfg.limits
    limits = LimitsConfig(u_min=mul(lim.u_min, f), u_max=mul(lim.u_max, f),
                          rate_max=mul(lim.rate_max, f), x=tl.x, y=tl.y, R=tl.R, v_max=tl.v_max)
    src = {"x_w": sl.x, "y_w": sl.y, "R": sl.R}
    dst = {"x_w": tl.x, "y_w": tl.y, "R": tl.R}
    speed = {"x_w_dot": v[0], "y_w_dot": v[1], "R_dot": v[2]}
    err_scale = {"e_x_w": L[0], "e_y_w": L[1], "e_R": L[2]}

    def move(name, x):
        if name in src:
            (a0, a1), (b0, b1) = src[name], dst[name]
            return b0 + (x - a0) * (b1 - b0) / (a1 - a0)
        if name in speed:
            return x * speed[name]
        if name in err_scale:
            return x * err_scale[name]
        if name in ("alpha_dot", "beta_dot"):
            return x * w_swing
        return x  # alpha, beta

    nets = {}
    for k, a in enumerate(AXES):
        n = getattr(cfg.compensator, a)
        w0 = n.w_init * (weight if a == "R" else f[k])
        nets[a] = replace(n, lo=tuple(move(i, x) for i, x in zip(n.inputs, n.lo)),
                          hi=tuple(move(i, x) for i, x in zip(n.inputs, n.hi)),
                          k_w=n.k_w * f[k] / L[k], k_c=n.k_c / f[k] ** 2, k_b=n.k_b / f[k] ** 2,
                          w_init=w0)
    comp = replace(cfg.compensator, **nets)
    s = cfg.antiswing
    shift = s.max_shift * min(L[0], L[1]) if math.isfinite(s.max_shift) else s.max_shift
    anti = replace(s, kp=mul(s.kp, r[:2]), kd=mul(s.kd, r[:2]), ki=mul(s.ki, r[:2]),
                   max_shift=shift)
    aff = cfg.adaptive_ff
    sf, tf = source.friction, target.friction
    fv_r = [b / a if a > 0 else 1.0 for b, a in zip(tf.viscous, sf.viscous)]
    fc_r = [b / a if a > 0 else 1.0 for b, a in zip(tf.coulomb, sf.coulomb)]
    aff = replace(aff, v_eps=aff.v_eps * min(v), m0=mul(aff.m0, r), fv0=mul(aff.fv0, fv_r),
                  fc0=mul(aff.fc0, fc_r), b0=mul(aff.b0, f),
                  tau=tuple(t * max(1.0, 1.0 / w_swing) for t in aff.tau))
    extra = {}
    if cfg.kind == "lqr+i":
        from ..campaigns.baselines import lqi_tolerances

        def bryson(lim):
            sym = tuple(max(abs(a), abs(b)) for a, b in zip(lim.u_min, lim.u_max))
            return lqi_tolerances(replace(lim, u_min=tuple(-u for u in sym), u_max=sym))

        old, new = bryson(cfg.limits), bryson(limits)
        extra["lqr"] = replace(cfg.lqr, **{n: tuple(t * b / a for t, a, b in zip(
            getattr(cfg.lqr, n), old[n], new[n])) for n in ("state", "force", "integral")})
    elif cfg.kind == "smc":
        g = cfg.smc
        extra["smc"] = replace(g, a=g.a / min(L[0], L[1]), eta_R=g.eta_R * v[2],
                               phi_R=g.phi_R * v[2], phi=g.phi * w_swing,
                               eta=g.eta * w_swing ** 2)
    return replace(cfg, name=f"{cfg.name}-on-{target.name}", position=pos, compensator=comp,
                   antiswing=anti, limits=limits, adaptive_ff=aff, **extra)


__all__ = ["Misfit", "adapt_config", "check_fit", "errors", "fit_message", "moved_masses",
           "swing_period"]
