"""The result of a run: named channels over time, saved in formats people open."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, default_mode  # noqa: F401 (re-exported)
from .._layout import INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS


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

    def window(self, t0: float, t1: float | None = None) -> "SimResult":
        """The part of the run with t0 <= t < t1."""
        m = self.time >= t0
        if t1 is not None:
            m &= self.time < t1
        return SimResult(self.time[m], {k: v[m] for k, v in self.channels.items()},
                         dict(self.units), dict(self.meta), self.status)

    # ---- persistence ------------------------------------------------------------
    def save(self, path) -> Path:
        """Save by extension: ``.npz`` (NumPy archive, round-trips), ``.csv`` (one
        column per channel, metadata in a ``.json`` beside it) or ``.mat`` (MATLAB)."""
        path = Path(path)
        ext = path.suffix.lower()
        if ext == ".npz":
            arrays = {"time": self.time, **{"ch:" + k: v for k, v in self.channels.items()}}
            info = json.dumps({"units": self.units, "meta": self.meta, "status": self.status},
                              default=_json_default)
            atomic_write(path, lambda fh: np.savez_compressed(fh, __info__=np.array(info),
                                                              **arrays), mode="wb")
        elif ext == ".csv":
            names = list(self.channels)

            def write(fh):
                w = csv.writer(fh)
                w.writerow(["time"] + names)
                data = np.column_stack([self.time] + [self.channels[n] for n in names])
                for row in data:
                    w.writerow([repr(float(v)) for v in row])

            atomic_write(path, write)
            info = {"units": self.units, "meta": self.meta, "status": self.status}
            atomic_write(path.with_suffix(".json"),
                         lambda fh: json.dump(info, fh, indent=2, default=_json_default))
        elif ext == ".mat":
            from scipy.io import savemat

            d = {"time": self.time[:, None], "status": self.status}
            d.update({_mat_name(k): v[:, None] for k, v in self.channels.items()})
            atomic_write(path, lambda fh: savemat(fh, d, do_compression=True), mode="wb")
        else:
            raise ValueError(f"unknown result format {ext!r} for {path}; use .npz, .csv or .mat")
        return path

    @classmethod
    def load(cls, path) -> "SimResult":
        """Load a result saved as ``.npz`` or ``.csv`` (with its ``.json``)."""
        path = Path(path)
        ext = path.suffix.lower()
        if ext == ".npz":
            with np.load(path, allow_pickle=False) as z:
                info = json.loads(str(z["__info__"]))
                ch = {k[3:]: z[k] for k in z.files if k.startswith("ch:")}
                t = z["time"]
        elif ext == ".csv":
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
            with open(path) as fh:
                names = next(csv.reader(fh))
            t = data[:, 0]
            ch = {n: data[:, i + 1] for i, n in enumerate(names[1:])}
            js = path.with_suffix(".json")
            info = json.loads(js.read_text()) if js.exists() else {}
        else:
            raise ValueError(f"cannot load {ext!r} results; use .npz or .csv")
        return cls(t, ch, info.get("units", {}), info.get("meta", {}), info.get("status", "ok"))

    def plot(self, path=None, title=None):
        """Positions against references, swing angles and forces over time."""
        from ..report.figures import plot_run

        return plot_run(self, path=path, title=title)


def _mat_name(k: str) -> str:
    return k.replace(".", "__")


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def default_units() -> dict[str, str]:
    u = dict(zip(STATE_NAMES, STATE_UNITS))
    u.update(dict(zip(INPUT_NAMES, INPUT_UNITS)))
    u.update({n + "_cmd": "N" for n in INPUT_NAMES})
    u.update({n + "_ref": un for n, un in zip(STATE_NAMES, STATE_UNITS)})
    return u
