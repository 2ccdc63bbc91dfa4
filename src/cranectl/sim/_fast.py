"""The whole sampled-data closed loop, compiled: no return to the interpreter between
samples.

One compiled function (:func:`closed_loop`) runs the samples: at each it calls the
controller's law kernels (:mod:`cranectl.control._kernels`, the same functions the
Controller classes call from Python), saturates the forces, holds them (and the
payload force) over the sample while the plant is integrated by the plant's RK4 kernel
(:func:`cranectl.plant._kernels.rk4_ext_into`), checks the state against the travel,
line and angle ranges, and logs states, forces and the controller's channels into
preallocated arrays. The arithmetic is that of the per-sample loop in
:mod:`cranectl.sim.loop`, term for term; ``tests/sim/test_fast.py`` checks the two
agree.

:func:`plan` walks the controller's compiled form (``compiled_form()``, the protocol of
:mod:`cranectl.control.compiled`: every controller class describes its own law id,
parameter and state arrays, channels, parts and write-back) and lays it out as the flat
arrays the loop takes; it knows no controller class. It returns None when the
controller, or a part of it, has no compiled form, or the tree has no place in the
compiled step (:func:`why_not` says which): ``simulate`` then runs the per-sample loop
and its result says so.

The step of a composed controller (:func:`controller_step`): the outer law's reference
shift or an input shaper, the position law (its entry in
:mod:`cranectl.control._laws`, handed in as a first-class function: the loop is
compiled once, each law when a run first needs it), the adaptive feed-forward or the
drive feedforward, the outer law's force (4.7), the actuation stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._compile import compile_notice, njit
from ..control import _kernels as K
from ..control import _learning_kernels as KL
from ..control._laws import OUT_ANTISWING, OUT_BARE, OUT_DAMPER_FORCE, OUT_DAMPER_REF, ENTRIES, compiled_law
from ..control.compiled import RunEnd, compiled_form_of
from ..plant._kernels import rk4_ext_into
from ._kernels import (DRIVE_PARAMS, MEASURE_PARAMS, MEASURE_STATE, drive_law,
                       drive_state_size, measure_law)

_jit = njit(cache=True)

#: Status codes of :func:`closed_loop`.
OK, CTRL_FAILED, NONFINITE = 0, 1, 2
#: Range-checked coordinates, in the order the per-sample loop checks them.
CHECKED = ((0, "x_w"), (1, "y_w"), (4, "R"), (2, "alpha"), (3, "beta"))

#: The entries of a plan's ``kinds`` (int64) array, by name: the position law's id
#: (:mod:`cranectl.control._laws`), the outer law's (``OUT_*``), flags of the stages
#: (shaper, drive feedforward, adaptive feed-forward and its learning, actuation), and
#: where each part's channels start in a log row.
LAYOUT = ("law", "outer", "shaper", "feedforward", "aff", "aff_learning", "actuation",
          "law_log", "aff_log", "outer_log", "ff_log", "act_log")
(I_LAW, I_OUTER, I_SHAPER, I_FF, I_AFF, I_AFF_LEARNING, I_ACT, I_LAW_LOG, I_AFF_LOG,
 I_OUTER_LOG, I_FF_LOG, I_ACT_LOG) = range(len(LAYOUT))
#: The controller's float arrays (the tuple ``C`` of :func:`controller_step`), by name:
#: each part's parameters and state (states are advanced in place), ``law_scratch`` the
#: size of the position law's state.
ARRAYS = ("law_p", "law_s", "law_scratch", "outer_p", "outer_s", "shaper_p", "shaper_s",
          "ff_p", "aff_p", "aff_s", "act_p", "act_s")
(A_LAW_P, A_LAW_S, A_LAW_SCRATCH, A_OUTER_P, A_OUTER_S, A_SHAPER_P, A_SHAPER_S, A_FF_P,
 A_AFF_P, A_AFF_S, A_ACT_P, A_ACT_S) = range(len(ARRAYS))


def _k(f):
    return _jit(f) if _jit is not None else f


# The stages around the position law, each a first-class function of its own signature
# (:func:`stage`), handed in with the law as ``F`` (each in a 1-tuple): a run compiles
# the stages it uses, the others are a no-op of the same signature. Their places in ``F``:
(S_LAW, S_SHIFT, S_SHAPER, S_AFF, S_FF, S_DAMPER_FORCE, S_ACT, S_MEASURE,
 S_DRIVE) = range(9)


def _shift(p, s, x, rq, rqd, rqdd, q, qd, qdd, log):
    K.damper_shift_law(p, s, x, rq, rqd, rqdd, q, qd, qdd, log)


def _shaper(p, s, TT, RQ, RQD, RQDD, n, t, R, rq, rqd, rqdd, q, qd, qdd, log):
    K.shaper_law(p, s, TT, RQ, RQD, RQDD, n, t, R, rq, rqd, rqdd, q, qd, qdd, log)


def _aff(p, s, x, rq, rqd, rqdd, mqd, mqdd, learning, u, log):
    KL.aff_law(p, s, x, rq, rqd, rqdd, mqd, mqdd, learning, u, log)


def _ff(p, rqd, rqdd, u, log):
    K.feedforward_law(p, rqd, rqdd, u, log)


def _damper_force(p, x, rqdd, f, log):
    K.damper_force_law(p, x, rqdd, f, log)


def _act(p, s, u, log):
    K.actuation_law(p, s, u, log)


def _measure(p, s, noise, use_noise, x, y):
    measure_law(p, s, noise, use_noise, x, y)


def _drive(p, s, u):
    drive_law(p, s, u)


def _none10(a, b, c, d, e, f, g, h, i, j):
    pass


def _none16(a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, q):  # noqa: E741
    pass


def _none11(a, b, c, d, e, f, g, h, i, j, k):
    pass


def _none5(a, b, c, d, e):
    pass


def _none4(a, b, c, d):
    pass


def _none6(a, b, c, d, e, f):
    pass


def _none3(a, b, c):
    pass


#: stage place -> (its kernel's call, the no-op, the argument types: ``f`` a float64
#: array, ``F`` a 2-D one, ``i`` int64, ``d`` float64, ``b`` boolean)
STAGES = {S_SHIFT: (_shift, _none10, "ffffffffff"),
          S_SHAPER: (_shaper, _none16, "fffFFFiddfffffff"),
          S_AFF: (_aff, _none11, "ffffffffbff"), S_FF: (_ff, _none5, "fffff"),
          S_DAMPER_FORCE: (_damper_force, _none5, "fffff"), S_ACT: (_act, _none4, "ffff"),
          S_MEASURE: (_measure, _none6, "fffbff"), S_DRIVE: (_drive, _none3, "fff")}
_stages: dict = {}


def stage(place: int, used: bool):
    """The stage at ``place`` of ``F`` compiled (once, with the on-disk cache) when
    ``used``, else its no-op; the plain functions when Numba is off."""
    key = (place, bool(used))
    f = _stages.get(key)
    if f is None:
        fn = STAGES[place][0] if used else STAGES[place][1]
        if _jit is None:
            f = fn
        else:
            from numba import types

            t = {"f": types.float64[::1], "F": types.float64[:, ::1], "i": types.int64,
                 "d": types.float64, "b": types.boolean}
            f = njit(types.void(*(t[c] for c in STAGES[place][2])), cache=True)(fn)
        _stages[key] = f
    return f


@_k
def controller_step(kinds, L, sel, C, F, learning, record, x, TT, RQ, RQD, RQDD, k, W, u,
                    log, phis, work):
    """Sample ``k`` of a composed controller (the reference tables ``RQ``, ``RQD``,
    ``RQDD`` and the sample times ``TT``, rows 0..k so far; ``kinds`` and the arrays ``C``
    as :data:`LAYOUT` and :data:`ARRAYS` name them; ``W`` scratch): the outer law's
    reference shift or the input shaper, then the position law (``F[S_LAW][0]``, its entry
    of :mod:`cranectl.control._laws`, a first-class function), the adaptive feed-forward
    or the drive feedforward on its force, the outer law's force (4.7), then the
    actuation stage (feed-forward, rate and force limits); the stages are ``F``'s too
    (:func:`stage`). Forces to ``u``; channels to ``log``. Returns 0, or the position
    law's error code."""
    outer = kinds[I_OUTER]
    q2, qd2, qdd2, up, f = W[0], W[1], W[2], W[3], W[4]
    rq, rqd, rqdd = RQ[k], RQD[k], RQDD[k]
    lq, lqd, lqdd = rq, rqd, rqdd  # the position law's reference
    if outer == OUT_DAMPER_REF:
        F[S_SHIFT][0](C[A_OUTER_P], C[A_OUTER_S], x, rq, rqd, rqdd, q2, qd2, qdd2,
                   log[kinds[I_OUTER_LOG]:])
        lq, lqd, lqdd = q2, qd2, qdd2
    if kinds[I_SHAPER] != 0:
        F[S_SHAPER][0](C[A_SHAPER_P], C[A_SHAPER_S], TT, RQ, RQD, RQDD, k + 1, TT[k], x[4], rq,
                    rqd, rqdd, q2, qd2, qdd2, log[0:3])
        lq, lqd, lqdd = q2, qd2, qdd2
    law = F[S_LAW][0]  # the position law's entry (:func:`cranectl.control._laws.compiled_law`)
    st = law(L, sel, C[A_LAW_P], C[A_LAW_S], C[A_LAW_SCRATCH], x, lq, lqd, lqdd, learning,
             record, up, log[kinds[I_LAW_LOG]:kinds[I_AFF_LOG]], phis, work)
    if kinds[I_AFF] != 0:  # the adaptive feed-forward on the position law's reference
        F[S_AFF][0](C[A_AFF_P], C[A_AFF_S], x, lq, lqd, lqdd, rqd, rqdd,
                 kinds[I_AFF_LEARNING] != 0, up, log[kinds[I_AFF_LOG]:])
    if kinds[I_FF] != 0:
        F[S_FF][0](C[A_FF_P], lqd, lqdd, up, log[kinds[I_FF_LOG]:])
    po = kinds[I_OUTER_LOG]
    if outer == OUT_ANTISWING or outer == OUT_DAMPER_FORCE:
        log[po] = up[0]
        log[po + 1] = up[1]
        if outer == OUT_ANTISWING:
            K.antiswing_law(C[A_OUTER_P], C[A_OUTER_S], x, f, log[po + 2:])
        else:
            F[S_DAMPER_FORCE][0](C[A_OUTER_P], x, rqdd, f, log[po + 2:])
        for a in range(3):
            u[a] = up[a] + f[a]
    else:
        if outer == OUT_BARE:
            log[po] = up[0]
            log[po + 1] = up[1]
        for a in range(3):
            u[a] = up[a]
    if kinds[I_ACT] != 0:
        F[S_ACT][0](C[A_ACT_P], C[A_ACT_S], u, log[kinds[I_ACT_LOG]:])
    return st


@_k
def closed_loop(kinds, L, sel, C, F, learning, record, TT, RQ, RQD,
                RQDD, FP, plant_p, fr, u_max, saturate, h, n_sub, bounds, X, U, UC, LOG, phis, k0,
                k1, sense, SN, sp, s_noise, ss, drive, dp, ds):
    """Samples ``k0 .. k1 - 1`` of the closed loop from the state ``X[k0]``.

    With ``sense`` the controller measures the sensor's reading of the state
    (:func:`cranectl.sim._kernels.measure_law`, parameters ``sp``, state ``ss``, noise
    row ``SN[k]`` (the last row past the table) added when ``s_noise``). With ``drive``
    the saturated command passes the drive (:func:`cranectl.sim._kernels.drive_law`,
    parameters ``dp``, state ``ds``) before it acts on the crane.

    Writes ``X[k + 1]``, ``U[k]`` (applied), ``UC[k]`` (commanded) and ``LOG[k]`` (the
    controller's channels). Returns ``(k, status)``: ``(k1, OK)`` when every sample ran;
    otherwise the failing sample and ``CTRL_FAILED`` (a non-finite force, or the law's
    error code, ``-code``), ``NONFINITE`` (state after the sample) or ``3 + j`` (the
    coordinate ``CHECKED[j]`` outside ``bounds[j]``). The controller is ``kinds``, ``L``,
    ``sel``, its arrays ``C``, its position law's entry and its stages ``F``
    (:func:`stage`), ``learning`` and ``record`` (:func:`controller_step`)."""
    x = X[k0].copy()
    q2 = np.empty(5)
    qd2 = np.empty(5)
    qdd2 = np.empty(5)
    up = np.empty(3)
    f = np.empty(3)
    uc = np.empty(3)
    ua = np.empty(3)
    W = (q2, qd2, qdd2, up, f)
    work = np.empty(K.FCMAC_WORK + max(L.max(), 0))
    y = np.empty(10)
    for k in range(k0, k1):
        if sense:
            F[S_MEASURE][0](sp, ss, SN[min(k, SN.shape[0] - 1)], s_noise, x, y)
        else:
            for i in range(10):
                y[i] = x[i]
        st = controller_step(kinds, L, sel, C, F, learning, record, y, TT, RQ, RQD, RQDD, k, W,
                             uc, LOG[k], phis, work)
        if st != 0:
            return k, -st
        for a in range(3):
            UC[k, a] = uc[a]
        for a in range(3):
            if not np.isfinite(uc[a]):
                return k, CTRL_FAILED
        for a in range(3):
            v = uc[a]
            if saturate:
                v = min(max(v, -u_max[a]), u_max[a])
            ua[a] = v
        if drive:
            F[S_DRIVE][0](dp, ds, ua)
        for a in range(3):
            U[k, a] = ua[a]
        rk4_ext_into(x, ua, FP[k], plant_p, fr, h, n_sub, x)
        for i in range(10):
            X[k + 1, i] = x[i]
        for i in range(10):
            if not np.isfinite(x[i]):
                return k, NONFINITE
        for j in range(5):
            v = x[CHECKED_IDX[j]]
            if not (bounds[j, 0] <= v <= bounds[j, 1]):
                return k, 3 + j
    return k1, OK


CHECKED_IDX = np.array([i for i, _ in CHECKED], dtype=np.int64)


# ---------------------------------------------------------------------------- plans


@dataclass
class Plan:
    """A controller as the compiled loop takes it: its compiled form
    (:mod:`cranectl.control.compiled`) laid out flat."""

    kinds: np.ndarray  # :data:`LAYOUT`
    L: np.ndarray  # rules per FCMAC subsystem (int64, 3)
    sel: np.ndarray  # the FCMAC subsystems' inputs (_kernels.selection_array)
    arrays: tuple  # :data:`ARRAYS` (the states advanced in place by the run)
    law_id: int  # the position law's (:data:`cranectl.control._laws.ENTRIES`)
    learning: bool
    record: bool
    names: tuple[str, ...]
    #: (form, own channels (lo, hi), its subtree's channels (lo, hi), its state's slot in
    #: ``arrays`` or None), every node of the tree
    nodes: list

    def write_back(self, phis, row, n_calls: int, tables, rows) -> None:
        """The controller's state after the run (``row``: its last log row or None;
        ``rows``: every row, ``tables``: ``(TT, RQ, RQD, RQDD)``)."""
        for form, (lo, hi), _, slot in self.nodes:
            if form.put is not None:
                s = self.arrays[slot] if slot is not None else np.zeros(0)
                form.put(s, RunEnd(phis, n_calls, tables, rows[:, lo:hi]))
        if row is None:
            return
        names = self.names
        for form, _, (lo, hi), _ in self.nodes:
            form.owner.log = dict(zip(names[lo:hi], row[lo:hi].tolist()))


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).ravel().copy()


def _layout(form):
    """The form's tree in the order of :func:`controller_step`, or a reason it has no
    place there: ``(act, shaper, ff, top, outer, aff, law)`` (absent parts None; ``top``
    the sum, if any)."""
    act = shaper = ff = outer = top = aff = None
    node = form
    if node.role == "actuation":
        act, node = node, node.children[0]
    if node.role == "sum":
        top, node = node, node.children[0]
        if len(top.children) > 1:
            outer = top.children[1]
            if outer.role != "outer" or outer.law != top.law:
                return f"the outer law of {top.owner.name!r} has no place in the compiled step"
    else:
        if node.role == "shaper":
            shaper, node = node, node.children[0]
        if node.role == "feedforward":
            ff, node = node, node.children[0]
    if node.role == "adaptive_ff" and ff is None:
        aff, node = node, node.children[0]
    if node.role != "law":
        what = getattr(node.owner, "name", type(node.owner).__name__)
        return (f"the compiled step has no place for {what!r} ({node.role}) inside "
                f"{getattr(form.owner, 'name', type(form.owner).__name__)!r}")
    return act, shaper, ff, top, outer, aff, node


def _plan(ctrl) -> tuple[Plan | None, str | None]:
    form, why = compiled_form_of(ctrl)
    if form is None:
        return None, why
    lay = _layout(form)
    if isinstance(lay, str):
        return None, lay
    act, shaper, ff, top, outer, aff, law = lay
    # the channels in the order the kernels write them, and who owns which
    names: list[str] = []
    own: dict[int, tuple[int, int]] = {}

    def put(node, log):
        own[id(node)] = (len(names), len(names) + len(log))
        names.extend(log)

    if shaper is not None:
        put(shaper, shaper.log)
    put(law, law.log)
    if aff is not None:
        put(aff, aff.log)
    if top is not None:
        put(top, top.log)  # A1, B1: the position law's forces, before the outer law's
        if outer is not None:
            put(outer, outer.log)
    if ff is not None:
        put(ff, ff.log)
    if act is not None:
        put(act, act.log)
    if len(set(names)) != len(names):  # a composite's log would merge channels
        return None, (f"controller {getattr(ctrl, 'name', type(ctrl).__name__)!r} logs two "
                      f"channels of one name")

    def span(node):  # the channels of the node's subtree (contiguous in this order)
        lo, hi = own[id(node)]
        for c in node.children:
            clo, chi = span(c)
            lo, hi = min(lo, clo), max(hi, chi)
        return lo, hi

    z = np.zeros(0)
    arrays = [z] * len(ARRAYS)
    slots = {}

    def give(node, p_slot, s_slot=None):
        arrays[p_slot] = _f64(node.params)
        if s_slot is not None:
            arrays[s_slot] = _f64(node.state)
            slots[id(node)] = s_slot

    give(law, A_LAW_P, A_LAW_S)
    arrays[A_LAW_SCRATCH] = np.empty_like(arrays[A_LAW_S])
    if outer is not None:
        give(outer, A_OUTER_P, A_OUTER_S)
    if shaper is not None:
        give(shaper, A_SHAPER_P, A_SHAPER_S)
    if ff is not None:
        give(ff, A_FF_P)
    if aff is not None:
        give(aff, A_AFF_P, A_AFF_S)
    if act is not None:
        give(act, A_ACT_P, A_ACT_S)
    nodes = [(n, own[id(n)], span(n), slots.get(id(n)))
             for n in (law, aff, outer, top, ff, shaper, act) if n is not None]
    kinds = np.zeros(len(LAYOUT), dtype=np.int64)
    kinds[I_LAW] = law.law
    kinds[I_OUTER] = top.law if top is not None else 0
    kinds[I_SHAPER] = shaper is not None
    kinds[I_FF] = ff is not None
    kinds[I_AFF] = aff is not None
    kinds[I_AFF_LEARNING] = aff is not None and aff.learning
    kinds[I_ACT] = act is not None
    kinds[I_LAW_LOG] = own[id(law)][0]
    kinds[I_AFF_LOG] = own[id(law)][1]
    kinds[I_OUTER_LOG] = own[id(top)][0] if top is not None else 0
    kinds[I_FF_LOG] = own[id(ff)][0] if ff is not None else 0
    kinds[I_ACT_LOG] = own[id(act)][0] if act is not None else 0
    L = np.ascontiguousarray(law.L, dtype=np.int64)
    sel = np.ascontiguousarray(law.sel, dtype=np.int64)
    if law.law not in ENTRIES:
        return None, (f"{getattr(law.owner, 'name', type(law.owner).__name__)!r} names the "
                      f"law id {law.law}, which has no entry in control/_laws.py")
    return Plan(kinds, L, sel, tuple(arrays), int(law.law), bool(law.learning),
                bool(law.record), tuple(names), nodes), None


def plan(ctrl) -> Plan | None:
    """The compiled loop's form of ``ctrl``, or None when it has none (:func:`why_not`
    says why)."""
    return _plan(ctrl)[0]


def why_not(ctrl) -> str | None:
    """Why ``ctrl`` has no compiled plan (one line), or None when it has one."""
    return _plan(ctrl)[1]


def supports(ctrl) -> bool:
    """True when the compiled loop can run ``ctrl``."""
    return plan(ctrl) is not None


def reference_table(reference, N: int, ts: float, check=None):
    """The reference's positions, velocities and accelerations at the sample times
    ``k ts``, k = 0..N, as three (N + 1, 5) arrays, and ``(k, message)`` of the first
    sample ``check(sample, t)`` refuses (``(N + 1, None)`` when none): the table stops
    there."""
    from ..reference import tabulate

    # the reference's own kernels, every sample at once (None: a user's callable)
    tab = tabulate(reference, np.arange(N + 1) * ts)
    if tab is not None:
        RQ, RQD, RQDD = tab
    else:
        RQ = np.zeros((N + 1, 5))
        RQD = np.zeros((N + 1, 5))
        RQDD = np.zeros((N + 1, 5))
        for k in range(N + 1):
            r = reference(k * ts)
            try:
                RQ[k], RQD[k], RQDD[k] = r
            except (TypeError, ValueError):
                return RQ, RQD, RQDD, k, check(r, k * ts) if check else "bad reference"
    ok = np.isfinite(RQ).all(axis=1) & np.isfinite(RQD).all(axis=1) & np.isfinite(RQDD).all(axis=1)
    if not ok.all():
        k = int(np.argmin(ok))
        return RQ, RQD, RQDD, k, check(reference(k * ts), k * ts) if check else "bad reference"
    return RQ, RQD, RQDD, N + 1, None


#: The position laws, with the stages around them, the compiled loop has run in this
#: process (compiled or loaded).
_ran: set = set()


def run(pl: Plan, model, RQ, RQD, RQDD, x0, N: int, n_sub: int, h: float, FP, saturate: bool,
        bounds: np.ndarray, progress=None, chunk: int = 2000, sensor=None, ts: float = 0.01,
        drive=None):
    """Run the compiled loop over N samples (the controller measuring through ``sensor``,
    one of :data:`cranectl.sim.sensors.COMPILED_SENSORS`, when given; its call count is
    the caller's to advance; the saturated command passing ``drive``, a
    :class:`cranectl.sim.conditions.Drive`, when given). Returns ``(X, U, UC, LOG, k_end,
    status, phis, TT, ss)`` with the arrays of N + 1 rows (``phis``: the FCMACs' last
    firing strengths; ``ss``: the sensor's state after the run). ``ts``: the sample time
    (the shaper's history times are ``k ts``, as the per-sample loop's)."""
    X = np.empty((N + 1, 10))
    X[0] = x0
    U = np.zeros((N + 1, 3))
    UC = np.zeros((N + 1, 3))
    LOG = np.zeros((N + 1, len(pl.names)))
    FPa = np.zeros((max(N, 1), 3)) if FP is None else np.ascontiguousarray(FP, dtype=float)
    phis = np.zeros(int(pl.L.sum()))
    u_max = np.asarray(model.params.limits.u_max, dtype=float)
    ss = np.zeros(MEASURE_STATE)
    if sensor is not None:
        SN, s_noise = sensor.table(N)
        sp, ss = sensor.kernel_params(), sensor.kernel_state()
    else:
        SN, s_noise, sp = np.zeros((1, 5)), False, np.zeros(MEASURE_PARAMS)
    if drive is not None:
        dp, ds = drive.kernel_params(ts), drive.initial_state()
    else:
        dp, ds = np.zeros(DRIVE_PARAMS), np.zeros(drive_state_size(0))
    TT = np.arange(RQ.shape[0]) * ts
    k, status = 0, OK
    step = N if progress is None else max(1, chunk)
    kinds = pl.kinds
    used = {S_SHIFT: kinds[I_OUTER] == OUT_DAMPER_REF, S_SHAPER: kinds[I_SHAPER] != 0,
            S_AFF: kinds[I_AFF] != 0, S_FF: kinds[I_FF] != 0,
            S_DAMPER_FORCE: kinds[I_OUTER] == OUT_DAMPER_FORCE, S_ACT: kinds[I_ACT] != 0,
            S_MEASURE: sensor is not None, S_DRIVE: drive is not None}
    key = (pl.law_id, tuple(sorted(p for p, u in used.items() if u)))
    note = None if key in _ran else compile_notice()  # the first call compiles
    if note is not None:
        note.__enter__()
    # compiled (or loaded) for their first run
    # each in a 1-tuple: Numba then types it by its signature (a first-class function),
    # not by the function object, so that the loop compiled for one is the loop for all
    # and is found in the cache by the next process
    F = ((compiled_law(pl.law_id),),) + tuple((stage(p, used[p]),)
                                               for p in range(1, len(used) + 1))
    while k < N:
        k1 = min(N, k + step)
        k, status = closed_loop(pl.kinds, pl.L, pl.sel, pl.arrays, F, pl.learning,
                                pl.record, TT, RQ, RQD, RQDD, FPa,
                                model._p, model._fr, u_max, bool(saturate), float(h),
                                int(n_sub), bounds, X, U, UC, LOG, phis, k, k1,
                                sensor is not None, SN, sp, bool(s_noise), ss,
                                drive is not None, dp, ds)
        if note is not None:
            note.__exit__(None, None, None)
            note = None
            _ran.add(key)
        if status != OK:
            break
        if progress is not None:
            progress(k / N)
    return X, U, UC, LOG, k, status, phis, TT, ss
