"""Timing shared by the benchmark scripts."""

from __future__ import annotations

import statistics
import time


def median_time(fn, repeat, warm=True):
    """Median wall time of ``fn()`` over ``repeat`` calls; ``warm`` is True (one call of
    ``fn`` first), False, or a callable that warms up (loads the compiled kernels)."""
    if callable(warm):
        warm()
    elif warm:
        fn()
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)
