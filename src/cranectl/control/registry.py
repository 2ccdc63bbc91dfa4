"""Controllers by name, as the CLI and the experiments build them."""

from __future__ import annotations

from collections.abc import Callable

from .antiswing import AntiSwingPID, Composite, DampedComposite, SwingDamper
from .pid import CHAPTER_KD, CHAPTER_KI, CHAPTER_KP, PD, PID


def _pd(ts, u_max, kp, kd, ki, seed):
    return PD(kp, kd)


def _pid(ts, u_max, kp, kd, ki, seed):
    return PID(kp, kd, ki, ts=ts, u_max=u_max)


def _with_as(build):
    def f(ts, u_max, kp, kd, ki, seed):
        return Composite(build(ts, u_max, kp, kd, ki, seed), AntiSwingPID(ts=ts))

    return f


def _with_damper(build):
    def f(ts, u_max, kp, kd, ki, seed):
        return DampedComposite(build(ts, u_max, kp, kd, ki, seed),
                               SwingDamper(kp=tuple(kp)[:2], kd=tuple(kd)[:2], ts=ts))

    return f


def _fcmac(kind, law):
    def f(ts, u_max, kp, kd, ki, seed):
        from .pd_fcmac import PDFCMAC, make_networks

        opts = {"memory_size": 4096} if kind == "albus" else {"law": law}
        return PDFCMAC(kp, kd, ts=ts, networks=make_networks(kind=kind, seed=seed, **opts),
                       name=f"pd+{kind}" + ("41" if law == "weights" else ""))

    return f


BUILDERS: dict[str, tuple[Callable, str]] = {
    "pd": (_pd, "position PD (4.14 without compensation)"),
    "pd+antiswing": (_with_as(_pd), "PD with the anti-swing PID (4.7), (4.9)"),
    "pid": (_pid, "position PID with anti-windup"),
    "pid+antiswing": (_with_as(_pid), "PID with the anti-swing PID: the chapter's comparison"),
    "pd+fcmac": (_fcmac("fcmac", "full"), "PD with FCMAC compensation (4.14), Theorem 4.2 law"),
    "pd+fcmac+antiswing": (_with_as(_fcmac("fcmac", "full")),
                           "the chapter's controller: PD + FCMAC (4.2) + anti-swing PID"),
    "pd+fcmac41+antiswing": (_with_as(_fcmac("fcmac", "weights")),
                             "PD + FCMAC with the Theorem 4.1 law (weights only) + anti-swing"),
    "pd+albus+antiswing": (_with_as(_fcmac("albus", "full")),
                           "PD + Albus CMAC compensation + anti-swing"),
    "pd+damper": (_with_damper(_pd), "PD with the redesigned swing damper (reference shift)"),
    "pd+fcmac+damper": (_with_damper(_fcmac("fcmac", "full")),
                        "PD + FCMAC (4.2) with the redesigned swing damper (reference shift)"),
}


def build(name: str, ts: float = 0.01, u_max=None, kp=CHAPTER_KP, kd=CHAPTER_KD,
          ki=CHAPTER_KI, seed: int = 0):
    """Build the named controller with position gains (kp, kd, ki) on (x_w, y_w, R)."""
    try:
        fn, _ = BUILDERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(BUILDERS)}") from None
    return fn(ts, u_max, kp, kd, ki, seed)
