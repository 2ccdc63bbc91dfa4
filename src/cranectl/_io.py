"""Writing files so that nothing half-written is ever left behind, and output folders
that are replaced only when cranectl wrote everything in them.

A job that writes an output folder records what it wrote in a manifest
(:data:`MANIFEST`, JSON) inside it. ``--overwrite`` replaces a folder only if the
manifest is there, names the same job and lists every file the folder holds: a folder
that never held a report, or one the user has added a file to, is refused.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> atomic_write(d / "a.txt", lambda fh: fh.write("hello"))
>>> (d / "a.txt").read_text()
'hello'
>>> sorted(p.name for p in d.iterdir())
['a.txt']
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

#: The manifest of an output folder: which job wrote it and which files.
MANIFEST = ".cranectl-manifest.json"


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
    if not path.parent.is_dir():  # say so of the file asked for, not of a temporary one
        raise FileNotFoundError(errno.ENOENT, f"cannot write {str(path)!r}: folder "
                                f"{str(path.parent)!r} does not exist", str(path))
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


class OutputError(ValueError):
    """An output destination that cannot be used; the message names it."""


def _files(folder: Path) -> list[str]:
    """Every file (and link) under ``folder``, relative, in POSIX form, manifest excluded."""
    out = []
    for root, dirs, files in os.walk(folder):
        for n in files + [d for d in dirs if os.path.islink(os.path.join(root, d))]:
            rel = Path(root, n).relative_to(folder).as_posix()
            if rel != MANIFEST:
                out.append(rel)
    return sorted(out)


def read_manifest(folder: Path) -> dict | None:
    """The manifest of ``folder`` as a dict, or None if it has none (or a broken one)."""
    try:
        m = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    if not (isinstance(m, dict) and isinstance(m.get("job"), str)
            and isinstance(m.get("files"), list)):
        return None
    return m


def write_manifest(folder: Path, job: str, files=None) -> Path:
    """Record that ``job`` wrote ``files`` (default: everything now in ``folder``)."""
    from . import __version__

    folder = Path(folder)
    names = sorted(set(_files(folder) if files is None else files))
    data = {"job": job, "cranectl": __version__, "files": names}
    atomic_write(folder / MANIFEST, lambda fh: json.dump(data, fh, indent=1))
    return folder / MANIFEST


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _leftover_re(name: str):
    return re.compile(re.escape(f".{name}.") + r"(partial|old)-(?:(\d+)-)?.*")


def clean_leftovers(out: Path) -> list[Path]:
    """Remove the ``.<name>.partial-*`` / ``.<name>.old-*`` folders beside ``out`` that an
    interrupted or killed job left (those whose process is gone); return them."""
    out = Path(out)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        return []
    pat = _leftover_re(out.name)
    gone = []
    for p in parent.iterdir():
        m = pat.fullmatch(p.name)
        if not m or not p.is_dir() or p.is_symlink():
            continue
        if m.group(2) is not None and _alive(int(m.group(2))):
            continue  # a job still running
        shutil.rmtree(p, ignore_errors=True)
        gone.append(p)
    return gone


def _writable_dir(d: Path, what: str) -> None:
    try:
        fd, probe = tempfile.mkstemp(dir=d, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(f"{what}: {str(d)!r} is not writable ({e.strerror or e})") from None


def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists():
        p = p.parent
    return p


def check_output_dir(out, job: str, overwrite: bool = False, files=None) -> Path:
    """Check an output folder before any work: nothing is created or changed here except
    the removal of leftovers of killed jobs (:func:`clean_leftovers`).

    ``files=None``: the job replaces the whole folder (:func:`publish_dir`); an existing,
    non-empty folder needs ``overwrite`` and a manifest of the same ``job`` listing all
    it holds. ``files`` (names): the job writes these files into the folder; each that
    exists must be listed in the folder's manifest. Errors (:class:`OutputError`) are
    one line naming the folder."""
    if out is None or str(out).strip() == "":
        raise OutputError("the output folder must be named, got an empty --out")
    out = Path(out)
    shown = repr(str(out))
    here = Path.cwd().resolve()
    try:
        out.exists()  # a name the system refuses (too long): said here, not as a traceback
    except OSError as e:
        raise OutputError(f"output {shown} cannot be used: {e.strerror or e}") from None
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {shown} is a file, not a folder; choose a folder for --out")
    full = out.resolve()
    if files is None and (full == here or full in here.parents):
        raise OutputError(f"output folder {shown} is the current folder or holds it; the "
                          f"report needs a folder of its own")
    if files is None and out.is_dir() and os.path.ismount(out):
        raise OutputError(f"output folder {shown} is a mount point and cannot be replaced; "
                          f"name a folder inside it")
    if out.is_dir():
        man = read_manifest(out)
        held = _files(out)
        if files is None and (held or man is not None):
            if not overwrite:
                raise OutputError(f"output folder {shown} exists and is not empty; pass "
                                  f"--overwrite or choose another --out")
            if man is None or man["job"] != job:
                what = "no manifest" if man is None else f"written by {man['job']!r}"
                raise OutputError(f"output folder {shown} was not written by cranectl {job} "
                                  f"({what}); refusing to replace it")
            foreign = sorted(set(held) - set(man["files"]))
            if foreign:
                more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
                raise OutputError(f"output folder {shown} holds files cranectl {job} did not "
                                  f"write ({', '.join(foreign[:3])}{more}); move them or "
                                  f"choose another --out")
        elif files is not None:
            mine = set(man["files"]) if man is not None else set()
            clash = sorted(f for f in files if (out / f).exists() and f not in mine)
            if clash:
                raise OutputError(f"output folder {shown} already holds {', '.join(clash)}, "
                                  f"which cranectl did not write; choose another --out")
        _writable_dir(out if files is not None else _nearest_existing(out.parent),
                      f"cannot write the output folder {shown}")
    else:
        base = _nearest_existing(out)
        if not base.is_dir():
            raise OutputError(f"output {shown} cannot be created: {str(base)!r} is a file")
        _writable_dir(base, f"cannot create the output folder {shown}")
    if files is None:
        clean_leftovers(out)
    return out


def claim_output_dir(out, job: str, files, overwrite: bool = False, resume=(),
                     create: bool = True) -> Path:
    """The output rule of a job that writes ``files`` (names) into the folder ``out`` in
    place (``run``, ``tune``), checked and applied before any work.

    :func:`check_output_dir` first: a file of ``files`` that exists and is not in the
    folder's manifest (a user's file) is refused, with or without ``overwrite``. Then an
    existing, non-empty folder needs ``overwrite``, as ``chapter`` does, unless all it
    holds is ``resume`` files this job wrote (an unfinished job to continue). The folder
    is then created, a link at the name of one of ``files`` is removed (the job writes a
    new file there, never through the link to whatever it points at), and the manifest
    records ``files`` before the first is written, so that a later ``--overwrite`` of a
    killed job is accepted. ``create=False`` only checks (nothing is created)."""
    out = check_output_dir(out, job, files=files)
    shown = repr(str(out))
    if out.is_dir():
        man = read_manifest(out)
        held = _files(out)
        mine = set(man["files"]) if man is not None and man["job"] == job else set()
        resuming = bool(held) and set(held) <= set(resume) & mine
        if held and not overwrite and not resuming:
            more = f" and {len(held) - 3} more" if len(held) > 3 else ""
            raise OutputError(f"output folder {shown} is not empty ({', '.join(held[:3])}{more});"
                              f" pass --overwrite or choose another --out")
        if man is not None and man["job"] != job and any((out / f).exists() for f in files):
            raise OutputError(f"output folder {shown} was written by cranectl {man['job']}; "
                              f"choose another --out")
    if not create:
        return out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"output folder {shown} cannot be created: {e.strerror or e}") from None
    for f in files:
        if (out / f).is_symlink():
            (out / f).unlink()
    prev = read_manifest(out)
    kept = prev["files"] if prev is not None and prev["job"] == job else []
    write_manifest(out, job, list(files) + kept)
    return out


def open_new(path: Path, mode: str = "w", **kw):
    """Open ``path`` as a new file for writing, never through a link: whatever is at the
    name (a file or a link) is removed first, and the file is created exclusively."""
    path = Path(path)
    if path.is_symlink() or path.is_file():
        path.unlink()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0),
                 default_mode())
    try:
        return os.fdopen(fd, mode, **kw)
    except BaseException:
        os.close(fd)
        raise


def new_partial_dir(out: Path) -> Path:
    """A fresh private folder beside ``out`` to build its replacement in (named after
    this process, so that a later job can tell it from a running one's)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.partial-{os.getpid()}-"))


def publish_dir(tmp: Path, out: Path, job: str) -> Path:
    """Write ``job``'s manifest into the finished ``tmp`` and move it to ``out``,
    replacing the previous folder (checked by :func:`check_output_dir`). Whatever
    fails or is interrupted, ``out`` is either the old folder or the new one, and no
    ``.partial-`` / ``.old-`` folder stays behind."""
    tmp, out = Path(tmp), Path(out)
    try:
        write_manifest(tmp, job)
        os.chmod(tmp, default_mode(directory=True))
        if not out.exists():
            os.replace(tmp, out)
            return out
        trash = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-{os.getpid()}-"))
        os.replace(out, trash)  # onto the empty folder: same parent, atomic
        try:
            os.replace(tmp, out)
        except BaseException:
            os.replace(trash, out)
            raise
        shutil.rmtree(trash, ignore_errors=True)
        return out
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


__all__ = ["MANIFEST", "OutputError", "atomic_write", "check_output_dir", "claim_output_dir",
           "clean_leftovers", "default_mode", "new_partial_dir", "open_new", "publish_dir",
           "read_manifest", "write_manifest"]
