"""Numba, where it is wanted: one switch for the whole package.

Set ``CRANECTL_NO_NUMBA=1`` to run every kernel as plain Python (slow, for checking the
compiled paths against their sources).
"""

from __future__ import annotations

import os


def njit(**options):
    """``numba.njit(**options)``, or None when Numba is off or missing."""
    if os.environ.get("CRANECTL_NO_NUMBA"):
        return None
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a core dependency
        return None
    return numba.njit(**options)
