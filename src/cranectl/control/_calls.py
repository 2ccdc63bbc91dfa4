"""Compiled entry points for calling a law from Python: one call per sample with few
arguments.

Calling a compiled function from Python costs about 0.1 us per argument (Numba checks
each argument's type, then unboxes it), so a law kernel taking fourteen arrays pays
more for the call than a small law costs to compute. The entries here take the law's
fixed arrays packed into two buffers that the Controller object builds once, and
slice them inside compiled code; they call the law kernels of
:mod:`cranectl.control._kernels` unchanged (the same arithmetic as the compiled closed
loop).

:func:`pdfcmac_call` keeps the learned state double-buffered: ``S`` holds two copies of
the flat state of :func:`_kernels.pdfcmac_law`, the law reads row ``parity`` and writes
the other, and only after a successful step the parity flips. The channels (``log``)
and firing strengths (``phis``) alternate between two halves in the same way, so a
failed step (a NaN input) leaves every visible value as it was.

Layout of ``I`` (int64): ``[learning, record, parity, len(p), len(log), len(phis),
L (3), sel (...)]``; of ``F`` (float64): ``[p | log (2 halves) | phis (2 halves)
| work]``.
"""

from __future__ import annotations

from .._compile import njit
from . import _kernels as K

_jit = njit(cache=True)

#: Header entries of ``I`` before ``L``.
I_LEARNING, I_RECORD, I_PARITY, I_NP, I_NLOG, I_NPHI = range(6)
I_HEAD = 6


def _k(f):
    return _jit(f) if _jit is not None else f


_jit_inline = njit(cache=True, inline="always")


def _k_inline(f):
    """A kernel inlined into its compiled callers."""
    return _jit_inline(f) if _jit_inline is not None else f


@_k
def pdfcmac_call(I, F, S, x, rq, rqd, u):
    """One sample of PD + fuzzy CMAC (:func:`_kernels.pdfcmac_law`) on the packed buffers
    (module docstring); forces to ``u``. Returns the law's code (0, or 1 for a bad input, when
    nothing changed)."""
    par = I[I_PARITY]
    nq = I[I_NP]
    nl = I[I_NLOG]
    nph = I[I_NPHI]
    L = I[I_HEAD:I_HEAD + 3]
    sel = I[I_HEAD + 3:]
    p = F[0:nq]
    o = nq + (1 - par) * nl
    lg = F[o:o + nl]
    o = nq + 2 * nl + (1 - par) * nph
    phis = F[o:o + nph]
    w = F[nq + 2 * nl + 2 * nph:]
    s = S[par]
    s_new = S[1 - par]
    bad = K.pdfcmac_law(L, sel, p, s, s_new, x, rq, rqd, I[I_LEARNING] != 0, I[I_RECORD] != 0,
                        u, lg, phis, w)
    if bad == 0:
        I[I_PARITY] = 1 - par
    return bad


@_k_inline
def _add_antiswing(pa, sa, x, u, A, nl):
    """The composition (4.7) after the position law's force ``u``: ``A[nl:nl + 2]`` get
    A1, B1 (its forces on x and y), ``A[nl + 2:nl + 4]`` the anti-swing law's A2, B2
    (scratch ``A[nl + 4:nl + 7]``), and its force is added to ``u``."""
    A[nl] = u[0]
    A[nl + 1] = u[1]
    f = A[nl + 4:nl + 7]
    K.antiswing_law(pa, sa, x, f, A[nl + 2:nl + 4])
    for a in range(3):
        u[a] = u[a] + f[a]


@_k
def pdfcmac_antiswing_call(I, F, S, pa, sa, A, x, rq, rqd, u):
    """One sample of the composition (4.7) of PD + fuzzy CMAC with the anti-swing PID
    (4.9): :func:`pdfcmac_call`, then :func:`_kernels.antiswing_law` (parameters ``pa``,
    integral ``sa``, advanced in place) added to its forces, as the compiled loop
    composes them. ``A`` gets the composition's channels (the position law's, then A1,
    B1 (its forces on x and y), then A2, B2) and has three floats of scratch after
    them. Returns the position law's code; on a bad input nothing changed."""
    bad = pdfcmac_call(I, F, S, x, rq, rqd, u)
    if bad != 0:
        return bad
    nl = I[I_NLOG]
    o = I[I_NP] + I[I_PARITY] * nl  # the half the step just wrote
    for i in range(nl):
        A[i] = F[o + i]
    _add_antiswing(pa, sa, x, u, A, nl)
    return 0


#: Position laws :func:`law_antiswing_call` composes.
LAW_PD, LAW_PID = 0, 1


@_k
def law_antiswing_call(kind, pp, ps, pa, sa, A, x, rq, rqd, u):
    """One sample of the composition (4.7) of PD (``kind`` :data:`LAW_PD`) or PID
    (:data:`LAW_PID`, integral ``ps`` advanced in place) with the anti-swing PID, as
    :func:`pdfcmac_antiswing_call` composes them. ``A`` gets the channels: the position
    law's (none for PD, three for PID), A1, B1, A2, B2, then three floats of scratch."""
    nl = 0
    if kind == LAW_PD:
        K.pd_law(pp, x, rq, rqd, u)
    else:
        nl = 3
        K.pid_law(pp, ps, x, rq, rqd, u, A[0:3])
    _add_antiswing(pa, sa, x, u, A, nl)
