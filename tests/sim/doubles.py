"""Test doubles of the simulation tests: controllers that go wrong on purpose."""

from __future__ import annotations

from cranectl.control.pid import PD


class BreakingPD:
    """A PD (plain Python: the per-sample loop runs it) that, from its sample ``after +
    1`` on, returns ``then(u)`` in place of its forces ``u``; ``then`` may raise."""

    def __init__(self, after: int, then):
        self.inner, self.after, self.then = PD(), after, then
        self.ts, self.learning, self.learned_keys = self.inner.ts, False, ()
        self.log = {}

    def reset(self):
        self.inner.reset()
        self.n = 0

    def __call__(self, t, x, ref):
        self.n += 1
        u = self.inner(t, x, ref)
        self.log = self.inner.log
        return u if self.n <= self.after else self.then(u)
