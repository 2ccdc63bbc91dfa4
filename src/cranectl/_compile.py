"""Numba, where it is wanted: one switch for the whole package.

Set ``CRANECTL_NO_NUMBA=1`` to run every kernel as plain Python (slow, for checking the
compiled paths against their sources).

Numba's on-disk cache keeps a compiled function until *its own* source file changes;
a kernel that calls kernels of other files (the compiled closed loop calls the laws,
the plant and the sensor) would keep running their old code after only those files
changed. So the first njit call compares a digest of every kernel source file with
the one recorded beside the cache, and drops the package's cached kernels when it
differs (they compile again, once).

Where Numba finds no place for its cache (the package's folders and HOME read-only),
the kernels are cached in a user cache folder of the package's own
(``$XDG_CACHE_HOME/cranectl/numba``, else one in the temporary folder that only the user
can write), or compiled uncached when there is none: never a traceback. The first run
of the compiled loop in a process says on stderr that it compiles, when it takes long
(:func:`compile_notice`).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

_ROOT = Path(__file__).resolve().parent
#: The files whose functions are compiled with the on-disk cache.
KERNEL_SOURCES = ("_compile.py", "reference.py", "plant/_kernels.py", "plant/_generated.py",
                  "control/_kernels.py", "control/_calls.py", "control/_learning_kernels.py",
                  "control/_laws.py",
                  "fcmac/_kernels.py", "fcmac/_tiled.py", "sim/_kernels.py", "sim/_fast.py")
_checked = False


def _purge_stale_cache(root: Path = _ROOT, sources=KERNEL_SOURCES, cache: Path | None = None) -> bool:
    """Drop the cached kernels under ``root`` (or, given, everything cached in the folder
    ``cache``) when one of ``sources`` changed since they were written (see the module
    docstring); True when it dropped them. Where the package's folders are not writable
    Numba keeps its cache elsewhere, and a reinstall gives every file a new stamp."""
    h = hashlib.sha256()
    for name in sources:
        h.update(name.encode())
        try:
            h.update((root / name).read_bytes())
        except OSError:
            pass
    digest = h.hexdigest()
    stamp = (cache if cache is not None else root / "__pycache__") / "kernel-sources.sha256"
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        subs = {(root / n).parent / "__pycache__" for n in sources} if cache is None else {cache}
        for sub in subs:
            pat = "**/" if cache is not None else ""
            for f in list(sub.glob(pat + "*.nbi")) + list(sub.glob(pat + "*.nbc")):
                f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: nothing of ours to drop
        return False
    return True


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=d).close()
        return True
    except OSError:
        return False


def fallback_cache_dir() -> Path | None:
    """A folder of the user's for the kernels' cache when Numba has none, or None."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        base = Path(xdg)
    else:
        try:
            base = Path.home() / ".cache"
        except (KeyError, RuntimeError):  # no home at all
            base = None
    if base is not None and _writable(base / "cranectl" / "numba"):
        return base / "cranectl" / "numba"
    uid = os.getuid() if hasattr(os, "getuid") else 0
    d = Path(tempfile.gettempdir()) / f"cranectl-numba-{uid}"
    try:
        d.mkdir(mode=0o700, exist_ok=True)
        st = d.stat()
        if st.st_uid == uid and st.st_mode & 0o077 == 0 and _writable(d):
            return d  # ours alone: nobody else can put code in it
    except OSError:
        pass
    return None


_fallback: list = []  # [folder or None] once looked for


def _cached(numba, args, options, f):
    """``numba.njit(*args, **options)(f)`` with the cache where Numba finds a place for
    it, in :func:`fallback_cache_dir`, or uncached."""
    try:
        return numba.njit(*args, **options)(f)
    except RuntimeError as e:
        if "cannot cache" not in str(e):
            raise
    if not _fallback:
        d = fallback_cache_dir()
        _fallback.append(d)
        if d is not None:
            _purge_stale_cache(_ROOT, KERNEL_SOURCES, cache=d)
            numba.config.CACHE_DIR = str(d)
    if _fallback[0] is not None:
        try:
            return numba.njit(*args, **options)(f)
        except RuntimeError as e:
            if "cannot cache" not in str(e):
                raise
    return numba.njit(*args, **{**options, "cache": False})(f)


def njit(*args, **options):
    """A decorator like ``numba.njit(*args, **options)`` (``args``: a signature, or
    none), or None when Numba is off or missing. With ``cache=True`` the cache goes where
    it can, else the function is compiled uncached (module docstring)."""
    global _checked
    if os.environ.get("CRANECTL_NO_NUMBA"):
        return None
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a core dependency
        return None
    if not options.get("cache"):
        return numba.njit(*args, **options)
    if not _checked:
        _checked = True
        _purge_stale_cache()
    return lambda f: _cached(numba, args, options, f)


def _say_line(text: str, stream) -> None:
    """One whole line, in one write; on a terminal the line the cursor is on (a parent's
    progress bar) is cleared first, and the bar is drawn again below at its next update."""
    clear = "\r\x1b[2K" if getattr(stream, "isatty", lambda: False)() else ""
    stream.write(f"{clear}{text}\n")
    stream.flush()


@contextmanager
def compile_notice(what: str = "the compiled loop's kernels", after: float = 1.0,
                   stream=None):
    """Say on stderr (``stream``) that the block compiles, when it is still running
    after ``after`` seconds, and how long it took: one line, ``cranectl: compiling ...
    (first run only) ... done in N s``. A block that ends sooner says nothing. In a worker
    process (a pool's: it shares its parent's stderr, the progress bar's, with the other
    workers) it says both in whole lines of their own, each written at once, so that the
    workers' lines do not run into each other or into the bar."""
    import multiprocessing

    t0 = time.perf_counter()
    lock = threading.Lock()
    state = {"said": False, "over": False}
    worker = multiprocessing.parent_process() is not None

    def say():
        with lock:
            if state["over"]:
                return
            state["said"] = True
            text = f"cranectl: compiling {what} (first run only) ..."
            if worker:
                _say_line(text, stream or sys.stderr)
            else:
                print(text, end="", file=stream or sys.stderr, flush=True)

    timer = threading.Timer(after, say)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        with lock:
            state["over"] = True
            if state["said"]:
                took = f"{time.perf_counter() - t0:.0f} s"
                if worker:
                    _say_line(f"cranectl: compiled {what} in {took}", stream or sys.stderr)
                else:
                    print(f" done in {took}", file=stream or sys.stderr, flush=True)
