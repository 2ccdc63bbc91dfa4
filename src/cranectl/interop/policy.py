"""Any controller in both directions: a policy (any callable ``obs -> action``) as a
cranectl controller, and a cranectl controller as a policy of the Gymnasium
environments.

Both use the environments' observation (:func:`cranectl.interop._kernels.observe`): the
measured state, then the reference's positions, velocities and accelerations of (x_w,
y_w, R), named by :data:`cranectl.interop.control_sys.CONTROLLER_INPUTS`; the action is
the forces ``[F_x, F_y, F_R]`` [N]. Neither needs Gymnasium.

A policy by name (:func:`load_policy`), as ``cranectl simulate --controller``, ``cranectl
run --controller`` and ``cranectl campaign --controllers`` take one:

- ``policy:FILE.npz``: a feed-forward network saved by :meth:`MLPPolicy.save` (numpy
  alone runs it: no deep-learning library);
- ``policy:MODULE:FACTORY`` or ``policy:FILE.py:FACTORY``: ``FACTORY()`` (a callable of
  that module, called once per run with no arguments) returns the policy.

A relative path is taken from the working directory (a campaign's workers share it).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import sys
from pathlib import Path

import numpy as np

from .._layout import DEFAULT_TS
from ..control._base import check_positive, check_state_dict
from ..reference import RefSample
from . import _kernels as IK
from .control_sys import CONTROLLER_INPUTS

N_OBS = len(CONTROLLER_INPUTS)


def observation(x, ref: RefSample) -> np.ndarray:
    """The environments' observation of the state ``x`` and the reference sample."""
    obs = np.empty(N_OBS)
    IK.observe(np.asarray(x, dtype=float), np.asarray(ref.q, dtype=float),
               np.asarray(ref.qd, dtype=float), np.asarray(ref.qdd, dtype=float), obs)
    return obs


def reference_sample(obs) -> RefSample:
    """The reference sample an observation holds (the angles' references zero)."""
    obs = np.asarray(obs, dtype=float)
    q, qd, qdd = np.zeros(5), np.zeros(5), np.zeros(5)
    for a, j in enumerate((0, 1, 4)):
        q[j], qd[j], qdd[j] = obs[10 + a], obs[13 + a], obs[16 + a]
    return RefSample(q, qd, qdd)


class PolicyController:
    """A policy ``obs -> action`` as a cranectl controller (the Controller protocol of
    :mod:`cranectl.control._base`), for :func:`cranectl.sim.loop.simulate` and everything
    built on it. The policy is called once per sample with the observation of what the
    controller measures; its action must be three finite forces [N]. A policy with a
    ``reset()`` method is reset with the controller, and one with ``state_dict()`` /
    ``load_state_dict()`` has its state saved and restored with it. Nothing learns
    while it runs (``learning`` False; train it outside)."""

    learned_keys: tuple[str, ...] = ()

    def __init__(self, policy, ts: float = DEFAULT_TS, name: str = "policy"):
        if not callable(policy):
            raise ValueError(f"a policy must be a callable obs -> action, got {policy!r}")
        self.policy = policy
        self.ts = check_positive("PolicyController", "ts", ts)
        self.name = str(name)
        self.learning = False
        self.log: dict[str, float] = {}

    def reset(self) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()
        self.log = {}

    def state_dict(self) -> dict[str, np.ndarray]:
        sd = getattr(self.policy, "state_dict", None)
        return dict(sd()) if sd is not None else {}

    def load_state_dict(self, d: dict) -> None:
        check_state_dict(f"PolicyController {self.name}", self.state_dict(), d)
        if hasattr(self.policy, "load_state_dict"):
            self.policy.load_state_dict(d)

    def __call__(self, t, x, ref):
        u = np.asarray(self.policy(observation(x, ref)), dtype=float).reshape(-1)
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            raise ValueError(f"policy {self.name!r} returned {u!r}; an action is three finite "
                             f"forces [N]")
        return u


class ControllerPolicy:
    """A cranectl controller as a policy of :class:`cranectl.interop.gym_env.CraneEnv`:
    ``policy(obs)`` calls ``controller(t, x, ref)`` with the state and reference the
    observation holds and the time ``k ts`` of its ``k``-th call since ``reset()`` (call
    it at the environment's ``ts``; :meth:`reset` at the start of each episode)."""

    def __init__(self, controller):
        self.controller = controller
        self.ts = float(getattr(controller, "ts", 0.01))
        if not (math.isfinite(self.ts) and self.ts > 0):
            raise ValueError(f"the controller's ts must be > 0 s, got {self.ts!r}")
        self.reset()

    def reset(self) -> None:
        self.k = 0
        self.controller.reset()

    def state_dict(self) -> dict[str, np.ndarray]:
        """The controller's state and the call count ``k`` (copies)."""
        out = dict(self.controller.state_dict()) if hasattr(self.controller, "state_dict") \
            else {}
        out["policy.k"] = np.array([float(self.k)])
        return out

    def load_state_dict(self, d: dict) -> None:
        check_state_dict("ControllerPolicy", self.state_dict(), d)
        self.k = int(np.asarray(d["policy.k"])[0])
        if hasattr(self.controller, "load_state_dict"):
            self.controller.load_state_dict({k: v for k, v in d.items() if k != "policy.k"})

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=float)
        if obs.shape != (N_OBS,):
            raise ValueError(f"an observation has {N_OBS} values, got shape {obs.shape}")
        u = self.controller(self.k * self.ts, obs[:10].copy(), reference_sample(obs))
        self.k += 1
        return np.asarray(u, dtype=float)


# ---------------------------------------------------------------------- by name

#: The prefix of a policy's name among the controllers' (module docstring).
POLICY_PREFIX = "policy:"
_ACTIVATIONS = {"tanh": np.tanh, "relu": lambda z: np.maximum(z, 0.0),
                "identity": lambda z: z}


class MLPPolicy:
    """A feed-forward policy ``obs -> forces`` in numpy, as a small network trained
    elsewhere (e.g. by stable-baselines3) is run without its library:

        f = T obs                                  (features: ``transform``, F x 19)
        z = clip((f - obs_mean) / obs_std, -obs_clip, obs_clip)
        z = act(W_k z + b_k)  for each hidden layer, then  a = W_out z + b_out
        forces = clip(a, -1, 1) * action_scale     [N]

    ``layers``: the (W, b) pairs, input to output; ``activation`` of the hidden layers:
    ``tanh``, ``relu`` or ``identity``; ``ts`` [s]: the sample time it was trained at
    (None: any). Any leading batch dimensions of ``obs`` are kept."""

    def __init__(self, layers, action_scale, transform=None, obs_mean=None, obs_std=None,
                 obs_clip: float = math.inf, activation: str = "tanh", ts: float | None = None):
        self.layers = [(np.asarray(W, dtype=float), np.asarray(b, dtype=float))
                       for W, b in layers]
        if not self.layers:
            raise ValueError("an MLP policy needs at least one layer")
        if activation not in _ACTIVATIONS:
            raise ValueError(f"unknown activation {activation!r}; choose one of "
                             f"{', '.join(_ACTIVATIONS)}")
        self.activation = activation
        self.transform = np.eye(N_OBS) if transform is None else \
            np.asarray(transform, dtype=float)
        if self.transform.ndim != 2 or self.transform.shape[1] != N_OBS:
            raise ValueError(f"the feature transform must be F x {N_OBS}, got shape "
                             f"{self.transform.shape}")
        nf = self.transform.shape[0]
        self.obs_mean = np.zeros(nf) if obs_mean is None else np.asarray(obs_mean, float)
        self.obs_std = np.ones(nf) if obs_std is None else np.asarray(obs_std, float)
        self.obs_clip = float(obs_clip)
        self.action_scale = np.broadcast_to(np.asarray(action_scale, dtype=float), 3).copy()
        self.ts = None if ts is None else float(ts)
        n_in = nf
        for k, (W, b) in enumerate(self.layers):
            if W.ndim != 2 or W.shape[1] != n_in or b.shape != (W.shape[0],):
                raise ValueError(f"layer {k}: W {W.shape} and b {b.shape} do not take "
                                 f"{n_in} inputs")
            n_in = W.shape[0]
        if n_in != 3:
            raise ValueError(f"the last layer must give 3 actions, it gives {n_in}")
        for name in ("obs_mean", "obs_std"):
            if getattr(self, name).shape != (nf,):
                raise ValueError(f"{name} must have {nf} values (one a feature), got shape "
                                 f"{getattr(self, name).shape}")
        arrays = [self.transform, self.obs_mean, self.obs_std, self.action_scale] + \
            [a for W, b in self.layers for a in (W, b)]
        if not all(np.all(np.isfinite(a)) for a in arrays) or not np.all(self.obs_std > 0) \
                or not self.obs_clip > 0:
            raise ValueError("an MLP policy's arrays must be finite, obs_std and obs_clip > 0")

    def __call__(self, obs):
        o = np.asarray(obs, dtype=float)
        z = o @ self.transform.T
        z = np.clip((z - self.obs_mean) / self.obs_std, -self.obs_clip, self.obs_clip)
        act = _ACTIVATIONS[self.activation]
        for W, b in self.layers[:-1]:
            z = act(z @ W.T + b)
        W, b = self.layers[-1]
        return np.clip(z @ W.T + b, -1.0, 1.0) * self.action_scale

    def save(self, path) -> Path:
        """Write the policy to ``path`` (``.npz``), whole or not at all (a temporary file
        renamed over it)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"an MLP policy is saved as .npz, got {str(path)!r}")
        d = {"format": np.array("cranectl-mlp-policy-1"), "activation": np.array(self.activation),
             "transform": self.transform, "obs_mean": self.obs_mean, "obs_std": self.obs_std,
             "obs_clip": np.array(self.obs_clip), "action_scale": self.action_scale,
             "ts": np.array(math.nan if self.ts is None else self.ts),
             "n_layers": np.array(len(self.layers))}
        for k, (W, b) in enumerate(self.layers):
            d[f"W{k}"], d[f"b{k}"] = W, b
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, **d)
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        return path

    @classmethod
    def load(cls, path) -> MLPPolicy:
        """The policy :meth:`save` wrote; a ``ValueError`` of one line for a file that is
        not one."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["format"]) != "cranectl-mlp-policy-1":
                    raise ValueError(f"unknown format {str(z['format'])!r}")
                n = int(z["n_layers"])
                ts = float(z["ts"])
                return cls([(z[f"W{k}"], z[f"b{k}"]) for k in range(n)], z["action_scale"],
                           transform=z["transform"], obs_mean=z["obs_mean"],
                           obs_std=z["obs_std"], obs_clip=float(z["obs_clip"]),
                           activation=str(z["activation"]),
                           ts=None if math.isnan(ts) else ts)
        except OSError as e:
            raise ValueError(f"cannot read policy file {str(path)!r}: "
                             f"{e.strerror or e}") from None
        except (KeyError, ValueError, TypeError) as e:
            msg = e.args[0] if isinstance(e, KeyError) and e.args else e
            raise ValueError(f"{str(path)!r} is not a cranectl MLP policy file ({msg})") \
                from None


def is_policy_name(name) -> bool:
    """True when ``name`` names a policy (``policy:...``), not a registry controller."""
    return isinstance(name, str) and name.startswith(POLICY_PREFIX)


def _factory(target: str, attr: str, name: str):
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_file():
            raise ValueError(f"policy {name!r}: no file {target!r}")
        mod_name = f"_cranectl_policy_{abs(hash(str(path.resolve())))}"
        mod = sys.modules.get(mod_name)
        if mod is None:
            spec = importlib.util.spec_from_file_location(mod_name, path)
            mod = importlib.util.module_from_spec(spec)
            try:
                spec.loader.exec_module(mod)
            except Exception as e:
                raise ValueError(f"policy {name!r}: {target} failed to load: "
                                 f"{type(e).__name__}: {e}") from None
            sys.modules[mod_name] = mod
    else:
        try:
            mod = importlib.import_module(target)
        except ImportError as e:
            raise ValueError(f"policy {name!r}: cannot import module {target!r} ({e})") \
                from None
    f = getattr(mod, attr, None)
    if not callable(f):
        raise ValueError(f"policy {name!r}: {target} has no callable {attr!r}")
    return f


def load_policy(name: str):
    """The policy of a name (module docstring): ``policy:FILE.npz`` or
    ``policy:MODULE:FACTORY`` / ``policy:FILE.py:FACTORY``. A bad name raises a
    ``ValueError`` of one line saying what is wrong."""
    if not is_policy_name(name):
        raise ValueError(f"a policy's name starts with {POLICY_PREFIX!r}, got {name!r}")
    rest = name[len(POLICY_PREFIX):]
    if rest.endswith(".npz"):
        if not Path(rest).is_file():
            raise ValueError(f"policy {name!r}: no file {rest!r}")
        return MLPPolicy.load(rest)
    target, sep, attr = rest.rpartition(":")
    if not sep or not target or not attr.isidentifier():
        raise ValueError(f"policy {name!r}: give policy:FILE.npz, policy:MODULE:FACTORY or "
                         "policy:FILE.py:FACTORY")
    f = _factory(target, attr, name)
    try:
        policy = f()
    except Exception as e:
        raise ValueError(f"policy {name!r}: {attr}() failed: {type(e).__name__}: {e}") \
            from None
    if not callable(policy):
        raise ValueError(f"policy {name!r}: {attr}() returned {type(policy).__name__}, not a "
                         "callable obs -> action")
    return policy


def policy_controller(name: str, ts: float = DEFAULT_TS, R: float = 0.6,
                      **_ignored) -> PolicyController:
    """The :class:`PolicyController` of the policy ``name`` (:func:`load_policy`) at
    sample time ``ts``, after one trial call on the crane hanging at rest at line length
    ``R`` [m] (a policy whose action is not three finite forces is refused here, before
    a run). A policy that states its sample time (``policy.ts``) runs at that one only.
    Other keyword options (as the registry's builders take) are ignored: a policy has
    its own gains."""
    policy = load_policy(name)
    want = getattr(policy, "ts", None)
    if want is not None and abs(float(want) - float(ts)) > 1e-12 * max(1.0, float(ts)):
        raise ValueError(f"policy {name!r} was made for a sample time of {float(want):g} s; "
                         f"the run's is {float(ts):g} s")
    ctrl = PolicyController(policy, ts=ts, name=name)
    x = np.zeros(10)
    x[4] = R
    q = np.zeros(5)
    q[4] = R
    try:
        ctrl(0.0, x, RefSample(q, np.zeros(5), np.zeros(5)))
    except Exception as e:
        raise ValueError(f"policy {name!r} fails on a crane at rest: {type(e).__name__}: "
                         f"{e}") from None
    ctrl.reset()
    return ctrl


__all__ = ["ControllerPolicy", "MLPPolicy", "POLICY_PREFIX", "PolicyController",
           "is_policy_name", "load_policy", "observation", "policy_controller",
           "reference_sample"]
