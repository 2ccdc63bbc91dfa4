"""Compiled laws of the compensators beyond the dense fuzzy CMAC: PD with the tiled fuzzy
CMAC of Section 4.2 (:func:`pdtiled_law`).

Like :mod:`cranectl.control._kernels`, each law is written once, here, over flat arrays;
the Controller class calls it once per sample from Python
(:class:`TiledLaw`, which :class:`~cranectl.control.pd_fcmac.PDFCMAC` runs when its three
networks are tiled fuzzy CMACs) and the compiled closed loop
(:mod:`cranectl.sim._fast`) calls it inside its sample loop. The networks' own forward
pass and learning step are the kernels of :mod:`cranectl.fcmac._tiled` (``KERNELS``),
the same functions :class:`~cranectl.fcmac.TiledFCMAC` runs.
"""

from __future__ import annotations

import math

import numpy as np

from .._compile import njit
from ..fcmac._tiled import KERNELS as TILED
from ..fcmac._tiled import sumsq
from ._kernels import _pd_errors, _pd_output, _scaled_inputs

_jit = njit(cache=True)
_tiled_forward = TILED["forward"]
_tiled_learn = TILED["learn"]


def _k(f):
    return _jit(f) if _jit is not None else f


# ------------------------------------------------------------------ PD + tiled FCMAC

#: Per-network float entries of :func:`pdtiled_law`'s parameters before ``lo``, ``inv``.
TILED_CFG = 5
#: Per-network int entries of its ``sel`` before the shifts.
TILED_GEOM = 7


@_k
def pdtiled_law(sel, p, s, x, rq, rqd, learning, u, log, phis):
    """PD with tiled fuzzy CMAC compensation (4.14), three subsystems (X, Y, R), each a
    :class:`~cranectl.fcmac.TiledFCMAC` with one output, learning in place.

    ``sel`` (int): the inputs of each subsystem as in
    :func:`cranectl.control._kernels.pdfcmac_law` (``[n_X, n_Y, n_R, positions]``), then
    per subsystem its geometry ``[m, p, n_blocks, layer_size, memory_size (0: dense), l,
    n_weights, shifts (l)]``. ``p = [K(3), Lambda(3), ts]`` then per subsystem ``[k_w,
    k_c h^2, k_b h^2, sigma_min h, full, lo(n), inv(n)]`` (the network's ``_gains``).
    ``s`` holds per subsystem ``W (n_weights), c (l n n_blocks), sigma (l n n_blocks)``.
    ``log = [f_hat(3), r(3), |W|, |c|, |sigma| per subsystem]`` (the norms of
    :meth:`TiledFCMAC.norms`, after the step); ``phis`` (``2 l`` per subsystem) gets each
    subsystem's normalised firing of its ``l`` active fields, then their weight indices.

    Every input is checked before any network runs, every forward pass before any
    network learns: the parameters change only on a sample that succeeds. Returns 0, 1
    for a non-finite input (or filtered error while learning), 2 for a firing that is
    not finite (non-finite parameters)."""
    r = np.empty(3)
    e = np.empty(3)
    _pd_errors(p, x, rq, rqd, e, r)
    dt = p[6]
    n_tot = sel[0] + sel[1] + sel[2]
    lt = 0
    bt = 0
    go = 3 + n_tot
    for a in range(3):  # sizes of the scratch
        lt += sel[go + 5]
        bt += sel[go + 5] * sel[a]
        go += TILED_GEOM + sel[go + 5]
    sc = np.empty(n_tot)
    raw = np.empty(n_tot)
    blk = np.empty(bt, dtype=np.int64)
    idx = np.empty(lt, dtype=np.int64)
    phi = np.empty(lt)
    du = np.empty(2 * bt)
    y = np.empty(3)
    ra = np.empty(1)
    # the inputs, scaled, all checked first
    qo = 3
    po = 7
    for a in range(3):
        n = sel[a]
        _scaled_inputs(sel, qo, n, x, e, p[po + TILED_CFG:po + TILED_CFG + n],
                       p[po + TILED_CFG + n:po + TILED_CFG + 2 * n], raw[qo - 3:qo - 3 + n],
                       sc[qo - 3:qo - 3 + n])
        for j in range(n):
            if not math.isfinite(sc[qo - 3 + j]):
                return 1
        qo += n
        po += TILED_CFG + 2 * n
    if learning:
        for a in range(3):
            if not math.isfinite(r[a]):
                return 1
    # forward passes
    go = 3 + n_tot
    so = 0
    qo = 0
    lo = 0
    bo = 0
    for a in range(3):
        n = sel[a]
        m, pb, nb, layer, mem, l, nw = (sel[go], sel[go + 1], sel[go + 2], sel[go + 3],
                                        sel[go + 4], sel[go + 5], sel[go + 6])
        shifts = sel[go + TILED_GEOM:go + TILED_GEOM + l]
        nc = l * n * nb
        W = s[so:so + nw].reshape((1, nw))
        C = s[so + nw:so + nw + nc].reshape((l, n, nb))
        S = s[so + nw + nc:so + nw + 2 * nc].reshape((l, n, nb))
        if not _tiled_forward(W, C, S, sc[qo:qo + n], m, pb, shifts, nb, layer, mem,
                              blk[bo:bo + l * n].reshape((l, n)), idx[lo:lo + l],
                              phi[lo:lo + l], y[a:a + 1],
                              du[2 * bo:2 * bo + 2 * l * n].reshape((2, l, n))):
            return 2
        go += TILED_GEOM + l
        so += nw + 2 * nc
        qo += n
        lo += l
        bo += l * n
    # learning, then the norms after it
    go = 3 + n_tot
    po = 7
    so = 0
    qo = 0
    lo = 0
    bo = 0
    for a in range(3):
        n = sel[a]
        nb, l, nw = sel[go + 2], sel[go + 5], sel[go + 6]
        nc = l * n * nb
        W = s[so:so + nw].reshape((1, nw))
        C = s[so + nw:so + nw + nc].reshape((l, n, nb))
        S = s[so + nw + nc:so + nw + 2 * nc].reshape((l, n, nb))
        if learning:
            ra[0] = r[a]
            _tiled_learn(W, C, S, sc[qo:qo + n], ra, dt, blk[bo:bo + l * n].reshape((l, n)),
                         idx[lo:lo + l], phi[lo:lo + l], y[a:a + 1],
                         du[2 * bo:2 * bo + 2 * l * n].reshape((2, l, n)), p[po], p[po + 1],
                         p[po + 2], p[po + 3], p[po + 4] != 0.0)
        log[6 + 3 * a] = math.sqrt(sumsq(s[so:so + nw]))
        log[7 + 3 * a] = math.sqrt(sumsq(s[so + nw:so + nw + nc]))
        log[8 + 3 * a] = math.sqrt(sumsq(s[so + nw + nc:so + nw + 2 * nc]))
        for q in range(l):
            phis[2 * lo + q] = phi[lo + q]
            phis[2 * lo + l + q] = idx[lo + q]
        go += TILED_GEOM + l
        po += TILED_CFG + 2 * n
        so += nw + 2 * nc
        qo += n
        lo += l
        bo += l * n
    _pd_output(p, r, y, u, log)
    return 0


class TiledLaw:
    """The Python side of :func:`pdtiled_law` for a PD + FCMAC controller whose three
    networks are tiled fuzzy CMACs (``record`` off): the kernel's arrays built once from
    the controller, the networks' parameters gathered before and handed back after each
    call. :func:`plan` builds it, or returns None for any other controller."""

    def __init__(self, ctrl):
        self.nets = list(ctrl.nets)
        cfgs = [n.config for n in self.nets]
        sel = [len(t) for t in ctrl.selection] + [i for t in ctrl.selection for i in t]
        p = [ctrl.K, ctrl.Lam, [ctrl.ts]]
        for net, c in zip(self.nets, cfgs):
            m, pb, shifts, nb, layer, mem = net._geom
            sel += [m, pb, nb, layer, mem, c.n_layers, c.n_weights] + [int(v) for v in shifts]
            k_w, k_c, k_b, s_min, full = net._gains
            p += [[k_w, k_c, k_b, s_min, float(full)], c._lo, c._inv_range]
        self.sel = np.array(sel, dtype=np.int64)
        self.p = np.concatenate([np.asarray(a, dtype=float) for a in p])
        #: per subsystem 2 l: the firing of the active fields, then their indices
        self.L = np.array([2 * c.n_layers for c in cfgs], dtype=np.int64)
        self.names = tuple(["f_hat_x", "f_hat_y", "f_hat_R", "r_x", "r_y", "r_R"]
                           + [f"norm_{k}_{a}" for a in ("x", "y", "R")
                              for k in ("W", "c", "sigma")])

    @staticmethod
    def plan(ctrl):
        from ..fcmac import TiledFCMAC

        if ctrl.record or not all(type(n) is TiledFCMAC for n in ctrl.nets):
            return None
        cfgs = [n.config for n in ctrl.nets]
        if [c.n_inputs for c in cfgs] != [len(t) for t in ctrl.selection] \
                or any(c.n_outputs != 1 for c in cfgs):
            return None
        return TiledLaw(ctrl)

    def state(self) -> np.ndarray:
        """The networks' parameters as the kernel's ``s`` (a new array)."""
        return np.concatenate([a.ravel() for n in self.nets for a in (n.W, n.c, n.sigma)])

    def set_state(self, s: np.ndarray, phis: np.ndarray | None = None) -> None:
        """The networks take the parameters in ``s`` (views: ``s`` must be the caller's to
        give away) and, with ``phis``, the firing of their last step."""
        o = q = 0
        for net in self.nets:
            c = net.config
            nw, nc, l = c.n_weights, net.c.size, c.n_layers
            net.W = s[o:o + nw].reshape(1, nw)
            net.c = s[o + nw:o + nw + nc].reshape(net.c.shape)
            net.sigma = s[o + nw + nc:o + nw + 2 * nc].reshape(net.sigma.shape)
            net._key = None
            if phis is not None:
                net._last_phi = phis[q:q + l].copy()
                net._last_idx = phis[q + l:q + 2 * l].astype(np.int64)
            o += nw + 2 * nc
            q += 2 * l

    def __call__(self, ctrl, x, ref):
        s = self.state()
        phis = np.empty(int(self.L.sum()))
        u, lg = np.empty(3), np.empty(len(self.names))
        x = np.asarray(x, dtype=float)
        bad = pdtiled_law(self.sel, self.p, s, x, ref.q, ref.qd, bool(ctrl.learning), u, lg,
                          phis)
        if bad:
            what = "a finite state" if bad == 1 else "finite parameters"
            raise ValueError(f"PDFCMAC {ctrl.name}: the tiled compensator needs {what}, "
                             f"got x={x!r}")
        self.set_state(s, phis)
        ctrl.log = dict(zip(self.names, lg.tolist()))
        return u


__all__ = ["TiledLaw", "pdtiled_law"]
