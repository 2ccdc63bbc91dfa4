"""Writing files so that nothing half-written is ever left behind.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> atomic_write(d / "a.txt", lambda fh: fh.write("hello"))
>>> (d / "a.txt").read_text()
'hello'
>>> sorted(p.name for p in d.iterdir())
['a.txt']
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def default_mode(directory: bool = False) -> int:
    """The permissions an ordinary open()/mkdir() would give (0666/0777 less the umask);
    temporary files and folders are created 0600/0700 and are set to this when kept."""
    return (0o777 if directory else 0o666) & ~_umask()


def atomic_write(path: Path, write, mode="w", suffix=None):
    """Write through a temporary file in the same folder, then rename: a reader never
    sees a half-written file, and an interrupted write leaves none behind."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".",
                               suffix=suffix or path.suffix)
    try:
        with os.fdopen(fd, mode) as fh:
            write(fh)
        os.chmod(tmp, default_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


__all__ = ["atomic_write", "default_mode"]
