"""Gymnasium environments in which the agent sets a fabric's forcing potential (``torchfabrics/...-v0``).

Importing this package registers the ids (gymnasium 1.x loads no entry-point plugins by itself):

    import gymnasium as gym
    import torchfabrics.envs  # noqa: F401  (registers torchfabrics/PointMass-v0, PlanarArm-v0, PandaReach-v0)
    env = gym.make("torchfabrics/PointMass-v0")
    envs = gym.make_vec("torchfabrics/PointMass-v0", num_envs=256)  # the native batched VectorEnv

or, without the import, ``gym.make("torchfabrics.envs:torchfabrics/PointMass-v0")``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .panda_reach import PandaReachConfig, PandaReachEnv, PandaReachTask, PandaReachVectorEnv
from .planar_arm import PlanarArmConfig, PlanarArmEnv, PlanarArmTask, PlanarArmVectorEnv
from .point_mass import PointMassConfig, PointMassEnv, PointMassTask, PointMassVectorEnv

ENVS = {  # id -> (module, env class, vector env class, config class)
    "torchfabrics/PointMass-v0": ("point_mass", "PointMassEnv", "PointMassVectorEnv", PointMassConfig),
    "torchfabrics/PlanarArm-v0": ("planar_arm", "PlanarArmEnv", "PlanarArmVectorEnv", PlanarArmConfig),
    "torchfabrics/PandaReach-v0": ("panda_reach", "PandaReachEnv", "PandaReachVectorEnv", PandaReachConfig),
}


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
    "register_envs",
]
