"""Thin gymnasium shells over a ``FabricTask``: a single ``gymnasium.Env`` and a native batched ``VectorEnv``.

Both keep a ``State`` and a seed/episode counter per env; the episode key ``episode_key(seed, episode)``
makes sub-env i of a vector env seeded s replay the episodes of a single env seeded s + i.
Arrays in and out are numpy (float32, or float64 with ``dtype=torch.float64``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .compiled import CompiledStep
from .core import FabricTask, tree_put
from .rng import episode_key

RENDER_FPS = 10
MAX_RENDERED = 16  # the vector env renders its first sub-envs only


def _spaces(task: FabricTask) -> tuple[spaces.Box, spaces.Box]:
    np_dtype = np.float32 if task.dtype == torch.float32 else np.float64
    action = spaces.Box(-1.0, 1.0, (task.action_dim,), np.float32)
    return action, spaces.Box(-1.0, 1.0, (task.obs_dim,), np_dtype)


def _numpy_info(info: dict, index: int | None = None) -> dict:
    """Tensors to fresh numpy arrays (never views of the env's state); ``index``: one env's entries."""
    out = {}
    for key, value in info.items():
        value = value.detach().cpu().numpy()
        out[key] = value.copy() if index is None else (value[index].item() if value.ndim == 1 else value[index].copy())
    return out


def _random_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**62))


class FabricEnv(gym.Env):
    """A single fabric environment; subclasses set ``task_class`` (and the docstring)."""

    task_class: type[FabricTask]
    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}

    def __init__(
        self,
        action_mode: str = "potential",
        render_mode: str | None = None,
        dtype: torch.dtype = torch.float32,
        device: str | torch.device = "cpu",
        **config: Any,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}; got {render_mode!r}")
        self.task = self.task_class(action_mode, dtype, device, **config)
        self.action_space, self.observation_space = _spaces(self.task)
        self.render_mode = render_mode
        self._seed: int | None = None
        self._episode = 0
        self._state = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._seed, self._episode = int(seed), 0
        elif self._seed is None:
            self._seed, self._episode = _random_seed(self.np_random), 0
        else:
            self._episode += 1
        key = episode_key(torch.tensor([self._seed]), torch.tensor([self._episode])).to(self.task.device)
        self._state, obs = self.task.reset(key, options)
        return obs[0].cpu().numpy(), {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = torch.as_tensor(np.asarray(action, dtype=np.float64), dtype=self.task.dtype, device=self.task.device)
        if a.shape != (self.task.action_dim,):
            raise ValueError(f"action must have shape ({self.task.action_dim},); got {tuple(a.shape)}")
        self._state, obs, reward, terminated, info = self.task.step(self._state, a[None])
        return obs[0].cpu().numpy(), float(reward[0]), bool(terminated[0]), False, _numpy_info(info, 0)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() was called without render_mode='rgb_array'")
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        from .render import render_scene  # matplotlib only when rendering

        return render_scene(self.task, self._state, 0)


class FabricVectorEnv(VectorEnv):
    """``num_envs`` fabric environments stepped as one batch, with per-env step counters and same-step autoreset.

    ``step`` returns the observations after autoreset; for the sub-envs whose episode ended, ``info["final_obs"]``
    holds the last observation (masked by ``info["_final_obs"]``). Every other info entry describes the step
    just taken (before any reset), as an array over the sub-envs.

    ``compile=True`` steps with ``envs.compiled.CompiledStep``: the same results (up to rounding), several times
    faster for large ``num_envs``, after tens of seconds of compilation on the first step.
    """

    task_class: type[FabricTask]
    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        action_mode: str = "potential",
        render_mode: str | None = None,
        dtype: torch.dtype = torch.float32,
        device: str | torch.device = "cpu",
        compile: bool = False,
        **config: Any,
    ):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer; got {num_envs!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}; got {render_mode!r}")
        if max_episode_steps is not None:
            config["max_episode_steps"] = max_episode_steps
        self.task = self.task_class(action_mode, dtype, device, **config)
        self.num_envs, self.render_mode = num_envs, render_mode
        self.max_episode_steps = self.task.config.max_episode_steps
        self.single_action_space, self.single_observation_space = _spaces(self.task)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        device = self.task.device
        self._seeds = torch.zeros(num_envs, dtype=torch.int64, device=device)
        self._episodes = torch.zeros(num_envs, dtype=torch.int64, device=device)
        self._steps = torch.zeros(num_envs, dtype=torch.int64, device=device)
        self._state = None
        self._step = CompiledStep(self.task) if compile else self.task.step

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every sub-env. ``seed``: an int s (sub-env i gets s + i) or one int per sub-env."""
        super().reset(seed=seed if isinstance(seed, int) or seed is None else None)
        device = self.task.device
        if seed is None and self._state is None:
            seed = _random_seed(self.np_random)
        if isinstance(seed, int):
            self._seeds = seed + torch.arange(self.num_envs, dtype=torch.int64, device=device)
            self._episodes.zero_()
        elif seed is not None:
            if len(seed) != self.num_envs:
                raise ValueError(f"seed must be an int or a list of {self.num_envs} ints; got {len(seed)} seeds")
            self._seeds = torch.as_tensor(seed, dtype=torch.int64, device=device)
            self._episodes.zero_()
        else:
            self._episodes += 1
        self._steps.zero_()
        self._state, obs = self.task.reset(episode_key(self._seeds, self._episodes), options)
        return obs.cpu().numpy(), {}

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = torch.as_tensor(np.asarray(actions, dtype=np.float64), dtype=self.task.dtype, device=self.task.device)
        self._state, obs, reward, terminated, info = self._step(self._state, a)
        self._steps += 1
        truncated = (self._steps >= self.max_episode_steps) & ~terminated
        done = terminated | truncated
        infos = _numpy_info(info)
        if bool(done.any()):
            index = torch.nonzero(done).flatten()
            final = torch.zeros_like(obs)
            final[index] = obs[index]
            self._episodes[index] += 1
            self._steps[index] = 0
            fresh, fresh_obs = self.task.reset(episode_key(self._seeds[index], self._episodes[index]))
            self._state = tree_put(self._state, index, fresh)
            obs = obs.index_put((index,), fresh_obs)
            infos["final_obs"], infos["_final_obs"] = final.cpu().numpy(), done.cpu().numpy()
        return obs.cpu().numpy(), reward.cpu().numpy(), terminated.cpu().numpy(), truncated.cpu().numpy(), infos

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() was called without render_mode='rgb_array'")
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        from .render import render_scene

        return tuple(render_scene(self.task, self._state, i) for i in range(min(self.num_envs, MAX_RENDERED)))
