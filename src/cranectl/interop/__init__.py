"""The crane where the field works: as a python-control system and as a Gymnasium
environment.

- :mod:`cranectl.interop.control_sys`: the crane as a ``control.NonlinearIOSystem``
  with named signals, its linearisation as a named ``StateSpace``, and the linear
  controllers (PD, PID, the anti-swing PID, the swing damper, LQR + I) as discrete
  python-control systems, ready for ``interconnect``, ``feedback``, margins and Bode
  plots.
- :mod:`cranectl.interop.gym_env`: registered Gymnasium environments
  (``cranectl/Crane-v0`` and variants, :data:`ENV_IDS`) and a vectorised environment
  that steps many cranes in one compiled call. Needs the ``gym`` extra
  (``pip install 'cranectl[gym]'``).
- :mod:`cranectl.interop.policy`: any policy (obs -> action) as a cranectl controller,
  and any cranectl controller as a policy; a policy by name (``policy:FILE.npz``,
  ``policy:MODULE:FACTORY``) for the command line, and :class:`MLPPolicy`, a small
  network that numpy runs.

Nothing here imports Gymnasium until an environment is asked for.
"""

from __future__ import annotations

#: The registered environments: id -> the keyword arguments of
#: :class:`cranectl.interop.gym_env.CraneEnv` (see that module for what each is).
ENVS: dict[str, dict] = {
    "cranectl/Crane-v0": dict(params="chapter", task="p2p"),
    "cranectl/CraneCircle-v0": dict(params="chapter", task="circle"),
    "cranectl/CraneHoist-v0": dict(params="chapter", task="hoist"),
    "cranectl/CraneIndustrial-v0": dict(params="industrial", task="hoist"),
    "cranectl/CraneRealistic-v0": dict(params="chapter", task="hoist",
                                       conditions="industrial"),
}
#: The registered environment ids (:func:`register_envs`).
ENV_IDS: tuple[str, ...] = tuple(ENVS)


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (the ``gymnasium.envs`` entry point, which
    Gymnasium calls while it is being imported: so only its registry is touched here, and
    the environments' module is imported when one is made). Registering again changes
    nothing."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:
        raise ImportError("the Gymnasium environments need gymnasium: "
                          "pip install 'cranectl[gym]'") from None
    for env_id, kw in ENVS.items():
        if env_id not in registry:
            register(env_id, entry_point="cranectl.interop.gym_env:CraneEnv", kwargs=dict(kw),
                     vector_entry_point="cranectl.interop.gym_env:CraneVectorEnv")


__all__ = ["ENVS", "ENV_IDS", "register_envs"]
