"""Controllers by name, as the CLI and the experiments build them."""

from __future__ import annotations

from collections.abc import Callable

from .antiswing import AntiSwingPID, Composite
from .pid import CHAPTER_KD, CHAPTER_KI, CHAPTER_KP, PD, PID


def _pd(ts, u_max, kp, kd, ki, seed):
    return PD(kp, kd)


def _pid(ts, u_max, kp, kd, ki, seed):
    return PID(kp, kd, ki, ts=ts, u_max=u_max)


def _with_as(build):
    def f(ts, u_max, kp, kd, ki, seed):
        return Composite(build(ts, u_max, kp, kd, ki, seed), AntiSwingPID(ts=ts))

    return f


BUILDERS: dict[str, tuple[Callable, str]] = {
    "pd": (_pd, "position PD (4.14 without compensation)"),
    "pd+antiswing": (_with_as(_pd), "PD with the anti-swing PID (4.7), (4.9)"),
    "pid": (_pid, "position PID with anti-windup"),
    "pid+antiswing": (_with_as(_pid), "PID with the anti-swing PID: the chapter's comparison"),
}


def register(name: str, build: Callable, doc: str) -> None:
    BUILDERS[name] = (build, doc)


def names() -> list[str]:
    return list(BUILDERS)


def build(name: str, ts: float = 0.01, u_max=None, kp=CHAPTER_KP, kd=CHAPTER_KD,
          ki=CHAPTER_KI, seed: int = 0):
    """Build the named controller with position gains (kp, kd, ki) on (x_w, y_w, R)."""
    try:
        fn, _ = BUILDERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(BUILDERS)}") from None
    return fn(ts, u_max, kp, kd, ki, seed)
