"""A stable-baselines3 ``VecEnv`` over a native ``FabricVectorEnv`` (no per-env Python objects).

SB3 resets finished envs in the same step and reads ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]``; the fabric vector env autoresets in the same step too, so the adapter
only converts its outputs. ``infos[i]["is_success"]`` is set at episode ends (SB3 logs the success rate).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from .base import FabricVectorEnv

STEP_INFO_KEYS = ("success", "collision", "joint_limit_violation", "min_clearance", "distance", "action_clipped")


class SB3VecEnv(VecEnv):
    """SB3 view of ``env`` (a ``FabricVectorEnv``, e.g. ``gymnasium.make_vec(id, num_envs=16)``).

    ``seed(s)`` before ``reset()`` seeds sub-env i with s + i (SB3's convention).
    """

    def __init__(self, env: FabricVectorEnv):
        env = env.unwrapped if hasattr(env, "unwrapped") else env
        if not isinstance(env, FabricVectorEnv):
            raise TypeError(f"env must be a torchfabrics FabricVectorEnv; got {type(env).__name__}")
        self.env = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self.render_mode = env.render_mode
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        options = self._options[0] or None
        obs, _ = self.env.reset(seed=seed, options=options)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        actions = np.asarray(self._actions).reshape(self.num_envs, -1)
        obs, rewards, terminated, truncated, info = self.env.step(actions)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{key: info[key][i] for key in STEP_INFO_KEYS} for i in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            infos[i]["is_success"] = bool(info["success"][i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return list(self.env.render() or [])

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError("the sub-envs of a native vector env share their attributes; set them on .env")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        raise AttributeError("a native vector env has no per-env objects; call methods on .env")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_sb3_env(env_id: str, num_envs: int = 16, **kwargs: Any) -> SB3VecEnv:
    """``SB3VecEnv(gymnasium.make_vec(env_id, num_envs, **kwargs))`` for a registered torchfabrics id."""
    return SB3VecEnv(gym.make_vec(env_id, num_envs=num_envs, **kwargs))
