"""The general tiled fuzzy CMAC of Section 4.2: quantisation into ``m`` elements, blocks of
``p`` elements, ``l`` shifted layers, a Gaussian basis per block and the association
selection ``lambda_q``; sparse, compiled, with the learning laws of Theorems 4.1 and 4.2.

The five layers (Section 4.2, eqs. (4.3)-(4.5))
-----------------------------------------------
Input layer L1. Each raw input is scaled, ``s_j = (x_j - lo_j) / (hi_j - lo_j)``, clipped
to ``[0, 1]`` (a quantised grid has nothing outside it), and quantised into ``m``
elements (``resolution``)::

    e_j = min(floor(m s_j), m - 1)                       e_j in {0, ..., m - 1}

Blocks and shifting. ``p`` consecutive elements form a block (``block``; the chapter
asks p > 2). Layer ``q = 0 .. l-1`` (``n_layers``, the "total shifting times") is the
block grid shifted by ``d_q = floor(q p / l)`` elements, so the layers' block
boundaries interleave evenly (``l <= p`` keeps every layer distinct)::

    b_qj = floor((e_j + d_q) / p)                        b_qj in {0, ..., n_blocks - 1}

with ``n_blocks = floor((m - 1 + d_{l-1}) / p) + 1`` blocks per input and layer. A
receptive field of layer ``q`` is one tuple of blocks ``(b_1, ..., b_n)``: a hypercube of
``p^n`` elements; layer ``q`` has ``n_blocks^n`` of them.

Fuzzified layer L2. Every block ``b`` of input ``j`` in layer ``q`` carries a Gaussian
(4.18), ``phi_qjb(s_j) = exp(-((s_j - c_qjb) / sigma_qjb)^2)``; initially centred on the
block, ``c = ((b + 1/2) p - d_q) / m``, with ``sigma = init_width * p / m``.

Association layer L3, the selection lambda_q. The input lies in exactly one receptive
field per layer, the one of its blocks ``b_qj``; the selection vector ``lambda_q`` of
Section 4.2 picks, per layer, that block's membership and zeroes every other, so the
firing strength of field ``k`` of layer ``q`` is::

    alpha_qk = prod_j lambda_q(phi_qj.(s_j))  = prod_j phi_{q j b_qj}(s_j)   if k is active,
                                               0                            otherwise

Exactly ``l`` fields fire: one per layer (local generalisation: an input's neighbours
within a block share its fields).

Post-association layer L4: ``varphi_q = alpha_q / sum_{j=1..l} alpha_j`` over the ``l``
active fields (as printed: the sum runs over the ``l`` associations).

Output layer L5, (4.4)-(4.5): ``y_p = sum_q w_{p, k_q} varphi_q``, ``y = W varphi`` with
``varphi`` the (sparse) vector over every field, zero-order Takagi consequents.

Sparse by construction: a step computes ``l`` fields of ``n`` memberships and touches
``l`` weights and ``l n`` centres and widths, whatever ``m``; the cost grows with ``l``,
not with the number of fields. ``tests/fcmac/test_tiled.py`` checks the result against a
dense evaluation of the same network over every field with the selection applied.

Memory: dense by default, hashing optional
------------------------------------------
``memory_size=None`` (default) stores one weight per field, ``l n_blocks^n`` per output,
layer by layer (field ``k = q n_blocks^n + sum_j b_j n_blocks^j``): no collisions, so the
network is exactly the one (4.2)-(4.5) define and the Lyapunov argument applies to it as
it stands. For the chapter's five-input subsystems that is small (m = 16, p = 8: 1 944
weights; m = 32: 25 000; m = 64: 472 392, 3.8 MB). Beyond ``MAX_DENSE`` weights a
``memory_size`` is required: the field address is then hashed (universal hashing,
``((a k + b) mod P31) mod memory_size`` with the Mersenne prime ``P31 = 2^31 - 1``, the
address first reduced mod ``P31``; integer arithmetic that never overflows, the same in
Python and in Numba) and colliding fields share a weight; ``varphi`` then sums their
shares and still sums to 1. Centres and widths (``l x n x n_blocks``) are always dense.

Learning (Theorems 4.1 and 4.2, signs derived, not printed)
-----------------------------------------------------------
The Lyapunov argument of :mod:`cranectl.fcmac._fcmac` (departure 1) holds unchanged for
this network: with ``tau = -K r - y`` the cross terms of (4.24)/(4.35) cancel only with
the **plus** sign, ``dW/dt = +K_w r varphi^T``. On the active fields only (every other
entry of ``varphi`` and of the premise gradients is zero)::

    w_{p,k_q}  += dt k_w r_p varphi_q                                   (4.19), (4.32)
    c_qjb      += dt k_c h^2 sum_p r_p dy_p/dc_qjb,      b = b_qj        (4.32)
    sigma_qjb  += dt k_b h^2 sum_p r_p dy_p/dsigma_qjb,  floored at sigma_min h
    dy_p/dc_qjb     = 2 varphi_q (w_{p,k_q} - y_p) (s_j - c_qjb)   / sigma_qjb^2
    dy_p/dsigma_qjb = 2 varphi_q (w_{p,k_q} - y_p) (s_j - c_qjb)^2 / sigma_qjb^3

(the chapter's ``z_i / b_p`` is ``varphi_q``), all gradients at the parameters before the
step (explicit Euler at the sample time). ``h = p / m`` is the block width: the premise
gains act in units of the block, so the same ``k_c``, ``k_b`` move centres and widths by
the same fraction of their block at any resolution (in (4.33) this is ``K_c = k_c h^2``,
``K_b = k_b h^2``, still positive constants). ``law="weights"`` is Theorem 4.1: the
premises stay where they were put.

Departures, and why
-------------------
1. Signs: plus, derived (above).
2. Shifts ``d_q = floor(q p / l)`` elements: Section 4.2 says the layers come "by
   shifting an element", without the amount; even shifts over one block are Albus's.
3. Clipping to ``[0, 1]`` before the Gaussians too, so the output is constant outside
   ``[lo, hi]`` and the gradients are those of the clipped input.
4. The output jumps where an input crosses a block boundary of a layer (that layer's
   active weight changes); it is piecewise smooth, like every CMAC with truncated bases.
5. Normalisation through logs (max-subtracted), as the dense FCMAC's departure 5.
6. The dense network's robust modifications (sigma-modification, dead zone,
   projection) are not offered here.

One implementation: the kernels below are plain functions on flat arrays, compiled with
Numba (``cranectl._compile.njit``, cached) when it is on and run as they are when it is
off; :class:`TiledFCMAC` owns the arrays and calls them, and a compiled loop can call
the same kernels (``KERNELS``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._compile import njit
from ._fcmac import (
    LAWS,
    _check_choice,
    _check_dt,
    _check_int,
    _check_nonneg,
    _check_positive,
    _normalise_range,
)

__all__ = ["KERNELS", "MAX_DENSE", "TiledConfig", "TiledFCMAC", "TiledParams"]

#: Largest weight table per output stored densely; beyond it set ``memory_size``.
MAX_DENSE = 2_000_000

_P31 = 2147483647  # 2^31 - 1
_HA = 1103515245  # hash multiplier (< P31)
_HB = 12345


# ---------------------------------------------------------------------------- kernels


def _select(s, m, p, shifts, nb, layer, memsize, blk, idx):
    """Quantise, clip and select: blocks ``blk[q, j]`` and weight indices ``idx[q]`` of the
    active field of every layer; ``s`` is clipped to [0, 1] in place. The element
    ``e_j`` is computed once per input; with ``0 <= d_q < p``,
    ``(e + d_q) // p = e // p + (e mod p + d_q >= p)``, so the layers need no division."""
    l, n = blk.shape
    for j in range(n):
        v = s[j]
        if not v >= 0.0:  # also NaN, caught by the caller's finiteness check
            v = 0.0
        elif v > 1.0:
            v = 1.0
        s[j] = v
        e = int(math.floor(m * v))
        if e > m - 1:
            e = m - 1
        b0 = e // p
        rem = e - b0 * p
        for q in range(l):
            blk[q, j] = b0 + 1 if rem + shifts[q] >= p else b0
    for q in range(l):
        a = 0
        for jj in range(n):
            a = a * nb + blk[q, n - 1 - jj]
        a += q * layer
        if memsize > 0:
            a = ((_HA * (a % _P31) + _HB) % _P31) % memsize
        idx[q] = a


def _forward(W, C, S, s, m, p, shifts, nb, layer, memsize, blk, idx, phi, y, du):
    """Layers L1-L5 at scaled input ``s`` (clipped in place): fills ``blk``, ``idx``, the
    normalised firing ``phi`` of the ``l`` active fields, ``y = W varphi``, and
    ``du[0, q, j] = (s_j - c) / sigma``, ``du[1, q, j] = 1 / sigma`` of the active blocks
    (the learning step's factors). Returns False if the firing is not finite
    (non-finite parameters)."""
    _select(s, m, p, shifts, nb, layer, memsize, blk, idx)
    l, n = blk.shape
    mx = -math.inf
    for q in range(l):
        acc = 0.0
        for j in range(n):
            b = blk[q, j]
            inv = 1.0 / S[q, j, b]
            d = (s[j] - C[q, j, b]) * inv
            du[0, q, j] = d
            du[1, q, j] = inv
            acc += d * d
        phi[q] = -acc  # log alpha_q
        if phi[q] > mx:
            mx = phi[q]
    if not math.isfinite(mx):
        return False
    tot = 0.0
    for q in range(l):
        phi[q] = math.exp(phi[q] - mx)
        tot += phi[q]
    inv = 1.0 / tot
    for q in range(l):
        phi[q] *= inv
    for o in range(W.shape[0]):
        acc = 0.0
        for q in range(l):
            acc += W[o, idx[q]] * phi[q]
        y[o] = acc
    return True


def _learn(W, C, S, s, r, dt, blk, idx, phi, y, du, k_w, k_c, k_b, sigma_min, full):
    """One Euler step of the law, in place, on the active fields (``blk``, ``idx``,
    ``phi``, ``y``, ``du`` from :func:`_forward` at the current parameters). ``k_c``,
    ``k_b`` and ``sigma_min`` here are already multiplied by the block width (squared for
    the gains). Premise gradients use the weights before the step::

        t = dt rg (s - c) / sigma^2 = dt rg d / sigma,   c += k_c t,   sigma += k_b t d

    with ``rg = 2 varphi_q sum_p r_p (w_p - y_p)`` and ``d = (s - c) / sigma``."""
    l, n = blk.shape
    P = W.shape[0]
    if full:
        for q in range(l):
            rg = 0.0
            for o in range(P):
                rg += r[o] * (W[o, idx[q]] - y[o])
            rg *= 2.0 * dt * phi[q]
            for j in range(n):
                b = blk[q, j]
                d = du[0, q, j]
                t = d * du[1, q, j] * rg
                C[q, j, b] += k_c * t
                sg = S[q, j, b] + k_b * t * d
                S[q, j, b] = sg if sg > sigma_min else sigma_min
    for q in range(l):
        k = idx[q]
        g = dt * k_w * phi[q]
        for o in range(P):
            W[o, k] += g * r[o]


def _step(W, C, S, s, r, dt, m, p, shifts, nb, layer, memsize, blk, idx, phi, y, du,
          k_w, k_c, k_b, sigma_min, full):
    """Forward pass then learning step (the compiled loop's per-sample call); ``y`` is the
    output before the step."""
    ok = _forward(W, C, S, s, m, p, shifts, nb, layer, memsize, blk, idx, phi, y, du)
    if ok:
        _learn(W, C, S, s, r, dt, blk, idx, phi, y, du, k_w, k_c, k_b, sigma_min, full)
    return ok


def _sumsq(a):
    """``sum(a_i^2)`` of a 1-D array in a fixed order: four interleaved partial sums
    (element ``i`` into sum ``i mod 4``, the tail into the first), added as ``(s0 + s1) +
    (s2 + s3)``. The norms of :meth:`TiledFCMAC.norms` and of the compiled law's log are
    this one function, so they agree bit for bit."""
    n = a.size
    s0 = s1 = s2 = s3 = 0.0
    i = 0
    while i + 4 <= n:
        s0 += a[i] * a[i]
        s1 += a[i + 1] * a[i + 1]
        s2 += a[i + 2] * a[i + 2]
        s3 += a[i + 3] * a[i + 3]
        i += 4
    while i < n:
        s0 += a[i] * a[i]
        i += 1
    return (s0 + s1) + (s2 + s3)


_jit = njit(cache=True)
# inlined into their callers at Numba's IR level: a call between compiled functions
# passes every array as a struct and counts its references, which for these short
# kernels cost as much as the arithmetic
_jit_inline = njit(cache=True, inline="always")
if _jit is not None:
    _select = _jit_inline(_select)
    _forward = _jit_inline(_forward)
    _learn = _jit_inline(_learn)
    _step = _jit_inline(_step)
    sumsq = _jit(_sumsq)
else:
    sumsq = _sumsq
#: The kernels, compiled when Numba is on, plain Python otherwise (the same source).
KERNELS = {"select": _select, "forward": _forward, "learn": _learn, "step": _step}


# ---------------------------------------------------------------------------- config


@dataclass(frozen=True)
class TiledConfig:
    """Structure, scaling and gains of one tiled fuzzy CMAC.

    Attributes
    ----------
    n_inputs, n_outputs
        Input and output dimensions (the chapter's subsystems: 5 or 3 inputs, 1 output).
    lo, hi
        Raw range per input mapped onto ``[0, 1]`` (``None``: unit box; a number is
        broadcast); inputs outside are clipped (module docstring, departure 3).
    resolution
        ``m``, elements per input (default 16).
    block
        ``p``, elements per block (default 8; at least 3, as Section 4.2 asks p > 2).
    n_layers
        ``l``, shifted layers (default 8; ``2 <= l <= p``).
    memory_size
        ``None`` (default): dense table, ``l n_blocks^n`` weights per output (at most
        ``MAX_DENSE``); an integer: hash fields into that many weights per output.
    law
        ``"full"`` (default, Theorem 4.2) or ``"weights"`` (Theorem 4.1).
    k_w
        Weight gain ``K_w`` (default 10, the chapter's).
    k_c, k_b
        Centre and width gains in block units (default 0.1 each; module docstring).
    init_width
        Initial ``sigma`` as a fraction of the block width ``p/m`` (default 0.5: a
        membership of ``exp(-1)`` at the block's edges).
    sigma_min
        Width floor as a fraction of the block width (default 0.1).
    w_init
        Every weight's initial value (default 0); ``varphi`` sums to 1, so the output
        starts at exactly ``w_init`` everywhere.
    """

    n_inputs: int
    n_outputs: int = 1
    lo: tuple[float, ...] | None = None
    hi: tuple[float, ...] | None = None
    resolution: int = 16
    block: int = 8
    n_layers: int = 8
    memory_size: int | None = None
    law: str = "full"
    k_w: float = 10.0
    k_c: float = 0.1
    k_b: float = 0.1
    init_width: float = 0.5
    sigma_min: float = 0.1
    w_init: float = 0.0
    _lo: np.ndarray = field(init=False, repr=False, compare=False)
    _inv_range: np.ndarray = field(init=False, repr=False, compare=False)
    _shifts: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_int(self, "n_inputs", 1)
        _check_int(self, "n_outputs", 1)
        _normalise_range(self)
        _check_int(self, "resolution", 1)
        _check_int(self, "block", 3)
        _check_int(self, "n_layers", 2)
        if self.n_layers > self.block:
            raise ValueError(f"TiledConfig.n_layers must be <= block (p = {self.block}) so "
                             f"that every layer is shifted differently, got {self.n_layers}")
        _check_choice(self, "law", LAWS)
        _check_positive(self, "k_w")
        _check_nonneg(self, "k_c")
        _check_nonneg(self, "k_b")
        _check_positive(self, "init_width")
        _check_positive(self, "sigma_min")
        if not (isinstance(self.w_init, (int, float)) and not isinstance(self.w_init, bool)
                and math.isfinite(self.w_init)):
            raise ValueError(f"TiledConfig.w_init must be a finite number, got {self.w_init!r}")
        if self.memory_size is not None:
            _check_int(self, "memory_size", 1)
        elif self.n_fields > MAX_DENSE:
            raise ValueError(
                f"TiledConfig.memory_size=None needs n_layers*n_blocks**n_inputs = "
                f"{self.n_fields} weights (> {MAX_DENSE}); set memory_size to hash")
        if self.n_fields >= 2**62:
            raise ValueError(f"TiledConfig: {self.n_fields} fields overflow the addresses; "
                             f"use fewer inputs or a coarser resolution")
        sh = (np.arange(self.n_layers) * self.block // self.n_layers).astype(np.int64)
        sh.setflags(write=False)
        object.__setattr__(self, "_shifts", sh)

    @property
    def n_blocks(self) -> int:
        """Blocks per input and layer."""
        d_max = (self.n_layers - 1) * self.block // self.n_layers
        return (self.resolution - 1 + d_max) // self.block + 1

    @property
    def layer_size(self) -> int:
        """Receptive fields per layer, ``n_blocks^n``."""
        return self.n_blocks**self.n_inputs

    @property
    def n_fields(self) -> int:
        """Receptive fields in all layers, ``l n_blocks^n``."""
        return self.n_layers * self.layer_size

    @property
    def n_weights(self) -> int:
        """Weights per output: every field, or ``memory_size`` when hashing."""
        return self.n_fields if self.memory_size is None else self.memory_size

    @property
    def block_width(self) -> float:
        """``h = p / m`` in scaled units."""
        return self.block / self.resolution


@dataclass(frozen=True, eq=False)
class TiledParams:
    """``W`` (``n_outputs x n_weights``), centres ``c`` and widths ``sigma``
    (``n_layers x n_inputs x n_blocks``, scaled units)."""

    W: np.ndarray
    c: np.ndarray
    sigma: np.ndarray

    def copy(self) -> TiledParams:
        return TiledParams(self.W.copy(), self.c.copy(), self.sigma.copy())


def init_params(config: TiledConfig) -> TiledParams:
    """``W = w_init``; every block's Gaussian centred on its block, width ``init_width h``."""
    l, n, nb = config.n_layers, config.n_inputs, config.n_blocks
    p, m = config.block, config.resolution
    b = np.arange(nb, dtype=float)
    c = ((b[None, :] + 0.5) * p - config._shifts[:, None]) / m  # (l, nb)
    c = np.repeat(c[:, None, :], n, axis=1).copy()
    sigma = np.full((l, n, nb), config.init_width * config.block_width)
    return TiledParams(np.full((config.n_outputs, config.n_weights), float(config.w_init)), c,
                       sigma)


# ---------------------------------------------------------------------------- object


class TiledFCMAC:
    """The tiled fuzzy CMAC with the interface of :class:`cranectl.fcmac.FCMAC`:
    ``y = net(x)``, ``net.learn(x, r, dt)``, ``reset()``, ``norms()``, ``params``,
    ``last_phi``; and ``state_dict()`` / ``load_state_dict()``.

    A thin owner of flat arrays: every method calls the kernels of this module. The
    initial parameters are deterministic (the grid), so ``seed`` is accepted for the
    interface and changes nothing. ``learn`` reuses the forward pass of the preceding
    call when the input is bitwise the same and nothing was learned since.
    """

    def __init__(self, config: TiledConfig, seed: int = 0):
        if not isinstance(config, TiledConfig):
            raise TypeError(f"config must be a TiledConfig, got {type(config).__name__}")
        self.config = config
        self.seed = seed
        l, n = config.n_layers, config.n_inputs
        self._blk = np.zeros((l, n), dtype=np.int64)
        self._idx = np.zeros(l, dtype=np.int64)
        self._phi = np.zeros(l)
        self._y = np.zeros(config.n_outputs)
        self._s = np.zeros(n)
        self._du = np.zeros((2, l, n))
        h = config.block_width
        self._gains = (float(config.k_w), float(config.k_c * h * h), float(config.k_b * h * h),
                       float(config.sigma_min * h), config.law == "full")
        self._geom = (config.resolution, config.block, config._shifts, config.n_blocks,
                      config.layer_size, config.memory_size or 0)
        self.reset()

    # -- evaluation

    def _scale(self, x_raw) -> np.ndarray:
        cfg = self.config
        x = np.asarray(x_raw, dtype=float)
        if x.shape != (cfg.n_inputs,):
            raise ValueError(f"x_raw must have shape ({cfg.n_inputs},), got {x.shape}")
        s = (x - cfg._lo) * cfg._inv_range
        if not math.isfinite(float(s.sum())):
            raise ValueError(f"tiled FCMAC input must be finite, got {x_raw!r}")
        return s

    def _eval(self, s) -> None:
        key = s.tobytes()
        if key == self._key:
            return
        self._s[:] = s
        if not _forward(self.W, self.c, self.sigma, self._s, *self._geom, self._blk,
                        self._idx, self._phi, self._y, self._du):
            raise ValueError("tiled FCMAC firing is not finite (non-finite parameters)")
        self._key = key

    def __call__(self, x_raw) -> np.ndarray:
        """Output ``y`` (``(n_outputs,)``) at raw input ``x_raw``."""
        self._eval(self._scale(x_raw))
        return self._y.copy()

    def learn(self, x_raw, r, dt: float, *, _sign: float = 1.0) -> None:
        """One step of the law at raw input ``x_raw`` with error ``r`` (``(n_outputs,)``)
        and step ``dt``. ``_sign`` is private, for the test that shows the flipped sign
        breaks the Lyapunov identity."""
        cfg = self.config
        _check_dt(dt)
        r = np.asarray(r, dtype=float).reshape(-1)
        if r.shape != (cfg.n_outputs,):
            raise ValueError(f"r must have shape ({cfg.n_outputs},), got {r.shape}")
        if not math.isfinite(float(r.sum())):
            raise ValueError(f"learn needs a finite r, got {r!r}")
        self._eval(self._scale(x_raw))
        k_w, k_c, k_b, s_min, full = self._gains
        _learn(self.W, self.c, self.sigma, self._s, r, float(dt) * _sign, self._blk, self._idx,
               self._phi, self._y, self._du, k_w, k_c, k_b, s_min, full)
        self._last_phi = self._phi.copy()
        self._last_idx = self._idx.copy()
        self._key = None

    def reset(self) -> None:
        """Back to the initial parameters (``W = 0``, Gaussians on the grid)."""
        p = init_params(self.config)
        self.W, self.c, self.sigma = p.W, p.c, p.sigma
        self._key = None
        self._last_phi = np.zeros(0)
        self._last_idx = np.zeros(0, dtype=np.int64)

    # -- inspection

    @property
    def active(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(blocks (l, n), weight indices (l,), varphi (l,))`` of the latest evaluation."""
        return self._blk.copy(), self._idx.copy(), self._phi.copy()

    @property
    def last_phi(self) -> np.ndarray:
        """Dense ``varphi`` (``(n_weights,)``) of the latest evaluation (zero but for the
        active fields; hashed collisions sum)."""
        out = np.zeros(self.config.n_weights)
        if self._key is not None:
            np.add.at(out, self._idx, self._phi)
        elif self._last_idx.size:
            np.add.at(out, self._last_idx, self._last_phi)
        return out

    @property
    def params(self) -> TiledParams:
        """The live arrays ``W``, ``c``, ``sigma`` (learning changes them in place)."""
        return TiledParams(self.W, self.c, self.sigma)

    @params.setter
    def params(self, value: TiledParams) -> None:
        if not isinstance(value, TiledParams):
            raise TypeError(f"params must be a TiledParams, got {type(value).__name__}")
        self.load_state_dict({"W": value.W, "c": value.c, "sigma": value.sigma})

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"W": self.W.copy(), "c": self.c.copy(), "sigma": self.sigma.copy()}

    def load_state_dict(self, d) -> None:
        ref = {"W": self.W, "c": self.c, "sigma": self.sigma}
        for k, a in ref.items():
            if k not in d:
                raise ValueError(f"tiled FCMAC state: missing key {k!r}")
            v = np.asarray(d[k], dtype=float)
            if v.shape != a.shape or not np.all(np.isfinite(v)):
                raise ValueError(f"tiled FCMAC state: {k!r} must be finite of shape {a.shape}, "
                                 f"got {v.shape}")
            if k == "sigma" and not np.all(v > 0):
                raise ValueError("tiled FCMAC state: 'sigma' must be > 0")
        extra = set(d) - set(ref)
        if extra:
            raise ValueError(f"tiled FCMAC state: unknown key {min(extra)!r}")
        self.W, self.c, self.sigma = (np.array(d[k], dtype=float) for k in ("W", "c", "sigma"))
        self._key = None

    def gradients(self, x_raw) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Derivatives of each output at ``x_raw``: ``dy/dW`` (``(P, n_weights)``),
        ``dy/dc`` and ``dy/dsigma`` (``(P, l, n, n_blocks)``), dense, zero off the active
        fields (formulas in the module docstring)."""
        self._eval(self._scale(x_raw))
        cfg = self.config
        P = cfg.n_outputs
        dW = np.zeros((P, cfg.n_weights))
        dc = np.zeros((P,) + self.c.shape)
        ds = np.zeros((P,) + self.c.shape)
        for q in range(cfg.n_layers):
            k = self._idx[q]
            dW[:, k] += self._phi[q]
            g = 2.0 * self._phi[q] * (self.W[:, k] - self._y)
            for j in range(cfg.n_inputs):
                b = self._blk[q, j]
                u, sg = self._s[j] - self.c[q, j, b], self.sigma[q, j, b]
                dc[:, q, j, b] = g * u / sg**2
                ds[:, q, j, b] = g * u * u / sg**3
        return dW, dc, ds

    def norms(self) -> dict[str, float]:
        """Frobenius norms of ``W``, ``c`` and ``sigma``, summed by the compiled
        :func:`_sumsq` (the compiled controller's log computes them with it too; not
        BLAS: a threaded BLAS dot on a large table costs milliseconds on a busy
        machine). Without Numba, by ``einsum``."""
        if _jit is None:
            return {k: math.sqrt(float(np.einsum("i,i->", a.ravel(), a.ravel()))) for k, a in
                    (("W", self.W), ("c", self.c), ("sigma", self.sigma))}
        return {k: math.sqrt(sumsq(np.ascontiguousarray(a).ravel())) for k, a in
                (("W", self.W), ("c", self.c), ("sigma", self.sigma))}

    @property
    def nbytes(self) -> int:
        """Memory of the learned parameters [bytes]."""
        return int(self.W.nbytes + self.c.nbytes + self.sigma.nbytes)

    def __repr__(self) -> str:
        c = self.config
        return (f"TiledFCMAC(n_inputs={c.n_inputs}, n_outputs={c.n_outputs}, "
                f"resolution={c.resolution}, block={c.block}, n_layers={c.n_layers}, "
                f"memory_size={c.memory_size}, law={c.law!r})")
