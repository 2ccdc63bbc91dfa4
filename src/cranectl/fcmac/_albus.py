"""Albus's classic CMAC: crisp quantisation, ``l`` shifted tilings, optional hashing.

This is the crisp form of the association described in Section 4.2: each input is
quantised into regions, the quantisation is shifted ``l`` times (the "total shifting
times"), and an input activates exactly one receptive field (cell) per shift, so the
selection vectors ``lambda_q`` pick one cell per tiling. With rectangular (0/1) receptive
fields the normalised firing strengths of layer L4, ``phi_q = alpha_q / sum_j alpha_j``,
are ``1/l`` on the ``l`` active cells and 0 elsewhere, and the output is (4.5)
``y = W phi``, the mean of the active weights.

Quantisation. With ``s = (x - lo) / (hi - lo)`` and ``m = resolution``, tiling
``t = 0 .. l-1`` is shifted by ``t/l`` of a cell::

    k_j(t) = floor(m s_j + t / l),      k_j in {0, ..., m}

so each tiling has ``m + 1`` cells per input (the shift needs the extra one), and
``l (m + 1)^n`` cells in all. Inputs outside ``[lo, hi]`` are clipped to the range first,
so they fall in the edge cells (a crisp CMAC has nothing outside its grid); ``s = 1``
belongs to the last cell of the unshifted tiling.

Memory. ``memory_size=None`` stores every cell (disjoint address ranges per tiling, no
collisions). An integer hashes the cell's (tiling, k_1..k_n) into that many weights with
a fixed, platform-independent hash (a uint64 linear key through the SplitMix64
finaliser, modulo ``memory_size``). Colliding cells share a weight; then ``phi`` has
an entry ``2/l`` (or more) and still sums to 1.

Learning. ``dW = +dt k_w r phi^T``: the same sign as the FCMAC weights law (derived in
:mod:`cranectl.fcmac._fcmac`), i.e. the LMS rule of Albus's CMAC when ``r = target - y``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _kernels as _K
from ._fcmac import (_check_dt, _check_int, _check_positive, _normalise_range, _readonly,
                     _writable)

__all__ = ["AlbusCMAC", "AlbusConfig", "AlbusParams", "active_cells"]

#: Largest unhashed table (cells per output) before hashing is required.
MAX_UNHASHED = 10_000_000

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLD = np.uint64(0x9E3779B97F4A7C15)


@dataclass(frozen=True)
class AlbusConfig:
    """Structure, input scaling and gain of one Albus CMAC.

    Attributes
    ----------
    n_inputs, n_outputs
        Input and output dimensions.
    lo, hi
        Raw range per input mapped onto ``[0, 1]`` (``None``: unit box; a number is
        broadcast). Inputs outside are clipped to the edge cells.
    resolution
        Quantisation levels ``m`` per input (default 10).
    n_tilings
        Number ``l`` of shifted tilings (default 8); generalisation width is one cell,
        resolution within it ``1/(m l)``.
    memory_size
        ``None`` (default): no hashing, ``l (m+1)^n`` weights per output (at most
        ``MAX_UNHASHED``). An integer: hash into that many weights per output.
    k_w
        Learning gain of ``dW = dt k_w r phi^T`` (default 10, as the FCMAC's ``K_w``).
    """

    n_inputs: int
    n_outputs: int = 1
    lo: tuple[float, ...] | None = None
    hi: tuple[float, ...] | None = None
    resolution: int = 10
    n_tilings: int = 8
    memory_size: int | None = None
    k_w: float = 10.0
    _lo: np.ndarray = field(init=False, repr=False, compare=False)
    _inv_range: np.ndarray = field(init=False, repr=False, compare=False)
    _offsets: np.ndarray = field(init=False, repr=False, compare=False)
    _strides: np.ndarray = field(init=False, repr=False, compare=False)
    _base: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_int(self, "n_inputs", 1)
        _check_int(self, "n_outputs", 1)
        _normalise_range(self)
        _check_int(self, "resolution", 1)
        _check_int(self, "n_tilings", 1)
        if self.memory_size is not None:
            _check_int(self, "memory_size", 1)
        elif self.n_cells_unhashed > MAX_UNHASHED:
            raise ValueError(
                f"AlbusConfig.memory_size=None needs n_tilings*(resolution+1)**n_inputs = "
                f"{self.n_cells_unhashed} weights (> {MAX_UNHASHED}); set memory_size to hash"
            )
        _check_positive(self, "k_w")
        # Address arithmetic, fixed once: tiling shifts t/l, and the linear address
        # t (m+1)^n + sum_j k_j (m+1)^j (int64 unhashed; uint64, wrapping, as hash key).
        m1, n, l = self.resolution + 1, self.n_inputs, self.n_tilings
        offsets = np.arange(l, dtype=float)[:, None] / l
        if self.memory_size is None:
            strides = m1 ** np.arange(n, dtype=np.int64)
            base = np.arange(l, dtype=np.int64) * m1**n
        else:
            with np.errstate(over="ignore"):
                radix = np.uint64(m1)
                strides = radix ** np.arange(n, dtype=np.uint64)
                base = np.arange(l, dtype=np.uint64) * (radix ** np.uint64(n))
        for name, a in (("_offsets", offsets), ("_strides", strides), ("_base", base)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def n_cells_unhashed(self) -> int:
        return self.n_tilings * (self.resolution + 1) ** self.n_inputs

    @property
    def n_weights(self) -> int:
        """Weights per output: ``memory_size``, or every cell when not hashing."""
        return self.n_cells_unhashed if self.memory_size is None else self.memory_size


_ONE_MINUS = float(np.nextafter(1.0, 0.0))


def active_cells(config: AlbusConfig, s) -> np.ndarray:
    """Weight indices (``(n_tilings,)``, int64) activated by scaled input ``s`` (``(n,)``).

    One cell per tiling; with hashing two tilings may share an index. ``s`` is clipped
    to ``[0, 1)`` first: inputs outside the range fall in the edge cells.
    """
    m, n = config.resolution, config.n_inputs
    s = np.asarray(s, dtype=float)
    if s.shape != (n,):
        raise ValueError(f"s must have shape ({n},), got {s.shape}")
    if not math.isfinite(float(s.sum())):
        raise ValueError(f"Albus CMAC input must be finite, got s={s!r}")
    idx = np.empty(config.n_tilings, dtype=np.int64)  # the kernel clips s to [0, 1)
    _K.albus_active(np.array(s), m, config.n_tilings, config.memory_size or 0, idx)
    return idx


@dataclass(frozen=True, eq=False)
class AlbusParams:
    """The Albus CMAC's only parameters: the weight table ``W`` (``n_outputs x n_weights``)."""

    W: np.ndarray


class AlbusCMAC:
    """Albus's CMAC with the FCMAC object's interface.

    ``y = net(x)`` (raw input ``(n_inputs,)`` -> ``(n_outputs,)``),
    ``net.learn(x, r, dt)`` (``dW = dt k_w r phi^T``), ``reset()``, ``norms()``,
    ``last_phi``. Weights start at zero; the CMAC has no random parameters, so ``seed``
    is accepted for interface compatibility and changes nothing. ``norms()`` has only
    ``"W"`` (there are no centres or widths).
    """

    def __init__(self, config: AlbusConfig, seed: int = 0):
        if not isinstance(config, AlbusConfig):
            raise TypeError(f"config must be an AlbusConfig, got {type(config).__name__}")
        self.config = config
        self.seed = seed
        self.W = np.zeros((config.n_outputs, config.n_weights))
        self._last_active = np.zeros(0, dtype=np.int64)
        self._idx = self._last_active  # the same, writable, for the kernels
        self._last_key = None

    def _active(self, x_raw) -> np.ndarray:
        """Active weight indices at ``x_raw``, reusing the latest when the input repeats."""
        cfg = self.config
        x = np.asarray(x_raw, dtype=float)
        if x.shape != cfg._lo.shape:
            raise ValueError(f"x_raw must have shape ({cfg.n_inputs},), got {x.shape}")
        s = (x - cfg._lo) * cfg._inv_range
        key = s.tobytes()
        if key != self._last_key:
            self._idx = active_cells(cfg, s)
            self._last_active = _readonly(self._idx)
            self._last_key = key
        return self._idx

    def __call__(self, x_raw) -> np.ndarray:
        idx = self._active(x_raw)
        if idx.size > _K.ALBUS_MAX_TILINGS:  # numpy's recursive pairwise sum
            return self.W[:, idx].sum(axis=1) * (1.0 / self.config.n_tilings)
        y = np.empty(self.config.n_outputs)
        _K.albus_forward(self.W, idx, np.empty(idx.size), y)
        return y

    def learn(self, x_raw, r, dt: float) -> None:
        """``W <- W + dt k_w r phi^T`` at raw input ``x_raw``; ``phi = onehots / l``."""
        cfg = self.config
        _check_dt(dt)
        r = np.asarray(r, dtype=float).reshape(-1)
        if r.shape != (cfg.n_outputs,):
            raise ValueError(f"r must have shape ({cfg.n_outputs},), got {r.shape}")
        if not math.isfinite(float(r.sum())):
            raise ValueError(f"r must be finite, got {r!r}")
        idx = self._active(x_raw)
        if not self.W.flags.writeable:  # a snapshot handed in (set_kernel_state's view)
            self.W = self.W.copy()
        _K.albus_learn(self.W, idx, _writable(r), float(dt), cfg.k_w)

    def reset(self) -> None:
        """Weights back to zero."""
        self.W = np.zeros((self.config.n_outputs, self.config.n_weights))
        self._last_active = self._idx = np.zeros(0, dtype=np.int64)
        self._last_key = None

    @property
    def params(self) -> AlbusParams:
        """The live weight table as ``params.W`` (``n_outputs x n_weights``), like FCMAC's."""
        return AlbusParams(self.W)

    @property
    def last_active(self) -> np.ndarray:
        """Weight indices activated by the latest evaluation (one per tiling)."""
        return self._last_active

    @property
    def last_phi(self) -> np.ndarray:
        """Dense ``phi`` (``(n_weights,)``) of the latest evaluation: counts / ``l``."""
        phi = np.zeros(self.config.n_weights)
        np.add.at(phi, self._last_active, 1.0 / self.config.n_tilings)
        return phi

    def norms(self) -> dict[str, float]:
        """Frobenius norm of ``W``."""
        return {"W": float(np.linalg.norm(self.W))}

    def __repr__(self) -> str:
        c = self.config
        return (
            f"AlbusCMAC(n_inputs={c.n_inputs}, n_outputs={c.n_outputs}, "
            f"resolution={c.resolution}, n_tilings={c.n_tilings}, memory_size={c.memory_size})"
        )
