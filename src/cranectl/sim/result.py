"""The result of a run: named channels over time, saved in formats people open."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, default_mode  # noqa: F401 (re-exported)
from .._layout import INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS


def _savez(fh, arrays: dict) -> None:
    """``np.savez_compressed`` at zlib level 1: the same archive (one ``.npy`` member per
    array, deflated; ``np.load`` reads it alike), about the same size for float data,
    written in about 60 % of the default level's time."""
    import zipfile

    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED, compresslevel=1,
                         allowZip64=True) as z:
        for name, a in arrays.items():
            with z.open(name + ".npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(a), allow_pickle=False)


@dataclass
class SimResult:
    """Named channels sampled at the controller rate.

    ``time`` [s]; ``channels`` maps a name to an array of the same length: the states
    (:data:`cranectl.STATE_NAMES`), the references (``<name>_ref``, ``<name>_dot_ref``),
    the forces applied (``F_x`` ...) and commanded (``F_x_cmd`` ...), and whatever the
    controller logs (``ctrl.<name>``). ``status`` is ``"ok"`` or says why the run stopped
    early; what was computed up to then is kept.
    """

    time: np.ndarray
    channels: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    status: str = "ok"

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"no channel {name!r}; have {', '.join(self.channels)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.channels

    def __len__(self) -> int:
        return len(self.time)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def states(self) -> np.ndarray:
        """(N, 10) states in :data:`STATE_NAMES` order."""
        return np.column_stack([self.channels[n] for n in STATE_NAMES])

    @property
    def inputs(self) -> np.ndarray:
        """(N, 3) applied forces [F_x, F_y, F_R]."""
        return np.column_stack([self.channels[n] for n in INPUT_NAMES])

    def window(self, t0: float, t1: float | None = None) -> SimResult:
        """The part of the run with t0 <= t < t1."""
        m = self.time >= t0
        if t1 is not None:
            m &= self.time < t1
        return SimResult(self.time[m], {k: v[m] for k, v in self.channels.items()},
                         dict(self.units), dict(self.meta), self.status)

    # ---- persistence ------------------------------------------------------------
    def _info(self) -> dict:
        return {"units": self.units, "meta": self.meta, "status": self.status}

    def save(self, path) -> Path:
        """Save by extension: ``.npz`` (NumPy archive), ``.csv`` (one column per channel,
        units, status and metadata in a ``.json`` beside it) or ``.mat`` (MATLAB: one
        column vector per channel, dots in names as ``__``, units, status and metadata as
        the JSON string ``cranectl_info``). All three load back with :meth:`load`."""
        path = Path(path)
        ext = path.suffix.lower()
        if ext == ".npz":
            arrays = {"time": self.time, **{"ch:" + k: v for k, v in self.channels.items()}}
            # the members the archive must hold, each with its CRC-32: a damaged central
            # directory that loses members, or a member that changed, is seen on load
            info = json.dumps({**self._info(), "members": {
                n: _crc(np.asanyarray(a)) for n, a in arrays.items()}}, default=_json_default)
            atomic_write(path, lambda fh: _savez(fh, {"__info__": np.array(info), **arrays}),
                         mode="wb")
        elif ext == ".csv":
            names = list(self.channels)

            def write(fh):
                w = csv.writer(fh)
                w.writerow(["time"] + names)
                data = np.column_stack([self.time] + [self.channels[n] for n in names])
                for row in data:
                    w.writerow([repr(float(v)) for v in row])

            atomic_write(path.with_suffix(".json"), lambda fh: json.dump(
                self._info(), fh, indent=2, default=_json_default))
            atomic_write(path, write)
        elif ext == ".mat":
            from scipy.io import savemat

            names = {_mat_name(k): k for k in self.channels}
            if len(names) != len(self.channels) or "time" in names or "cranectl_info" in names:
                raise ValueError(f"channel names of this result collide in MATLAB's naming "
                                 f"for {path}")
            info = dict(self._info(), channels=names)
            d = {"time": self.time[:, None],
                 "cranectl_info": json.dumps(info, default=_json_default)}
            d.update({m: self.channels[k][:, None] for m, k in names.items()})
            atomic_write(path, lambda fh: savemat(fh, d, do_compression=True), mode="wb")
        else:
            raise ValueError(f"unknown result format {ext!r} for {path}; use .npz, .csv or .mat")
        return path

    @classmethod
    def load(cls, path) -> SimResult:
        """Load a result saved by :meth:`save` (``.npz``, ``.csv`` with its ``.json``, or
        ``.mat``). A missing, corrupted or partial file raises :class:`ResultFileError`
        (a ValueError) whose one-line message names the file and what is wrong."""
        path = Path(path)
        ext = path.suffix.lower()
        if ext not in (".npz", ".csv", ".mat"):
            raise ResultFileError(f"{path}: cannot load {ext or 'extension-less'!r} results; "
                                  f"use .npz, .csv or .mat")
        if not path.is_file():
            raise ResultFileError(f"{path}: no such file" if not path.exists()
                                  else f"{path}: not a file")
        try:
            if ext == ".npz":
                t, ch, info = _load_npz(path)
            elif ext == ".csv":
                t, ch, info = _load_csv(path)
            else:
                t, ch, info = _load_mat(path)
        except ResultFileError:
            raise
        except (OSError, ValueError, KeyError, IndexError, TypeError, EOFError,
                StopIteration, UnicodeDecodeError, MemoryError, RecursionError,
                NotImplementedError) as e:
            msg = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise ResultFileError(f"{path}: corrupted or not a cranectl result "
                                  f"({type(e).__name__}: {msg})") from None
        return _checked(path, t, ch, info, cls)

    def plot(self, path=None, title=None):
        """Positions against references, swing angles and forces over time."""
        from .plot import plot_run

        return plot_run(self, path=path, title=title)


class ResultFileError(ValueError):
    """A result file that cannot be loaded; the message names the file."""


def _crc(a: np.ndarray) -> int:
    import zlib

    return zlib.crc32(np.ascontiguousarray(a).view(np.uint8).reshape(-1).data) \
        if a.size else 0


def _member(z, zi, path):
    """One ``.npy`` member, its header checked against the member's size before any
    memory is allocated for it (a header may claim any shape)."""
    with z.open(zi) as f:
        version = np.lib.format.read_magic(f)
        read_header = {(1, 0): np.lib.format.read_array_header_1_0,
                       (2, 0): np.lib.format.read_array_header_2_0}.get(version)
        if read_header is None:
            raise ResultFileError(f"{path}: member {zi.filename} has .npy format version "
                                  f"{version}, not one cranectl writes")
        shape, fortran, dtype = read_header(f)
        if dtype.hasobject:
            raise ResultFileError(f"{path}: member {zi.filename} holds Python objects")
        n = 1
        for d in shape:
            n *= int(d)
        if n * dtype.itemsize > zi.file_size:
            raise ResultFileError(f"{path}: member {zi.filename} claims {n} values of "
                                  f"{dtype.itemsize} bytes but holds {zi.file_size} bytes")
        a = np.empty(n, dtype=dtype)
        got = f.readinto(memoryview(a).cast("B")) if a.nbytes else 0
        if got != a.nbytes:
            raise ResultFileError(f"{path}: member {zi.filename} is truncated")
        f.read()  # to the end: the member's CRC-32 is checked there
    return a.reshape(shape[::-1]).T if fortran else a.reshape(shape)


def _load_npz(path):
    import zipfile
    import zlib

    if not zipfile.is_zipfile(path):
        raise ResultFileError(f"{path}: not a NumPy .npz archive (empty, truncated or another "
                              f"format)")
    arrays = {}
    try:
        with zipfile.ZipFile(path) as z:
            for zi in z.infolist():
                if not zi.filename.endswith(".npy"):
                    raise ResultFileError(f"{path}: not a cranectl result (member "
                                          f"{zi.filename[:60]!r})")
                arrays[zi.filename[:-4]] = _member(z, zi, path)
    except (zipfile.BadZipFile, zlib.error, NotImplementedError, EOFError) as e:
        raise ResultFileError(f"{path}: damaged archive ({type(e).__name__}: "
                              f"{str(e).splitlines()[0] if str(e) else ''})") from None
    if "__info__" not in arrays or "time" not in arrays:
        missing = "__info__" if "__info__" not in arrays else "time"
        raise ResultFileError(f"{path}: not a cranectl result (no {missing!r} entry)")
    info = json.loads(str(arrays.pop("__info__")[()]))
    members = info.pop("members", None) if isinstance(info, dict) else None
    if members is not None:  # results saved before the member list have none to check
        if not isinstance(members, dict):
            raise ResultFileError(f"{path}: metadata lists its members wrongly")
        lost = sorted(set(members) - set(arrays))
        if lost:
            raise ResultFileError(f"{path}: damaged archive: {len(lost)} of its {len(members)}"
                                  f" arrays are missing ({', '.join(lost[:3])})")
        t_shape = arrays["time"].shape
        for n, a in arrays.items():
            if n != "time" and a.shape != t_shape:
                continue  # its sample count is named below (_checked)
            if n not in members or members[n] != _crc(a):
                shown = n[3:] if n.startswith("ch:") else n
                raise ResultFileError(f"{path}: damaged archive: {shown!r} does not match "
                                      f"its checksum")
    ch = {k[3:]: a for k, a in arrays.items() if k.startswith("ch:")}
    return arrays["time"], ch, info


def _load_csv(path):
    js = path.with_suffix(".json")
    if not js.is_file():
        raise ResultFileError(f"{path}: its metadata file {js.name} (units, status, settings) "
                              f"is missing; a .csv result is saved with a .json beside it")
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ResultFileError(f"{path}: empty file")
    names = rows[0]
    if not names or names[0] != "time":
        raise ResultFileError(f"{path}: first column must be 'time', got {names[:1]!r}")
    body = [r for r in rows[1:] if r]
    for i, r in enumerate(body):
        if len(r) != len(names):
            raise ResultFileError(f"{path}: row {i + 2} has {len(r)} values, the header "
                                  f"names {len(names)} columns")
    try:
        data = np.array(body, dtype=float).reshape(len(body), len(names))
    except ValueError as e:
        raise ResultFileError(f"{path}: a value is not a number ({e})") from None
    info = json.loads(js.read_text())
    return data[:, 0], {n: data[:, i + 1] for i, n in enumerate(names[1:])}, info


def _load_mat(path):
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        d = loadmat(path)
    except MatReadError as e:
        raise ResultFileError(f"{path}: not a MATLAB file or truncated ({e})") from None
    if "cranectl_info" not in d or "time" not in d:
        raise ResultFileError(f"{path}: not a cranectl result (no cranectl_info or time)")
    raw = d["cranectl_info"]
    info = json.loads(str(raw[0]) if np.ndim(raw) else str(raw))
    names = info.pop("channels", {})
    ch = {}
    for m, k in names.items():
        if m not in d:
            raise ResultFileError(f"{path}: channel {k!r} ({m}) is missing")
        ch[k] = np.asarray(d[m], dtype=float).reshape(-1)
    return np.asarray(d["time"], dtype=float).reshape(-1), ch, info


def _checked(path, t, ch, info, cls):
    if not isinstance(info, dict):
        raise ResultFileError(f"{path}: metadata is not a JSON object")
    t = np.asarray(t)
    if t.ndim != 1 or t.size == 0:
        raise ResultFileError(f"{path}: time must be a non-empty vector, got shape {t.shape}")
    if not (np.issubdtype(t.dtype, np.floating) or np.issubdtype(t.dtype, np.integer)):
        raise ResultFileError(f"{path}: time must be numbers, got {t.dtype}")
    for k in ("units", "meta"):
        if info.get(k) is not None and not isinstance(info[k], dict):
            raise ResultFileError(f"{path}: metadata {k} must be a JSON object, got "
                                  f"{type(info[k]).__name__}")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ResultFileError(f"{path}: time is not increasing")
    for name, v in ch.items():
        if not (np.issubdtype(np.asarray(v).dtype, np.number)
                or np.issubdtype(np.asarray(v).dtype, np.bool_)):
            raise ResultFileError(f"{path}: channel {name!r} must be numbers, got "
                                  f"{np.asarray(v).dtype}")
        if np.shape(v) != t.shape:
            raise ResultFileError(f"{path}: channel {name!r} has {np.size(v)} samples, time "
                                  f"has {t.size}")
    status = info.get("status")
    if not isinstance(status, str):
        raise ResultFileError(f"{path}: no run status in its metadata")
    return cls(t, ch, dict(info.get("units") or {}), dict(info.get("meta") or {}), status)


def _mat_name(k: str) -> str:
    return k.replace(".", "__")


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def default_units() -> dict[str, str]:
    """Units of the loop's own channels: states, references, forces, saturation flags
    (``sat_x`` ...: 1 when the commanded force was beyond its limit, else 0)."""
    u = dict(zip(STATE_NAMES, STATE_UNITS))
    u.update(dict(zip(INPUT_NAMES, INPUT_UNITS)))
    u.update({n + "_cmd": "N" for n in INPUT_NAMES})
    u.update({n + "_ref": un for n, un in zip(STATE_NAMES, STATE_UNITS)})
    u.update({"sat_" + n[2:]: "1" for n in INPUT_NAMES})
    return u


#: Units of the quantities the package's controllers log, by name pattern (first match).
LOG_UNITS: tuple[tuple[str, str], ...] = (
    (r"[AB][12]", "N"),  # the position and anti-swing parts of F_x, F_y (4.7)
    (r"f_hat_[xyR]", "N"),  # the compensator's estimate of f(s)
    (r"r_[xyR]", "m/s"),  # the filtered error r = e_dot + Lambda e
    (r"int_[xyR]", "m s"),  # integrals of the position errors
    (r"norm_W_[xyR]", "N"),  # Frobenius norm of the output weights
    (r"norm_(c|sigma)_[xyR]", "1"),  # centres and widths on inputs scaled into [0, 1]
    (r"W_[xyR]_\d+", "N"),
    (r"phi_[xyR]_\d+", "1"),
    (r"theta_[ab]", "rad"),
    (r"shift_[xy]", "m"),
    (r"entry_[xyR]", "m"),  # the swing damper's entry: its shift of the reference
    (r"c_[ab]", "m/(rad s)"),  # the swing damper's rate gain: reference speed per rad
    (r"fhat_\w+_[xyR]", "N"),  # a switching candidate's estimate of f(s)
    (r"J_\w+", "N^2"),  # its index alpha e^2 + beta int e^2 (alpha [1], beta [1/s])
    (r"driver|switched|n_switches", "1"),  # candidate index, flag, count
)


def controller_units(controller, names) -> dict[str, str]:
    """Units of the ``ctrl.<name>`` channels: the controller's own ``log_units`` if it
    declares them, else :data:`LOG_UNITS`, else ``"?"`` (unknown, never silently none)."""
    import re

    own = dict(getattr(controller, "log_units", None) or {})
    out = {}
    for n in names:
        unit = own.get(n)
        if unit is None:
            unit = next((u for pat, u in LOG_UNITS if re.fullmatch(pat, n)), "?")
        out["ctrl." + n] = unit
    return out
