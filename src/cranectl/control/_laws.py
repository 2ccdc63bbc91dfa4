"""The table of position laws the compiled closed loop runs, by law id.

Each position law has an id here and an entry (:data:`ENTRIES`): a function of the
arguments every law is given, which calls its kernel (:mod:`cranectl.control._kernels`,
:mod:`cranectl.control._learning_kernels`, or one written in this file). A controller
class names its law by the id in its compiled form (:mod:`cranectl.control.compiled`);
the compiled loop (:mod:`cranectl.sim._fast`) takes the entry :func:`compiled_law`
returns as an argument (a first-class function of :data:`SIGNATURE`), so it knows no
law by name, and a run compiles the laws it runs, not all of them. A new law is its
kernel and entry here, its class, and its registry entry.

The composition stages around a position law (reference shift, anti-swing force,
input shaper, feed-forward, adaptive feed-forward, actuation) have the ids ``OUT_*``:
their place in a sample is fixed (:func:`cranectl.sim._fast.controller_step`).
"""

from __future__ import annotations

import warnings

from .._compile import njit
from . import _kernels as K
from . import _learning_kernels as KL

_jit = njit(cache=True)
# the entries are first-class functions, which Numba calls an experimental feature at
# every call that types them: said once, here, not at every run
warnings.filterwarnings("ignore", message=".*First-class function type feature is experimental")


def _k(f):
    return _jit(f) if _jit is not None else f


#: Position laws (:data:`ENTRIES`).
LAW_PD, LAW_PID, LAW_LQI, LAW_FCMAC, LAW_SMC, LAW_ALBUS, LAW_TILED, LAW_SWITCH = range(8)
LAW_PDVFF = 8

#: The outer law of a sum (eq. 4.7 or the swing damper): none, the anti-swing PID (4.9),
#: the damper's reference shift, the damper's additive force, no outer law (the sum
#: logs ``A1``, ``B1`` only).
OUT_NONE, OUT_ANTISWING, OUT_DAMPER_REF, OUT_DAMPER_FORCE, OUT_BARE = 0, 1, 2, 3, 4


@_k
def pdvff_law(p, x, rq, rqd, u, log):
    """PD with velocity feed-forward: ``u = -K_p e - K_d e_dot + K_v x_d_dot`` on
    (x_w, y_w, R); ``p = [kp(3), kd(3), kv(3)]``; ``log = [vff_x, vff_y, vff_R]``, the
    feed-forward forces."""
    for a in range(3):
        i = 4 if a == 2 else a
        ff = p[6 + a] * rqd[i]
        u[a] = -p[a] * (x[i] - rq[i]) - p[3 + a] * (x[5 + i] - rqd[i]) + ff
        log[a] = ff


# The entries: one sample of the law with parameters ``p`` and state ``s`` (advanced in
# place; ``s_new`` is scratch of its size) on the reference sample ``rq``, ``rqd``,
# ``rqdd``: forces to ``u``, channels to ``log``. ``L``, ``sel``, ``phis`` and ``work``
# are the FCMAC laws' (rules per subsystem, inputs, firing strengths, scratch). Each
# returns 0, or the law's error code.


def _pd(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    K.pd_law(p, x, rq, rqd, u)
    return 0


def _pid(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    K.pid_law(p, s, x, rq, rqd, u, log)
    return 0


def _lqi(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    K.lqi_law(p, s, x, rq, rqd, u, log)
    return 0


def _smc(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    K.smc_law(p, x, rq, rqd, rqdd, u, log)
    return 0


def _fcmac(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    st = K.pdfcmac_law(L, sel, p, s, s_new, x, rq, rqd, learning, record, u, log, phis, work)
    for i in range(s.size):
        s[i] = s_new[i]
    return st


def _albus(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    return K.pdalbus_law(L, sel, p, s, x, rq, rqd, learning, u, log, phis, work)


def _tiled(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    return KL.pdtiled_law(sel, p, s, x, rq, rqd, learning, u, log, phis)


def _switching(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    return KL.pdswitching_law(sel, p, s, x, rq, rqd, learning, u, log)


def _pdvff(L, sel, p, s, s_new, x, rq, rqd, rqdd, learning, record, u, log, phis, work):
    pdvff_law(p, x, rq, rqd, u, log)
    return 0


#: law id -> its entry (a plain function; :func:`compiled_law` compiles it).
ENTRIES = {LAW_PD: _pd, LAW_PID: _pid, LAW_LQI: _lqi, LAW_FCMAC: _fcmac, LAW_SMC: _smc,
           LAW_ALBUS: _albus, LAW_TILED: _tiled, LAW_SWITCH: _switching, LAW_PDVFF: _pdvff}


def signature():
    """The entries' Numba signature: int64 of (L, sel: int64 arrays; p, s, s_new, x, rq,
    rqd, rqdd: float64 arrays; learning, record: booleans; u, log, phis, work: float64
    arrays, ``log`` a slice of a log row). Every array is C-contiguous, as the Python
    classes pass theirs: a law compiled for the loop is then the one they call, not a
    second specialisation compiled again."""
    from numba import types

    i1, f1 = types.int64[::1], types.float64[::1]
    return types.int64(i1, i1, f1, f1, f1, f1, f1, f1, f1, types.boolean, types.boolean, f1,
                       f1, f1, f1)


_compiled: dict = {}


def compiled_law(law: int):
    """The entry of ``law`` compiled (once, with the on-disk cache), or the plain
    function when Numba is off. KeyError for an unknown id."""
    f = _compiled.get(law)
    if f is None:
        entry = ENTRIES[law]
        if _jit is None:
            f = _compiled[law] = entry
            return f
        f = _compiled[law] = njit(signature(), cache=True)(entry)
    return f
