"""Position PD with fuzzy CMAC compensation, eq. (4.14):

    tau = -K r - f_hat,   r = (x_dot - x_d_dot) + Lambda (x - x_d),   f_hat = W_hat Phi(s)

on the actuated axes (x_w, y_w, R), with ``K = K_d`` and ``Lambda = K_d^-1 K_p`` so that
``-K r = -K_p e - K_d e_dot`` is the chapter's PD law. Three compensator subsystems, one
per axis, with the antecedents of (4.12) (the printed (4.12) lists x_w_dot twice; the
first is x_w, as in the Y subsystem):

    X: (x_w, alpha, x_w_dot, alpha_dot, e_x) -> f_x
    Y: (y_w, beta,  y_w_dot, beta_dot,  e_y) -> f_y
    R: (R, R_dot, e_R)                       -> f_R

Each subsystem learns online at every sample from its own filtered error r_p, with the
law chosen (Theorem 4.1, eq. 4.19, weights only; or Theorem 4.2, eq. 4.32, weights,
centres and widths) and the sign that makes the Lyapunov function (4.22)/(4.33)
decrease: dW/dt = +K_w r Phi^T (see :mod:`cranectl.fcmac`). The controller never uses
the plant model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._layout import IA, IB, IR, IX, IY
from ..fcmac._fcmac import _readonly
from ..fcmac._kernels import ALBUS_MAX_TILINGS
from ..fcmac._kernels import ROBUST_CODES as K_ROBUST
from . import _calls
from . import _kernels as K
from ._base import (DEFAULT_TS, LazyLog, check_gains, check_positive, check_state_dict,
                    tracking_errors)
from .pid import CHAPTER_KD, CHAPTER_KP


@dataclass(frozen=True)
class InputRanges:
    """Raw ranges mapped onto [0, 1], where the receptive fields' centres are drawn
    (the chapter draws centres and widths in (0, 1) without stating the scaling).
    Defaults suit the chapter's circle of radius 0.5 m on the 1.5 m rail."""

    position: tuple[float, float] = (-0.75, 0.75)  # m, x_w and y_w
    angle: tuple[float, float] = (-0.05, 0.05)  # rad, alpha and beta
    velocity: tuple[float, float] = (-0.3, 0.3)  # m/s, x_w_dot, y_w_dot, R_dot
    angle_rate: tuple[float, float] = (-0.2, 0.2)  # rad/s
    error: tuple[float, float] = (-0.5, 0.5)  # m, tracking errors
    line: tuple[float, float] = (0.2, 1.4)  # m, R

    def for_axis(self, axis: str):
        if axis == "R":
            rs = (self.line, self.velocity, self.error)
        else:
            rs = (self.position, self.angle, self.velocity, self.angle_rate, self.error)
        return tuple(r[0] for r in rs), tuple(r[1] for r in rs)


def subsystem_inputs(x: np.ndarray, e: np.ndarray, selection=None):
    """The antecedent vectors of (4.12) for the X, Y and R subsystems, or with
    ``selection`` (three index tuples into ``[x (10), e (3)]``, see
    :data:`cranectl.control._kernels.CHAPTER_SELECTION`) the inputs it names."""
    if selection is not None:
        z = np.concatenate((x, e))
        return tuple(z[np.asarray(t, dtype=np.int64)] for t in selection)
    return (
        np.array([x[IX], x[IA], x[5 + IX], x[5 + IA], e[0]]),
        np.array([x[IY], x[IB], x[5 + IY], x[5 + IB], e[1]]),
        np.array([x[IR], x[5 + IR], e[2]]),
    )


def make_networks(kind: str = "fcmac", law: str = "full", n_rules: int = 20, k_w: float = 10.0,
                  ranges: InputRanges = InputRanges(), seed: int = 0, **net_options):
    """The three compensator subsystems: fuzzy CMACs (``kind="fcmac"``), Albus CMACs
    (``kind="albus"``) or tiled fuzzy CMACs of Section 4.2 (``kind="tiled"``; ``n_rules``
    is not used, the structure is ``resolution``, ``block``, ``n_layers`` in
    ``net_options``), seeded ``seed``, ``seed + 1``, ``seed + 2``."""
    from ..fcmac import FCMAC, AlbusCMAC, AlbusConfig, FCMACConfig, TiledConfig, TiledFCMAC

    nets = []
    for p, axis in enumerate(("x", "y", "R")):
        lo, hi = ranges.for_axis(axis)
        if kind == "fcmac":
            cfg = FCMACConfig(n_inputs=len(lo), n_outputs=1, n_rules=n_rules, lo=lo, hi=hi,
                              law=law, k_w=k_w, **net_options)
            nets.append(FCMAC(cfg, seed=seed + p))
        elif kind == "albus":
            cfg = AlbusConfig(n_inputs=len(lo), n_outputs=1, lo=lo, hi=hi, k_w=k_w, **net_options)
            nets.append(AlbusCMAC(cfg, seed=seed + p))
        elif kind == "tiled":
            cfg = TiledConfig(n_inputs=len(lo), n_outputs=1, lo=lo, hi=hi, law=law, k_w=k_w,
                              **net_options)
            nets.append(TiledFCMAC(cfg, seed=seed + p))
        else:
            raise ValueError(f"unknown compensator network {kind!r}; choose fcmac, albus or tiled")
    return nets


AXES = ("x", "y", "R")


class _FlatState:
    """The buffers of :func:`_calls.pdfcmac_call` for three fuzzy CMACs (layouts in
    :mod:`cranectl.control._calls`), and the read-back of one network's parameters and
    firing strengths from them (:meth:`materialize`, copies: a network's parameters stay
    snapshots while the buffers move on). ``version`` counts the steps taken;
    ``marks[k]`` is what network ``k`` holds while its parameters live here."""

    def __init__(self, nets, L, sel, p, names, learning, record, s):
        self.version = 0
        self.record = record
        self.names = names
        nl, nph, n_p = len(names), int(L.sum()), p.size
        self.I = np.concatenate([[int(learning), int(record), 0, n_p, nl, nph], L, sel]
                                ).astype(np.int64)
        self.F = np.zeros(n_p + 2 * nl + 2 * nph + K.FCMAC_WORK)
        self.F[:n_p] = p
        # offsets, not views: a copy (deepcopy, pickle) of views would not share F
        self._lg = (n_p, nl)
        self._phis = (n_p + 2 * nl, nph)
        self.phis(0)[:] = np.concatenate([n.last_phi for n in nets])
        self.S = np.empty((2, s.size))
        self.S[0] = s
        self.S[1] = s
        self.marks = tuple((self, k) for k in range(len(nets)))
        self.layout = []  # per network: state offset, rules, inputs, offset in phis
        o = q = 0
        for n in nets:
            nr, ni = n.config.n_rules, n.config.n_inputs
            self.layout.append((o, nr, ni, q))
            o += nr + 3 * nr * ni
            q += nr

    def log_values(self, par) -> np.ndarray:
        o, n = self._lg
        return self.F[o + par * n:o + (par + 1) * n]

    def phis(self, par) -> np.ndarray:
        o, n = self._phis
        return self.F[o + par * n:o + (par + 1) * n]

    def holds(self, nets) -> bool:
        return all(n._bound is m for n, m in zip(nets, self.marks))

    def materialize(self, k):
        from ..fcmac import FCMACParams

        par = self.I[_calls.I_PARITY]
        o, nr, ni, q = self.layout[k]
        row = self.S[par]
        W = row[o:o + nr].reshape(1, nr).copy()
        c = row[o + nr:o + nr + nr * ni].reshape(nr, ni).copy()
        sg = row[o + nr + nr * ni:o + nr + 2 * nr * ni].reshape(nr, ni).copy()
        phi = self.phis(par)[q:q + nr].copy()
        for a in (W, c, sg, phi):  # snapshots: an edit in place would be lost, so refuse it
            a.flags.writeable = False
        return FCMACParams(W, c, sg), phi



class PDFCMAC(LazyLog):
    """PD with FCMAC compensation (4.14). ``networks`` are three objects with
    ``__call__(x) -> y (1,)``, ``learn(x, r, dt)``, ``reset()`` and ``norms()``.
    ``inputs``: what each network sees, three tuples of positions in ``[x (10), e (3)]``
    (default: the antecedents of (4.12), :data:`_kernels.CHAPTER_SELECTION`)."""

    def __init__(self, kp=CHAPTER_KP, kd=CHAPTER_KD, ts: float = DEFAULT_TS, networks=None,
                 learn: bool = True, name: str = "pd+fcmac", record: bool = False,
                 inputs=None):
        g = check_gains("PDFCMAC", axes=3, kp=kp, kd=kd)
        self.kp = np.broadcast_to(g["kp"], 3).copy()
        self.K = np.broadcast_to(g["kd"], 3).copy()
        if np.any(self.K <= 0):
            raise ValueError(f"PDFCMAC: K_d must be > 0 on every axis (Lambda = K_d^-1 K_p), "
                             f"got {tuple(self.K)}")
        self.Lam = self.kp / self.K
        self.ts = check_positive("PDFCMAC", "ts", ts)
        self.nets = list(networks) if networks is not None else make_networks()
        if len(self.nets) != 3:
            raise ValueError(f"PDFCMAC needs three networks (X, Y, R), got {len(self.nets)}")
        sel = K.CHAPTER_SELECTION if inputs is None else inputs
        sel = tuple(tuple(int(i) for i in t) for t in sel)
        if len(sel) != 3 or any(not t or min(t) < 0 or max(t) >= 13 or len(set(t)) != len(t)
                                for t in sel):
            raise ValueError(f"PDFCMAC: inputs must be three non-empty tuples of distinct "
                             f"positions in [x (10), e (3)] (0..12), got {inputs!r}")
        #: what each network sees: positions in [x (10), e (3)]
        self.selection = sel
        self._chapter_inputs = sel == K.CHAPTER_SELECTION
        self._flat = None  # the compiled call's state (_FlatState), built at the first call
        self._log: dict[str, float] | None = {}
        self.learning = bool(learn)
        #: also log every weight and normalised firing strength (for the Lyapunov check)
        self.record = record
        self.name = name
        self._albus = False
        self._plan()

    def _plan(self) -> None:
        """Choose the compiled law for the networks ``nets`` holds now."""
        from ._learning_kernels import TiledLaw

        self._fused = self._fused_plan()
        #: the compiled law of three tiled fuzzy CMACs (record off), or None
        self._tiled = TiledLaw.plan(self) if self._fused is None else None
        self._flat = None
        #: the networks the plan was made for: a network put in their place (or a new
        #: list) is noticed at the next call, which plans again
        self._planned = tuple(self.nets)

    def _check_nets(self) -> None:
        n, p = self.nets, self._planned
        if len(n) != 3 or n[0] is not p[0] or n[1] is not p[1] or n[2] is not p[2]:
            self.log  # noqa: B018  (the latest channels, before the buffers go)
            self._plan()

    @property
    def learning(self) -> bool:
        return self._learning

    @learning.setter
    def learning(self, on: bool) -> None:
        self._learning = bool(on)
        if self._flat is not None:
            self._flat.I[_calls.I_LEARNING] = self._learning

    @property
    def record(self) -> bool:
        return self._record

    @record.setter
    def record(self, on: bool) -> None:
        self._record = bool(on)
        if self._flat is not None and self._flat.record != self._record:
            self.log  # noqa: B018  (the latest channels, before the buffers change)
            self._flat = None

    def _make_log(self) -> dict[str, float]:
        """The channels (:meth:`log_names`) the compiled call left in its buffer."""
        f = self._flat
        return dict(zip(f.names, f.log_values(f.I[_calls.I_PARITY]).tolist()))

    def _detach(self, new) -> None:
        # a shallow copy shares the networks, as before; it builds its own flat state at
        # its first call, which the original then notices (the networks are no longer
        # bound to its buffers) and rebuilds from the networks in turn
        new._flat = None

    def _fused_plan(self):
        """``(L, sel, p)`` of :func:`_kernels.pdfcmac_law` when the three networks are
        fuzzy CMACs, or of :func:`_kernels.pdalbus_law` when they are Albus CMACs (and
        ``record`` is off), one output each, as many inputs as ``inputs`` gives them;
        else None (the generic path)."""
        from ..fcmac import FCMAC, AlbusCMAC

        self._albus = (all(type(n) is AlbusCMAC for n in self.nets) and not self.record
                       and all(n.config.n_tilings <= ALBUS_MAX_TILINGS for n in self.nets))
        if not (self._albus or all(type(n) is FCMAC for n in self.nets)):
            return None
        cfgs = [n.config for n in self.nets]
        if [c.n_inputs for c in cfgs] != [len(t) for t in self.selection] \
                or any(c.n_outputs != 1 for c in cfgs):
            return None
        if self._albus:
            L = np.array([c.n_tilings for c in cfgs], dtype=np.int64)
            p = [self.K, self.Lam, [self.ts]]
            for c in cfgs:
                p.append([c.k_w, c.resolution, c.n_tilings, c.memory_size or 0, c.n_weights,
                          0, 0, 0, 0])
                p += [c._lo, c._inv_range]
            return L, K.selection_array(self.selection), np.concatenate(
                [np.asarray(a, dtype=float) for a in p])
        L = np.array([c.n_rules for c in cfgs], dtype=np.int64)
        p = [self.K, self.Lam, [self.ts]]
        for c in cfgs:
            p.append([c.k_w, c.k_c, c.k_b, c.sigma_min, float(c.law == "full"),
                      float(K_ROBUST[c.robust]), c.sigma_mod, c.deadzone, c.w_max])
            p += [c._lo, c._inv_range]
        return L, K.selection_array(self.selection), np.concatenate([np.asarray(a, dtype=float)
                                                                     for a in p])

    @property
    def fused(self) -> bool:
        """True when the law runs as one compiled kernel (three fuzzy or Albus CMACs)."""
        self._check_nets()
        return self._fused is not None

    def compiled_form(self):
        """The fused law (fuzzy or Albus CMACs) or the tiled law (record off), or None
        (networks of another kind: the generic path)."""
        from ._laws import LAW_ALBUS, LAW_FCMAC, LAW_TILED
        from .compiled import CompiledForm

        self._check_nets()  # a network put in another's place since the last call
        if self._fused is not None:

            def put(s, end, c=self):
                c.set_kernel_state(s.copy(), end.phis.copy())

            L, sel, p = self._fused
            return CompiledForm("law", self, law=LAW_ALBUS if self._albus else LAW_FCMAC,
                                params=p, state=self.kernel_state(), log=self.log_names(),
                                put=put, L=L, sel=sel, learning=self.learning,
                                record=self.record)
        law = self._tiled
        if law is not None and not self.record:

            def put_tiled(s, end, law=law):
                law.set_state(s.copy(), end.phis)

            return CompiledForm("law", self, law=LAW_TILED, params=law.p, state=law.state(),
                                log=law.names, put=put_tiled, L=law.L, sel=law.sel,
                                learning=self.learning)
        return None

    def log_names(self) -> tuple[str, ...]:
        """The logged channels of the fused law, in order."""
        names = ["f_hat_x", "f_hat_y", "f_hat_R", "r_x", "r_y", "r_R"]
        if self._albus:
            return tuple(names + [f"norm_W_{a}" for a in AXES])
        names += [f"norm_{k}_{a}" for a in AXES for k in ("W", "c", "sigma")]
        if self.record:
            L = self._fused[0]
            for a, nl in zip(AXES, L):
                for i in range(int(nl)):
                    names += [f"W_{a}_{i}", f"phi_{a}_{i}"]
        return tuple(names)

    def kernel_state(self) -> np.ndarray:
        """The three fuzzy CMACs' parameters as one flat array: per subsystem W, c, sigma
        and the reciprocals 1 / sigma (which the law's kernel carries); for Albus CMACs
        their weight tables one after the other."""
        if self._albus:
            return np.concatenate([n.W.ravel() for n in self.nets])
        f = self._flat
        if f is not None and f.holds(self.nets):  # the carried reciprocals: the same numbers
            return f.S[f.I[_calls.I_PARITY]].copy()
        return np.concatenate([a.ravel() for n in self.nets
                               for a in (n.params.W, n.params.c, n.params.sigma,
                                         1.0 / n.params.sigma)])

    def set_kernel_state(self, s: np.ndarray, phis: np.ndarray | None = None) -> None:
        """Give the networks the parameters in ``s`` (the layout of :meth:`kernel_state`;
        ``s`` must not be written afterwards: the networks' parameters are snapshots)."""
        from ..fcmac import FCMACParams

        o = q = 0
        if self._albus:
            for net in self.nets:
                nw, l = net.config.n_weights, net.config.n_tilings
                net.W = s[o:o + nw].reshape(1, nw)
                if phis is not None:
                    net._idx = phis[q:q + l].astype(np.int64)
                    net._last_active = _readonly(net._idx)
                net._last_key = None
                o += nw
                q += l
            return
        for net in self.nets:
            L, n = net.config.n_rules, net.config.n_inputs
            W = s[o:o + L].reshape(1, L)
            c = s[o + L:o + L + L * n].reshape(L, n)
            sg = s[o + L + L * n:o + L + 2 * L * n].reshape(L, n)
            net._own(FCMACParams(W, c, sg))
            if phis is not None:
                phi = phis[q:q + L]
                phi.flags.writeable = False
                net._last_phi = phi
            o += L + 3 * L * n
            q += L

    def _call_fused(self, x, ref):
        """One sample through :func:`_calls.pdfcmac_call`: the state stays in the flat
        buffers between calls, the networks read it back only when asked
        (:meth:`FCMAC._bind`), and the log dict is made when read."""
        f = self._ready()
        u = np.empty(3)
        x = np.asarray(x, dtype=float)
        if x.shape != (10,):
            raise ValueError(f"PDFCMAC {self.name}: the state must have shape (10,), "
                             f"got {x.shape}")
        if _calls.pdfcmac_call(f.I, f.F, f.S, x, ref.q, ref.qd, u):
            self._refuse(x)
        f.version += 1
        self._log = None
        return u

    def _refuse(self, x):
        raise ValueError(f"PDFCMAC {self.name}: the compensator needs a finite state, got {x!r}")

    def _ready(self) -> _FlatState:
        """The flat state for the next step (made again from the networks when one of
        them was changed by other means since)."""
        f = self._flat
        nets = self.nets
        if f is None or nets[0]._bound is not f.marks[0] or nets[1]._bound is not f.marks[1] \
                or nets[2]._bound is not f.marks[2]:
            f = self._new_flat()
        return f

    def _new_flat(self):
        self.log  # noqa: B018  (the latest channels, before the buffers change)
        L, sel, p = self._fused
        f = self._flat = _FlatState(self.nets, L, sel, p, self.log_names(), self._learning,
                                    self._record, self.kernel_state())
        for net, mark in zip(self.nets, f.marks):
            net._bind(mark)
        return f

    def _call_albus(self, x, ref):
        L, sel, p = self._fused
        s = self.kernel_state()
        phis = np.empty(int(L.sum()))
        names = self.log_names()
        u, lg = np.empty(3), np.empty(len(names))
        x = np.asarray(x, dtype=float)
        # learns in place, on the copy kernel_state made
        if K.pdalbus_law(L, sel, p, s, x, ref.q, ref.qd, bool(self.learning), u, lg, phis,
                         np.empty(K.ALBUS_WORK + int(L.max()))):
            self._refuse(x)
        self.set_kernel_state(s, phis)
        self.log = dict(zip(names, lg.tolist()))
        return u

    def reset(self) -> None:
        for n in self.nets:
            n.reset()
        self.log = {}

    @property
    def learned_keys(self) -> tuple[str, ...]:
        return tuple(self.state_dict())

    def state_dict(self) -> dict[str, np.ndarray]:
        """The three networks' parameters: ``W_x``, ``c_x``, ``sigma_x``, ... (an Albus
        CMAC has only ``W_<axis>``)."""
        out = {}
        for axis, net in zip(AXES, self.nets):
            p = net.params
            out[f"W_{axis}"] = p.W.copy()
            if hasattr(p, "c"):
                out[f"c_{axis}"] = p.c.copy()
                out[f"sigma_{axis}"] = p.sigma.copy()
        return out

    def load_state_dict(self, d: dict) -> None:
        check_state_dict(f"PDFCMAC {self.name}", self.state_dict(), d)
        from ..fcmac import FCMACParams

        for axis, net in zip(AXES, self.nets):
            W = np.array(d[f"W_{axis}"], dtype=float)
            if hasattr(net, "load_state_dict"):  # a tiled FCMAC checks and copies its own
                net.load_state_dict({"W": W, "c": d[f"c_{axis}"], "sigma": d[f"sigma_{axis}"]})
            elif f"c_{axis}" in d:
                net.params = FCMACParams(W, np.array(d[f"c_{axis}"], dtype=float),
                                         np.array(d[f"sigma_{axis}"], dtype=float))
            else:
                net.W = W

    def filtered_error(self, x, ref) -> tuple[np.ndarray, np.ndarray]:
        e, ed = tracking_errors(x, ref)
        return ed + self.Lam * e, e

    def __call__(self, t, x, ref):
        self._check_nets()
        if self._fused is not None:  # three fuzzy or Albus CMACs: the compiled law
            return self._call_albus(x, ref) if self._albus else self._call_fused(x, ref)
        if self._tiled is not None and not self.record:  # three tiled fuzzy CMACs: compiled
            return self._tiled(self, x, ref)
        r, e = self.filtered_error(x, ref)
        ins = subsystem_inputs(x, e, None if self._chapter_inputs else self.selection)
        f_hat = np.array([float(net(s)[0]) for net, s in zip(self.nets, ins)])
        u = -self.K * r - f_hat
        rec = {}
        if self.record:  # the weights and firing strengths the output was computed with
            for axis, net in zip(("x", "y", "R"), self.nets):
                for i, (w, ph) in enumerate(zip(net.params.W[0], net.last_phi)):
                    rec[f"W_{axis}_{i}"] = w
                    rec[f"phi_{axis}_{i}"] = ph
        if self.learning:
            for p, (net, s) in enumerate(zip(self.nets, ins)):
                net.learn(s, r[p:p + 1], self.ts)
        log = {"f_hat_x": f_hat[0], "f_hat_y": f_hat[1], "f_hat_R": f_hat[2],
               "r_x": r[0], "r_y": r[1], "r_R": r[2]}
        for axis, net in zip(("x", "y", "R"), self.nets):
            for k, v in net.norms().items():
                log[f"norm_{k}_{axis}"] = v
        log.update(rec)
        self.log = log
        return u
