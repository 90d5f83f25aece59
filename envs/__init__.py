"""Gymnasium environments in which the agent sets a fabric's forcing potential (``torchfabrics/...-v0``).

Importing this package registers the ids (gymnasium 1.x loads no entry-point plugins by itself):

    import gymnasium as gym
    import torchfabrics.envs  # noqa: F401  (registers torchfabrics/PointMass-v0, PlanarArm-v0, PandaReach-v0, Reach-v0)
    env = gym.make("torchfabrics/PointMass-v0")
    envs = gym.make_vec("torchfabrics/PointMass-v0", num_envs=256)  # the native batched VectorEnv

or, without the import, ``gym.make("torchfabrics.envs:torchfabrics/PointMass-v0")``: the portable form
(``portable_id``), which gymnasium resolves by importing the module before the ':'. Use it wherever an env is made
in another process (RLlib env runners, subprocess vectorisation, other nodes): a fresh process has not imported
``torchfabrics.envs`` and knows no ``torchfabrics/`` id.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .panda_reach import PandaReachConfig, PandaReachEnv, PandaReachTask, PandaReachVectorEnv
from .planar_arm import PlanarArmConfig, PlanarArmEnv, PlanarArmTask, PlanarArmVectorEnv
from .point_mass import PointMassConfig, PointMassEnv, PointMassTask, PointMassVectorEnv
from .reach import ReachConfig, ReachEnv, ReachTask, ReachVectorEnv

ENVS = {  # id -> (module, env class, vector env class, config class)
    "torchfabrics/PointMass-v0": ("point_mass", "PointMassEnv", "PointMassVectorEnv", PointMassConfig),
    "torchfabrics/PlanarArm-v0": ("planar_arm", "PlanarArmEnv", "PlanarArmVectorEnv", PlanarArmConfig),
    "torchfabrics/PandaReach-v0": ("panda_reach", "PandaReachEnv", "PandaReachVectorEnv", PandaReachConfig),
    "torchfabrics/Reach-v0": ("reach", "ReachEnv", "ReachVectorEnv", ReachConfig),
}


def portable_id(env_id: str) -> str:
    """``"torchfabrics.envs:<env_id>"`` for a registered ``env_id`` (either form): makes the env in any process."""
    short = env_id.removeprefix(f"{__name__}:")
    if short not in ENVS:
        raise ValueError(f"env_id must be one of {sorted(ENVS)}, optionally prefixed '{__name__}:'; got {env_id!r}")
    return f"{__name__}:{short}"


def register_envs() -> None:
    """Register every torchfabrics id with gymnasium (idempotent; runs on ``import torchfabrics.envs``)."""
    for env_id, (module, single, vector, config) in ENVS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=f"torchfabrics.envs.{module}:{single}",
            vector_entry_point=f"torchfabrics.envs.{module}:{vector}",
            max_episode_steps=config.max_episode_steps,
        )


register_envs()

__all__ = [
    "ENVS",
    "PandaReachConfig",
    "PandaReachEnv",
    "PandaReachTask",
    "PandaReachVectorEnv",
    "PlanarArmConfig",
    "PlanarArmEnv",
    "PlanarArmTask",
    "PlanarArmVectorEnv",
    "PointMassConfig",
    "PointMassEnv",
    "PointMassTask",
    "PointMassVectorEnv",
    "ReachConfig",
    "ReachEnv",
    "ReachTask",
    "ReachVectorEnv",
    "portable_id",
    "register_envs",
]
