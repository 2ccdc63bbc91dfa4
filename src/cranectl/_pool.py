"""Worker processes that die with this one: a process pool fed with the stop signals
held (:func:`pool_map`), and a map over tasks that forked workers inherit
(:func:`map_forked`). The batch runs (:mod:`cranectl.sim.batch`), the chapter job and
its report's figures all run on them.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

def _watch_parent(ppid: int) -> None:
    while True:
        threading.Event().wait(1.0)
        if os.getppid() != ppid:
            os._exit(1)


_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_held():
    """Hold Ctrl-C and SIGTERM back (delivered on leaving) while a process pool's own
    locks are taken: an interrupt raised inside ``submit`` or ``shutdown`` would leave a
    lock held and the pool's threads, and the exit, hanging."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _worker_init(ppid: int) -> None:
    """Make the worker die with the parent: PR_SET_PDEATHSIG on Linux, and a thread that
    exits when the parent changes (everywhere). A worker forked while the signals were
    held (:func:`signals_held`) inherits the mask: it is given back first."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if os.getppid() != ppid:  # the parent went before we got here
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(ppid,), daemon=True).start()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    # the parent's SIGTERM handler (an interrupt) is not the worker's: a worker told to
    # stop just stops, without a traceback from wherever it was waiting
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _context():
    methods = mp.get_all_start_methods()
    # fork shares the loaded (compiled) kernels; forkserver/spawn load them from the cache
    return mp.get_context("fork" if "fork" in methods else methods[0])


def pool_map(fn: Callable, jobs: Sequence[tuple], workers: int):
    """Yield ``(i, fn(*jobs[i]))`` as each job finishes, run by ``workers`` processes that
    die with this one (:func:`_worker_init`). The pool is made and fed with the stop
    signals held, so an interrupt cannot land inside ``submit``; when the caller stops
    (an exception, Ctrl-C, or closing the generator) the workers are killed at once,
    not after the jobs they hold. Use it inside ``contextlib.closing``."""
    ex = None
    jobs = list(jobs)
    workers = max(1, min(int(workers), len(jobs)))  # no process without a job to do
    try:  # around the feeding too: a signal held back is raised as the mask is restored
        with signals_held():
            ex = ProcessPoolExecutor(max_workers=workers, mp_context=_context(),
                                     initializer=_worker_init, initargs=(os.getpid(),))
            futs = {ex.submit(fn, *args): i for i, args in enumerate(jobs)}
        for f in as_completed(futs):
            yield futs[f], f.result()
    except BaseException:
        if ex is not None:
            with signals_held():
                procs = list((getattr(ex, "_processes", None) or {}).values())
                for proc in procs:
                    proc.kill()
                for proc in procs:  # gone before the caller cleans up what they wrote into
                    proc.join(5.0)
                # A worker killed while sending a result leaves half a message in the
                # result pipe, and the pool's manager thread blocks reading the rest,
                # for good: the interpreter then hangs at exit joining it. With the
                # workers gone, closing this process's own write end lets it read EOF,
                # see the pool broken, and end.
                writer = getattr(getattr(ex, "_result_queue", None), "_writer", None)
                if writer is not None:
                    writer.close()
                ex.shutdown(wait=False, cancel_futures=True)
        raise
    with signals_held():
        ex.shutdown()


#: The tasks of :func:`map_forked`, inherited by its forked workers.
_FORKED: list = []


def _call_forked(i: int):
    return _FORKED[i]()


def can_fork() -> bool:
    """True where worker processes start by fork (and so inherit this process's memory)."""
    return _context().get_start_method() == "fork"


def map_forked(tasks: Sequence[Callable[[], Any]], workers: int):
    """Yield ``(i, tasks[i]())`` as each task finishes, run by ``workers`` processes
    forked after the tasks exist (:func:`pool_map`: they die with this process and are
    killed at once when it stops). The workers inherit the tasks, closures over large data
    included: only the index goes to a worker and only the task's return value comes back,
    so return something small. Tasks are started in list order: put the longest first.
    With one worker, one task, or where processes do not start by fork, the tasks run
    here, in order. Use it inside ``contextlib.closing``."""
    global _FORKED
    tasks = list(tasks)
    if workers <= 1 or len(tasks) <= 1 or not can_fork():
        for i, task in enumerate(tasks):
            yield i, task()
        return
    if _FORKED:
        raise RuntimeError("map_forked does not nest")
    _FORKED = tasks
    try:
        with contextlib.closing(pool_map(_call_forked, [(i,) for i in range(len(tasks))],
                                         workers)) as done:
            yield from done
    finally:
        _FORKED = []


__all__ = ["can_fork", "map_forked", "pool_map", "signals_held"]
