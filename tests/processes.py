"""Helpers for tests that check no process outlives the one that started it."""

import os
import time


def alive(pid: int) -> bool:
    """True while ``pid`` runs; a zombie waiting for its (dead) parent's reaper counts
    as gone."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def survivors(pids, timeout: float = 10.0, poll: float = 0.2) -> list[int]:
    """The processes of ``pids`` still alive after waiting up to ``timeout`` s for them
    to go."""
    deadline = time.time() + timeout
    left = list(pids)
    while left and time.time() < deadline:
        time.sleep(poll)
        left = [p for p in left if alive(p)]
    return left
