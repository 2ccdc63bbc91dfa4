"""The fuzzy CMAC of Chapter 4: Gaussian receptive fields, product firing, normalisation,
Takagi output, and the Lyapunov learning laws of Theorems 4.1 and 4.2.

Network (Sections 4.2 and 4.5)
------------------------------
For a scaled input ``s`` in R^n, ``L = n_rules`` rules and ``P = n_outputs`` outputs::

    mu_ij = exp(-((s_j - c_ij) / sigma_ij)^2)          (4.18)  fuzzified layer L2
    z_i   = prod_j mu_ij                                        association layer L3
    phi_i = z_i / sum_k z_k                                     post-association layer L4
    y     = W phi,   y_p = sum_i w_pi phi_i            (4.4), (4.5)  output layer L5

``W`` is ``P x L``, ``c`` and ``sigma`` are ``L x n``. This is the form the chapter actually
uses in Section 4.5 (20 Gaussian rules, each over all the inputs of its subsystem). The
quantised/shifted-block association of Section 4.2 (selection vectors lambda_q, ``l``
shifts) is the crisp special case implemented in :mod:`cranectl.fcmac._albus`. The Takagi
consequent of (4.3) is zero-order here, a constant ``w_pi`` per rule, exactly as (4.4)
and (4.5) write it.

Departures from the printed text, and why
-----------------------------------------
1. **Learning-law sign** (4.19) vs (4.32). (4.19) prints ``dW/dt = +K_w Phi r^T`` under
   ``W~ = W0 - W_hat``; (4.32) prints ``dW/dt = -K_w Z r^T`` under ``W~ = W_hat - W*``;
   and the proof's closed loop (4.23) ``M r' = -K r - W~ Phi - C r + eta`` only holds
   with ``W~ = W_hat - W0``. They cannot all be right. Derivation: with the controller
   (4.14) ``tau = -K r - y_hat`` and ``f = W0 Phi + eta`` (4.16),
   ``M r' = -K r - C r - W~ Phi + eta`` with ``W~ = W_hat - W0``. Then for
   ``V = r'M r + tr(W~' K_w^-1 W~)`` (4.22), using (4.2),
   ``V' = -2 r'K r + 2 r'eta - 2 r'W~ Phi + 2 tr(W~' K_w^-1 W_hat')``, and the cross term
   ``-2 r'W~ Phi = -2 tr(W~' r Phi')`` cancels only if ``W_hat' = +K_w r Phi'``. The same
   argument with the linearisation (4.29)-(4.31) of ``y_hat`` in ``c`` and ``sigma`` and
   the terms ``tr(C~' K_c^-1 C~)``, ``tr(B~' K_b^-1 B~)`` of (4.33) gives
   ``c' = +k_c sum_p r_p dy_p/dc`` and ``sigma' = +k_b sum_p r_p dy_p/dsigma``. So every
   law here has the **plus** sign; (4.32) as printed would make ``V`` grow. In a
   supervised setting with ``r = target - y`` the same update is gradient descent on
   ``|target - y|^2 / 2``. ``tests/fcmac`` checks the per-step identity and that the
   flipped sign fails it.
2. **Shape.** (4.19) writes ``K_w Phi r^T`` (``L x P``) for a ``P x L`` matrix ``W``; the
   update here is ``K_w r phi^T`` (``P x L``), its transpose.
3. **Premises shared by outputs.** The chapter has one premise set ``c^p, sigma^p`` per
   subsystem ``p``. Here one network's ``P`` outputs share ``c`` and ``sigma`` and the
   premise laws sum ``r_p dy_p/d(.)`` over ``p`` (what the Lyapunov argument gives for
   shared parameters). For the chapter's structure, use one network per subsystem with
   ``n_outputs = 1``; then ``r`` is that axis's component of the filtered error.
4. **Discrete time.** The theorems are continuous-time; :func:`update` is the explicit
   Euler step at the control period ``dt``. For the weights law the Lyapunov weight term
   then changes by exactly ``2 dt r'W~ phi + dt^2 k_w |r|^2 |phi|^2``: the cross term is
   cancelled to first order and the Euler step adds a positive ``O(dt^2)`` remainder.
5. **Normalisation via logs.** ``phi`` is computed as a max-subtracted softmax of
   ``log z_i = -sum_j ((s_j - c_ij)/sigma_ij)^2``. It equals ``z_i / sum_k z_k`` wherever
   that is defined, and stays defined when every ``z_i`` underflows to 0 (the printed
   form then gives 0/0).
6. **Width floor.** The chapter puts no constraint on ``sigma``; under (4.32) a width can
   reach 0 (where (4.18) is singular) or change sign (invisible in (4.18), but it flips
   the sign of ``dy/dsigma``). After every update widths are floored at
   ``sigma_min > 0``.
7. **Input guard.** If the squared distances overflow to ``inf`` for every rule (scaled
   inputs beyond about ``1e150``, or ``+/-inf``), the softmax would compute
   ``inf - inf``; the input is then clipped to ``[-S_CLIP, S_CLIP]`` (``1e6`` input
   ranges), where ``phi`` is already the one-hot limit of the widest rule in that
   direction. For any physical input this never triggers. NaN inputs raise ValueError.
8. **Robust modifications** (off by default; not in the chapter): sigma-modification,
   dead zone, projection. They bound the weights when ``eta`` (4.16) is not small.

What the theorems cover
-----------------------
Theorems 4.1 and 4.2 bound ``r`` through ``V = r'M r + tr(W~' K_w^-1 W~) (+ ...)`` with
the closed loop ``M r' = -K r - C r - W~ Phi + eta`` on *all five* coordinates, and
their conditions (4.20), ``K > Lambda_g^-1 / 2`` (and the like), need ``K > 0`` on every
coordinate, so that ``-2 r'K r`` dominates ``2 r'eta``. The crane is underactuated: the
swing angles alpha, beta have no actuator, so ``K`` is zero on them (the chapter's own
``K_d1 = diag[80, 80, 0, 0, 10]``), ``-2 r'K r`` gives nothing on the angle entries of
``r`` (their rates), and ``eta`` there is the unactuated swing dynamics, which is not
small. The theorems therefore do not strictly cover the crane: they do not prove that
the swing, or the position loop coupled to it, stays bounded. ``V`` along a run is a
*diagnostic* (``cranectl.experiments.analysis.lyapunov``: how it moves when ``r`` is
large), not a certificate.

Parameter scales: centres and widths live in the scaled input space ``[0, 1]^n``
(``s = (x - lo) / (hi - lo)``); ``W`` is in the output's units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "FCMAC",
    "S_CLIP",
    "FCMACConfig",
    "FCMACParams",
    "forward",
    "gradients",
    "init_params",
    "scale",
    "update",
]

#: Overflow guard of :func:`forward`: scaled inputs are clipped to +/- this when every
#: squared distance overflowed (departure 7).
S_CLIP = 1.0e6

LAWS = ("weights", "full")
ROBUST = ("none", "sigma", "deadzone", "projection")
INITS = ("uniform", "fixed_width")


# ---------------------------------------------------------------------------- checks


def _is_real(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _check_int(obj, name, minimum):
    v = getattr(obj, name)
    if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= minimum):
        raise ValueError(
            f"{type(obj).__name__}.{name} must be an integer >= {minimum}, got {v!r}"
        )


def _check_positive(obj, name):
    v = getattr(obj, name)
    if not (_is_real(v) and math.isfinite(v) and v > 0):
        raise ValueError(f"{type(obj).__name__}.{name} must be a finite positive number, got {v!r}")


def _check_nonneg(obj, name):
    v = getattr(obj, name)
    if not (_is_real(v) and math.isfinite(v) and v >= 0):
        raise ValueError(f"{type(obj).__name__}.{name} must be a finite number >= 0, got {v!r}")


def _check_choice(obj, name, choices):
    v = getattr(obj, name)
    if v not in choices:
        raise ValueError(f"{type(obj).__name__}.{name} must be one of {choices}, got {v!r}")


def _normalise_range(obj):
    """Validate and freeze ``lo``/``hi`` as float tuples; cache the scaling arrays.

    ``None`` means the unit box; a single number is broadcast to every input.
    """
    cls = type(obj).__name__
    n = obj.n_inputs
    out = {}
    for name, default in (("lo", 0.0), ("hi", 1.0)):
        v = getattr(obj, name)
        if v is None:
            v = (default,) * n
        elif _is_real(v):
            v = (v,) * n
        try:
            t = tuple(float(a) for a in v)
        except (TypeError, ValueError):
            raise ValueError(
                f"{cls}.{name} must be a sequence of {n} finite numbers, got {v!r}"
            ) from None
        if len(t) != n or not all(math.isfinite(a) for a in t):
            raise ValueError(f"{cls}.{name} must be a sequence of {n} finite numbers, got {v!r}")
        out[name] = t
    for j, (a, b) in enumerate(zip(out["lo"], out["hi"])):
        if not a < b:
            raise ValueError(f"{cls}.lo[{j}] must be < hi[{j}], got lo={a!r}, hi={b!r}")
    object.__setattr__(obj, "lo", out["lo"])
    object.__setattr__(obj, "hi", out["hi"])
    lo = np.array(out["lo"])
    inv = 1.0 / (np.array(out["hi"]) - lo)
    for a in (lo, inv):
        a.setflags(write=False)
    object.__setattr__(obj, "_lo", lo)
    object.__setattr__(obj, "_inv_range", inv)


def _writable(a: np.ndarray) -> np.ndarray:
    """``a``, or a copy of it when it is read-only (a bound network's parameters, a
    caller's read-only error): what the kernels are given (see :func:`_readonly`)."""
    return a if a.flags.writeable else a.copy()


def _readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (what :attr:`FCMAC.last_phi` and the like hand out),
    with ``a`` itself left writable for the kernels: a compiled kernel given a read-only
    array is another specialization, compiled again."""
    v = a.view()
    v.flags.writeable = False
    return v


def _check_dt(dt):
    if not (_is_real(dt) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite positive number, got {dt!r}")


# ---------------------------------------------------------------------------- config


@dataclass(frozen=True)
class FCMACConfig:
    """Structure, input scaling and learning gains of one fuzzy CMAC.

    Attributes
    ----------
    n_inputs, n_outputs, n_rules
        ``n``, ``P`` and ``L``. The chapter: 20 rules; 5 inputs for the X and Y
        subsystems, 3 for R (4.12); one output each.
    lo, hi
        Per-input raw range mapped onto ``[0, 1]``: ``s = (x - lo) / (hi - lo)``. ``None``
        is the unit box; a number is broadcast. Inputs outside the range are not clipped
        (the Gaussians extend smoothly); see ``S_CLIP`` for the overflow guard.
    law
        ``"weights"``: Theorem 4.1, only ``W`` learns (4.19). ``"full"`` (default):
        Theorem 4.2, ``W``, ``c`` and ``sigma`` learn (4.32). Signs as derived in the module
        docstring (all plus).
    k_w
        ``K_w`` of (4.19)/(4.32), a scalar (``K_w = k_w I``). Default 10, the chapter's.
    k_c, k_b
        Centre and width gains of (4.32); the chapter gives no values. Default 0.1 each
        (``k_w / 100``). The premise gradients carry ``(w_pi - y_p)`` and ``1/sigma^2``,
        ``1/sigma^3``, so the premises' share of the output's adaptation rate,
        ``k_c |dy/dc|^2 + k_b |dy/dsigma|^2`` against ``k_w |phi|^2``, grows as the square
        of the spread of the weights. With the defaults, at the chapter's random init and
        weights of standard deviation 1 (output units), the median ratio is about 0.2 for
        3 inputs and 0.35 for 5: the weights do most of the learning and the premises
        refine it. The ratio reaches 1 at weight spreads of about 2 units; for outputs
        spread over tens of newtons scale ``k_c``, ``k_b`` down by the square of the
        spread, and for O(1) supervised targets they can go up (the tests use 1).
    sigma_min
        Width floor in scaled units (default 0.05, a twentieth of an input range):
        widths never collapse or change sign, and ``1/sigma^3`` stays bounded.
    robust
        ``"none"`` (default), ``"sigma"`` (sigma-modification ``dW = dt K_w (r phi' -
        sigma_mod W)``), ``"deadzone"`` (no update of any parameter while ``|r| <
        deadzone``), ``"projection"`` (``W`` rescaled back onto ``|W|_F <= w_max``).
        Sigma-modification and projection act on ``W`` only; under law ``"full"`` the
        widths are held up by ``sigma_min`` but the centres have no such guard.
    sigma_mod, deadzone, w_max
        Parameters of the robust modes (defaults 0.01, 0.01, 100); used only by their
        own mode. ``w_max`` is in output units.
    init, init_width
        ``"uniform"`` (default, the chapter's): centres and widths drawn uniformly in
        (0, 1), widths then floored at ``sigma_min``. ``"fixed_width"``: centres uniform,
        every width ``init_width`` (default 0.3).
    w_init
        Initial value of every weight (output units; default 0, the chapter's). Since
        ``phi`` sums to 1, the network's output starts at exactly ``w_init`` everywhere:
        prior knowledge such as the payload's weight on the line axis.
    """

    n_inputs: int
    n_outputs: int = 1
    n_rules: int = 20
    lo: tuple[float, ...] | None = None
    hi: tuple[float, ...] | None = None
    law: str = "full"
    k_w: float = 10.0
    k_c: float = 0.1
    k_b: float = 0.1
    sigma_min: float = 0.05
    robust: str = "none"
    sigma_mod: float = 0.01
    deadzone: float = 0.01
    w_max: float = 100.0
    init: str = "uniform"
    init_width: float = 0.3
    w_init: float = 0.0
    _lo: np.ndarray = field(init=False, repr=False, compare=False)
    _inv_range: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_int(self, "n_inputs", 1)
        _check_int(self, "n_outputs", 1)
        _check_int(self, "n_rules", 1)
        _normalise_range(self)
        _check_choice(self, "law", LAWS)
        _check_positive(self, "k_w")
        _check_nonneg(self, "k_c")
        _check_nonneg(self, "k_b")
        _check_positive(self, "sigma_min")
        _check_choice(self, "robust", ROBUST)
        _check_positive(self, "sigma_mod")
        _check_positive(self, "deadzone")
        _check_positive(self, "w_max")
        _check_choice(self, "init", INITS)
        _check_positive(self, "init_width")
        if not (_is_real(self.w_init) and math.isfinite(self.w_init)):
            raise ValueError(f"FCMACConfig.w_init must be a finite number, got {self.w_init!r}")


# ---------------------------------------------------------------------------- params


@dataclass(frozen=True, eq=False)
class FCMACParams:
    """The adjustable parameters: ``W`` (P x L), centres ``c`` (L x n), widths ``sigma`` (L x n).

    Treated as immutable: :func:`update` returns a new instance with new arrays.
    """

    W: np.ndarray
    c: np.ndarray
    sigma: np.ndarray

    def copy(self) -> FCMACParams:
        return FCMACParams(self.W.copy(), self.c.copy(), self.sigma.copy())

    def check(self, config: FCMACConfig) -> None:
        """Raise ValueError unless the shapes fit ``config`` and every value is finite."""
        P, L, n = config.n_outputs, config.n_rules, config.n_inputs
        for name, shape in (("W", (P, L)), ("c", (L, n)), ("sigma", (L, n))):
            a = getattr(self, name)
            if not isinstance(a, np.ndarray) or a.shape != shape:
                got = getattr(a, "shape", type(a).__name__)
                raise ValueError(f"FCMACParams.{name} must have shape {shape}, got {got}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"FCMACParams.{name} must be finite")
        if not np.all(self.sigma > 0):
            raise ValueError(f"FCMACParams.sigma must be > 0, got min {self.sigma.min()!r}")


def init_params(config: FCMACConfig, seed: int = 0) -> FCMACParams:
    """Seeded deterministic initialisation (Section 4.5: centres and widths in (0, 1)).

    ``c ~ U(0, 1)``, then ``sigma ~ U(0, 1)`` floored at ``sigma_min`` (``init="uniform"``)
    or ``sigma = init_width`` (``init="fixed_width"``); ``W = w_init`` (default 0). Draw order is fixed
    (``numpy.random.default_rng(seed)``: centres, then widths), so a seed gives the same
    network on every platform numpy's PCG64 supports.
    """
    rng = np.random.default_rng(seed)
    L, n = config.n_rules, config.n_inputs
    c = rng.uniform(0.0, 1.0, size=(L, n))
    if config.init == "uniform":
        sigma = np.maximum(rng.uniform(0.0, 1.0, size=(L, n)), config.sigma_min)
    else:
        sigma = np.full((L, n), max(config.init_width, config.sigma_min))
    W = np.full((config.n_outputs, L), float(config.w_init))
    return FCMACParams(W, c, sigma)


# ---------------------------------------------------------------------------- network


def scale(config: FCMACConfig, x) -> np.ndarray:
    """Raw input(s) ``x`` (``(..., n)``) to scaled ``s = (x - lo) / (hi - lo)``."""
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != config._lo.shape:
        raise ValueError(f"input must have shape (..., {config.n_inputs}), got {x.shape}")
    return (x - config._lo) * config._inv_range


def _layers(params: FCMACParams, s: np.ndarray):
    """Forward pass keeping the intermediates ``(y, phi, u, inv)``, ``inv = 1/sigma``.

    One sample ``s`` ``(n,)`` or a batch ``(..., n)``. The clip of departure 7 is applied
    only when some squared distance overflowed (a cheap check), so the common path
    pays nothing for it.
    """
    inv = 1.0 / params.sigma
    if s.ndim == 1:
        u = s - params.c  # (L, n)
        d = u * inv
        logz = -np.einsum("ij,ij->i", d, d)  # log z_i = -sum_j d_ij^2   (4.18)
        m = logz.max()
        if not math.isfinite(m):
            if math.isnan(m):
                raise ValueError(f"FCMAC input must be finite, got s={s!r}")
            return _layers(params, np.clip(s, -S_CLIP, S_CLIP))
        z = np.exp(logz - m)
        phi = z * (1.0 / z.sum())  # softmax == z / sum z, without 0/0
        return params.W @ phi, phi, u, inv  # (4.5)
    u = s[..., None, :] - params.c  # (..., L, n)
    d = u * inv
    logz = -np.einsum("...ij,...ij->...i", d, d)
    m = logz.max(axis=-1, keepdims=True)
    if not np.isfinite(m).all():
        if np.isnan(m).any():
            raise ValueError("FCMAC input must be finite (got NaN in a batch)")
        return _layers(params, np.clip(s, -S_CLIP, S_CLIP))
    z = np.exp(logz - m)
    phi = z / z.sum(axis=-1, keepdims=True)
    return phi @ params.W.T, phi, u, inv


def forward(params: FCMACParams, s) -> tuple[np.ndarray, np.ndarray]:
    """Output and normalised firing strengths at scaled input ``s``.

    ``s`` of shape ``(n,)`` gives ``y`` ``(P,)`` and ``phi`` ``(L,)``; a batch ``(N, n)``
    gives ``(N, P)`` and ``(N, L)``. Eqs. (4.18), (4.4), (4.5); normalisation through
    logs (module docstring, departure 5).
    """
    y, phi, _, _ = _layers(params, np.asarray(s, dtype=float))
    return y, phi


def gradients(params: FCMACParams, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic derivatives of each output at one scaled input ``s`` (under eq. 4.29).

    Returns ``(dy_dW, dy_dc, dy_dsigma)`` with shapes ``(P, L)``, ``(P, L, n)``,
    ``(P, L, n)``::

        dy_p/dw_pi      = phi_i                (dy_p/dw_qi = 0 for q != p, not stored)
        dy_p/dc_ij      = 2 phi_i (w_pi - y_p) (s_j - c_ij)   / sigma_ij^2
        dy_p/dsigma_ij  = 2 phi_i (w_pi - y_p) (s_j - c_ij)^2 / sigma_ij^3

    (the chapter's ``z_i / b_p`` is ``phi_i``).
    """
    s = np.asarray(s, dtype=float)
    if s.ndim != 1:
        raise ValueError(f"gradients takes one input of shape (n,), got {s.shape}")
    y, phi, u, inv = _layers(params, s)
    g = 2.0 * phi * (params.W - y[:, None])  # (P, L)
    uinv2 = u * inv * inv
    dy_dW = np.broadcast_to(phi, params.W.shape).copy()
    dy_dc = g[:, :, None] * uinv2
    dy_dsigma = g[:, :, None] * (uinv2 * u * inv)
    return dy_dW, dy_dc, dy_dsigma


def _update(config: FCMACConfig, params: FCMACParams, s, r, dt, sign, layers=None):
    """:func:`update` without checks, also returning ``(y, phi)`` before the step.

    ``layers`` may carry the ``_layers(params, s)`` result already computed for this
    very ``params`` and ``s`` (the :class:`FCMAC` object's forward cache).
    """
    y, phi, u, inv = _layers(params, s) if layers is None else layers
    if config.robust == "deadzone" and math.sqrt(float(r @ r)) < config.deadzone:
        return params, y, phi
    a = sign * dt
    W = params.W
    W_new = W + ((a * config.k_w) * r)[:, None] * phi  # dW = dt K_w r phi^T
    if config.robust == "sigma":
        W_new -= (dt * config.k_w * config.sigma_mod) * W
    if config.law == "full":
        # All gradients at the current parameters, before any of them changes.
        rg = phi * (r @ (W - y[:, None]))  # (L,): sum_p r_p phi_i (w_pi - y_p)
        t = (u * inv * inv) * ((2.0 * a) * rg)[:, None]  # dt sum_p r_p dy_p/dc
        c_new = params.c + config.k_c * t
        sig_new = params.sigma + (t * u * inv) * config.k_b  # dt sum_p r_p dy_p/dsigma
        np.maximum(sig_new, config.sigma_min, out=sig_new)
    else:
        c_new, sig_new = params.c, params.sigma
    if config.robust == "projection":
        nw = math.sqrt(float(np.einsum("ij,ij->", W_new, W_new)))
        if nw > config.w_max:
            W_new *= config.w_max / nw
    return FCMACParams(W_new, c_new, sig_new), y, phi


def update(
    config: FCMACConfig, params: FCMACParams, s, r, dt: float, *, _sign: float = 1.0
) -> FCMACParams:
    """One explicit-Euler step of the learning law at scaled input ``s``; pure.

    ``r`` (``(P,)``) is the error signal per output: the filtered regulation error of
    the output's axis in the closed loop, or ``target - y`` in supervised use.

    law ``"weights"`` (Theorem 4.1, (4.19) with the derived sign and shape)::

        W <- W + dt K_w r phi^T

    law ``"full"`` (Theorem 4.2, (4.32) with the derived sign)::

        W     <- W     + dt K_w r phi^T
        c     <- c     + dt k_c sum_p r_p dy_p/dc
        sigma <- max(sigma + dt k_b sum_p r_p dy_p/dsigma, sigma_min)

    with all gradients evaluated at the parameters before the step. Robust modes as in
    :class:`FCMACConfig`. The sign is ``+`` (module docstring, departure 1); ``_sign`` is
    private, for the test that proves the opposite sign breaks the Lyapunov identity.
    Returns a new :class:`FCMACParams`; ``params`` is not modified (with the dead zone
    active, ``params`` itself is returned).
    """
    _check_dt(dt)
    s = np.asarray(s, dtype=float)
    r = np.asarray(r, dtype=float).reshape(-1)
    if s.shape != (config.n_inputs,):
        raise ValueError(f"s must have shape ({config.n_inputs},), got {s.shape}")
    if r.shape != (config.n_outputs,):
        raise ValueError(f"r must have shape ({config.n_outputs},), got {r.shape}")
    return _update(config, params, s, r, dt, _sign)[0]


# ---------------------------------------------------------------------------- object

from ._kernels import KERNELS as _KERNELS  # noqa: E402
from ._kernels import ROBUST_CODES as _ROBUST_CODES  # noqa: E402


class FCMAC:
    """A fuzzy CMAC owning its config and parameters: ``y = net(x)``, ``net.learn(x, r, dt)``.

    ``x`` is the raw (unscaled) input, shape ``(n_inputs,)``; :meth:`__call__` also takes a
    batch ``(N, n_inputs)``. ``seed`` fixes the initial centres and widths
    (:func:`init_params`); :meth:`reset` returns to them.

    The usual control-loop pattern ``y = net(x); ...; net.learn(x, r, dt)`` evaluates the
    network once: :meth:`learn` reuses the forward pass of the preceding call when the
    scaled input is bitwise the same and the parameters have not changed since, which
    gives exactly the result of recomputing it.
    """

    def __init__(self, config: FCMACConfig, seed: int = 0):
        if not isinstance(config, FCMACConfig):
            raise TypeError(f"config must be an FCMACConfig, got {type(config).__name__}")
        self.config = config
        self.seed = seed
        self._params = init_params(config, seed)
        self._last_phi = np.zeros(config.n_rules)
        self._cache = None  # (s bytes, params, layers) of the latest single-sample call
        #: (owner, index) while the parameters live in an owner's flat state (the PD +
        #: FCMAC controller's compiled call): :attr:`params` and :attr:`last_phi` are
        #: then read from ``owner.materialize(index)`` when ``owner.version`` moved.
        self._bound = None
        self._bound_version = -1

    def _bind(self, mark) -> None:
        """Let ``owner`` hold the parameters from now on (``mark = (owner, index)``, see
        ``_bound``); any other change of the parameters (:meth:`learn`, :meth:`reset`,
        setting :attr:`params`) ends it."""
        self._bound = mark
        self._bound_version = -1
        self._cache = None

    def _sync(self) -> None:
        owner, index = self._bound
        if self._bound_version != owner.version:
            self._params, self._last_phi = owner.materialize(index)
            self._bound_version = owner.version

    def _own(self, params: FCMACParams) -> None:
        """Take ``params`` as the parameters (ending an owner's hold)."""
        self._params = params
        self._bound = None
        self._cache = None

    def __call__(self, x_raw) -> np.ndarray:
        """Output ``y`` (``(n_outputs,)``) at raw input ``x_raw``; remembers ``phi``."""
        s = scale(self.config, x_raw)
        if self._bound is not None:
            self._sync()
        if s.ndim == 1 and _KERNELS is not None:  # compiled single-sample path
            p = self._params
            y = np.empty(self.config.n_outputs)
            phi = np.empty(self.config.n_rules)
            if _KERNELS[0](_writable(p.W), _writable(p.c), _writable(p.sigma), s, y, phi):
                self._cache = (s.tobytes(), p, (y, phi))
                self._last_phi = _readonly(phi)
                return y.copy()
        layers = _layers(self._params, s)
        y, phi = layers[0], layers[1]
        phi.flags.writeable = False
        if s.ndim == 1:
            self._cache = (s.tobytes(), self._params, layers)
        self._last_phi = phi
        return y.copy()  # the cached y must not be changed by the caller

    def learn(self, x_raw, r, dt: float) -> None:
        """Apply :func:`update` at raw input ``x_raw`` with error ``r`` and step ``dt``.

        ``last_phi`` becomes the firing vector the step used (at the old parameters).
        Raises ValueError for a wrong shape or a non-finite ``x_raw`` or ``r`` (which
        would otherwise poison the parameters for good).
        """
        cfg = self.config
        _check_dt(dt)
        s = scale(cfg, x_raw)
        r = np.asarray(r, dtype=float).reshape(-1)
        if s.shape != (cfg.n_inputs,) or r.shape != (cfg.n_outputs,):
            raise ValueError(
                f"learn needs x_raw of shape ({cfg.n_inputs},) and r of shape "
                f"({cfg.n_outputs},), got {s.shape} and {r.shape}"
            )
        if not math.isfinite(float(s.sum()) + float(r.sum())):
            raise ValueError(f"learn needs finite x_raw and r, got {x_raw!r} and {r!r}")
        if self._bound is not None:
            self._sync()
        cache, layers = self._cache, None
        if cache is not None and cache[1] is self._params and cache[0] == s.tobytes():
            layers = cache[2]
        if _KERNELS is not None:
            phi = self._learn_compiled(s, r, dt, layers)
            if phi is not None:
                self._last_phi = _readonly(phi)
                return
            layers = None
        elif layers is not None and len(layers) == 2:
            layers = None
        params, _, phi = _update(cfg, self._params, s, r, dt, 1.0, layers)
        self._own(params)
        phi.flags.writeable = False
        self._last_phi = phi

    def _learn_compiled(self, s, r, dt, layers):
        """The compiled step; returns the phi it used, or None to fall back to NumPy (the
        overflow guard of departure 7, or a cached NumPy forward pass)."""
        cfg, p = self.config, self._params
        W0, c0, sg0, r = _writable(p.W), _writable(p.c), _writable(p.sigma), _writable(r)
        if layers is not None and len(layers) == 2:
            y, phi = layers
        else:
            y = np.empty(cfg.n_outputs)
            phi = np.empty(cfg.n_rules)
            if not _KERNELS[0](W0, c0, sg0, s, y, phi):
                return None
        if cfg.robust == "deadzone" and math.sqrt(float(r @ r)) < cfg.deadzone:
            self._cache = None
            return phi
        W, c, sg = np.empty_like(p.W), np.empty_like(p.c), np.empty_like(p.sigma)
        _KERNELS[1](W0, c0, sg0, 1.0 / p.sigma, s, r, float(dt), y, phi, cfg.k_w, cfg.k_c,
                    cfg.k_b, cfg.sigma_min, cfg.law == "full", _ROBUST_CODES[cfg.robust],
                    cfg.sigma_mod, cfg.deadzone, cfg.w_max, W, c, sg, np.empty_like(p.sigma))
        self._own(FCMACParams(W, c, sg))
        return phi

    def reset(self) -> None:
        """Back to the seeded initial parameters."""
        self._own(init_params(self.config, self.seed))
        self._last_phi = np.zeros(self.config.n_rules)

    @property
    def params(self) -> FCMACParams:
        """The current parameters (an immutable snapshot; :meth:`learn` replaces it)."""
        if self._bound is not None:
            self._sync()
        return self._params

    @params.setter
    def params(self, value: FCMACParams) -> None:
        if not isinstance(value, FCMACParams):
            raise TypeError(f"params must be an FCMACParams, got {type(value).__name__}")
        value.check(self.config)
        self._own(value)

    @property
    def last_phi(self) -> np.ndarray:
        """Normalised firing strengths (``(n_rules,)``) of the latest evaluation."""
        if self._bound is not None:
            self._sync()
        return self._last_phi

    def norms(self) -> dict[str, float]:
        """Frobenius norms of ``W``, ``c`` and ``sigma``."""
        p = self.params
        return {k: math.sqrt(float(a.ravel() @ a.ravel()))
                for k, a in (("W", p.W), ("c", p.c), ("sigma", p.sigma))}

    def __repr__(self) -> str:
        c = self.config
        return (
            f"FCMAC(n_inputs={c.n_inputs}, n_outputs={c.n_outputs}, n_rules={c.n_rules}, "
            f"law={c.law!r}, robust={c.robust!r}, seed={self.seed})"
        )
