"""Thin gymnasium shells over a ``FabricTask``: a single ``gymnasium.Env`` and a native batched ``VectorEnv``.

Both keep a ``State`` and a seed/episode counter per env; the episode key ``episode_key(seed, episode)``
makes sub-env i of a vector env seeded s replay the episodes of a single env seeded s + i.
Arrays in and out are numpy (float32, or float64 with ``dtype=torch.float64``).
"""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from torchfabrics import tree

from .compiled import CompiledStep
from .core import FabricTask
from .rng import episode_key
from .state import State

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


SEED_LIMIT = 2**63  # seeds are ints in [0, 2**63): the int64 keys of envs.rng (and gymnasium's seeds are >= 0)


def _random_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**62))


def check_seed(seed: object, name: str = "seed", count: int = 1) -> int:
    """An int (or numpy integer; not a bool) in [0, 2**63 - count + 1): ``count`` consecutive seeds from it fit."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"{name} must be an int in [0, 2**63); got {seed!r} ({type(seed).__name__})")
    seed = int(seed)
    if not 0 <= seed <= SEED_LIMIT - count:
        limit = "2**63" if count == 1 else f"2**63 - {count - 1} (num_envs = {count} consecutive seeds)"
        raise ValueError(f"{name} must be an int in [0, {limit}); got {seed}")
    return seed


def as_actions(action, device) -> torch.Tensor:
    """Gymnasium actions (array-like of real numbers) as a float64 tensor: the task checks and clips them in float64
    before its own dtype (1e39 is an action beyond the box, not inf); complex or boolean actions raise TypeError."""
    array = np.asarray(action)
    if array.dtype.kind not in "fiu":
        raise TypeError(f"action must hold real numbers; got dtype {array.dtype}")
    return torch.as_tensor(array.astype(np.float64), device=device)


class FabricEnv(gym.Env):
    """A single fabric environment; subclasses set ``task_class`` (and the docstring)."""

    task_class: type[FabricTask]
    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}

    def __init__(
        self,
        action_mode: str = "target",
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
        # validate and reset first, then commit: a raising reset leaves the seed, episode counter and state as they were
        if seed is not None:
            new_seed, episode = check_seed(seed), 0
        elif self._seed is None:
            new_seed, episode = _random_seed(self.np_random), 0
        else:
            new_seed, episode = self._seed, self._episode + 1
        key = episode_key(torch.tensor([new_seed]), torch.tensor([episode])).to(self.task.device)
        state, obs = self.task.reset(key, options)
        super().reset(seed=seed)
        self._seed, self._episode, self._state = new_seed, episode, state
        return obs[0].cpu().numpy(), {}

    @property
    def state(self) -> State | None:
        """The env's current ``State`` (batch 1; None before the first reset), read-only."""
        return self._state

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = as_actions(action, self.task.device)
        if a.shape != (self.task.action_dim,):
            raise ValueError(f"action must have shape ({self.task.action_dim},); got {tuple(a.shape)}")
        self._state, obs, reward, terminated, info = self.task.step(self._state, a[None])
        truncated = bool(info["frozen"][0]) and not bool(terminated[0])  # a frozen step ends the episode
        return obs[0].cpu().numpy(), float(reward[0]), bool(terminated[0]), truncated, _numpy_info(info, 0)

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
        action_mode: str = "target",
        render_mode: str | None = None,
        dtype: torch.dtype = torch.float32,
        device: str | torch.device = "cpu",
        compile: bool = False,
        **config: Any,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral):
            raise TypeError(f"num_envs must be a positive integer; got {num_envs!r} ({type(num_envs).__name__})")
        if num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer (no empty vector env); got {num_envs!r}")
        num_envs = int(num_envs)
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
        """Reset every sub-env. ``seed``: an int s in [0, 2**63 - num_envs] (sub-env i gets s + i) or one int in
        [0, 2**63) per sub-env. A raising reset (a bad seed or option) leaves seeds, counters and state as they were."""
        device, given = self.task.device, seed
        if seed is None and self._state is None:
            seed = _random_seed(self.np_random)
        if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            first = check_seed(seed, count=self.num_envs)
            seeds = first + torch.arange(self.num_envs, dtype=torch.int64, device=device)
            episodes = torch.zeros_like(self._episodes)
        elif seed is not None:
            if isinstance(seed, str | bytes | bool) or not hasattr(seed, "__len__"):
                raise TypeError(f"seed must be None, an int or a list of {self.num_envs} ints; got {seed!r}")
            if len(seed) != self.num_envs:
                raise ValueError(f"seed must be an int or a list of {self.num_envs} ints; got {len(seed)} seeds")
            values = [check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
            seeds = torch.tensor(values, dtype=torch.int64, device=device)
            episodes = torch.zeros_like(self._episodes)
        else:
            seeds, episodes = self._seeds, self._episodes + 1
        state, obs = self.task.reset(episode_key(seeds, episodes), options)
        super().reset(seed=given if isinstance(given, numbers.Integral) and not isinstance(given, bool) else None)
        self._seeds, self._episodes, self._state = seeds, episodes, state
        self._steps = torch.zeros_like(self._steps)
        return obs.cpu().numpy(), {}

    @property
    def state(self) -> State | None:
        """The sub-envs' current ``State`` (batch num_envs; None before the first reset), read-only."""
        return self._state

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = as_actions(actions, self.task.device)
        # the step and any autoreset are computed first and committed together: if either raises, the state and
        # the step / episode counters are those before the call
        state, obs, reward, terminated, info = self._step(self._state, a)
        steps, episodes = self._steps + 1, self._episodes
        truncated = ((steps >= self.max_episode_steps) | info["frozen"]) & ~terminated  # a frozen step ends it too
        done = terminated | truncated
        infos = _numpy_info(info)
        if bool(done.any()):
            index = torch.nonzero(done).flatten()
            final = torch.zeros_like(obs)
            final[index] = obs[index]
            episodes = episodes.index_put((index,), episodes[index] + 1)
            steps = steps.index_put((index,), torch.zeros_like(index))
            fresh, fresh_obs = self.task.reset(episode_key(self._seeds[index], episodes[index]))
            state = tree.put(state, index, fresh)
            obs = obs.index_put((index,), fresh_obs)
            infos["final_obs"], infos["_final_obs"] = final.cpu().numpy(), done.cpu().numpy()
        self._state, self._steps, self._episodes = state, steps, episodes
        return obs.cpu().numpy(), reward.cpu().numpy(), terminated.cpu().numpy(), truncated.cpu().numpy(), infos

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() was called without render_mode='rgb_array'")
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        from .render import render_scene

        return tuple(render_scene(self.task, self._state, i) for i in range(min(self.num_envs, MAX_RENDERED)))
