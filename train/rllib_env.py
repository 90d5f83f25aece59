"""The torchfabrics vector envs as RLlib samples them: next-step autoreset, one block of env seeds per env runner.

RLlib's ``SingleAgentEnvRunner`` assumes gymnasium's default next-step autoreset: the step after an episode's end
returns the next episode's first observation and ignores its action. The native ``FabricVectorEnv`` resets in the
same step (the last observation in ``info["final_obs"]``), so RLlib would close every episode on the next one's
first observation (a wrong value bootstrap at the time limit) and start each episode after its first transition.
``NextStepVectorEnv`` steps the same pure core (``env.task``) with next-step autoreset; sub-env i plays exactly the
episodes of the native sub-env i (``tests/test_rllib_env.py``).
"""

from __future__ import annotations

import numbers

import gymnasium as gym
import torch
from gymnasium.vector import AutoresetMode, VectorEnv

from torchfabrics.envs import portable_id
from torchfabrics.envs.base import FabricVectorEnv, as_actions, check_seed
from torchfabrics.envs.rng import episode_key
from torchfabrics.envs.state import tree_put


class NextStepVectorEnv(VectorEnv):
    """The sub-envs of ``env`` (a ``FabricVectorEnv``) with next-step autoreset; info is empty (RLlib keeps every
    step's info in its episodes; the evaluation measures on the native env).

    ``reset(seed=s)`` gives sub-env i the episodes of a native sub-env seeded s + i, as ``env.reset`` does;
    ``reset()`` before any seeded reset starts at ``first_seed``."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, env: FabricVectorEnv, first_seed: int = 0):
        env = env.unwrapped
        if not isinstance(env, FabricVectorEnv):
            raise TypeError(f"env must be a torchfabrics FabricVectorEnv; got {type(env).__name__}")
        self.env, self.task, self.num_envs = env, env.task, env.num_envs
        self.first_seed = check_seed(first_seed, "first_seed", env.num_envs)
        self.max_episode_steps = env.max_episode_steps
        self.single_observation_space, self.single_action_space = env.single_observation_space, env.single_action_space
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self._state = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None or self._state is None:
            first = self.first_seed if seed is None else check_seed(seed, count=self.num_envs)
            self._seeds = first + torch.arange(self.num_envs, dtype=torch.int64, device=self.task.device)
            self._episodes = torch.zeros_like(self._seeds)
        else:
            self._episodes = self._episodes + 1
        self._state, obs = self.task.reset(episode_key(self._seeds, self._episodes), options)
        self._steps = torch.zeros_like(self._seeds)
        self._ended = torch.zeros(self.num_envs, dtype=torch.bool, device=self.task.device)
        super().reset(seed=seed if isinstance(seed, numbers.Integral) else None)
        return obs.cpu().numpy(), {}

    def step(self, actions):
        """One step of every sub-env; the sub-envs whose episode ended at the previous step start their next episode
        instead (their action is ignored: reward 0, not terminated, not truncated)."""
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = as_actions(actions, self.task.device)
        state, obs, reward, terminated, info = self.task.step(self._state, a)
        steps = self._steps + 1
        truncated = ((steps >= self.max_episode_steps) | info["frozen"]) & ~terminated  # as the native env
        if bool(self._ended.any()):
            index = torch.nonzero(self._ended).flatten()
            self._episodes = self._episodes.index_put((index,), self._episodes[index] + 1)
            fresh, fresh_obs = self.task.reset(episode_key(self._seeds[index], self._episodes[index]))
            state, obs = tree_put(state, index, fresh), obs.index_put((index,), fresh_obs)
            reward = reward.index_put((index,), torch.zeros_like(index, dtype=reward.dtype))
            steps = steps.index_put((index,), torch.zeros_like(index))
            terminated, truncated = terminated & ~self._ended, truncated & ~self._ended
        self._state, self._steps, self._ended = state, steps, terminated | truncated
        to_numpy = (x.cpu().numpy() for x in (obs, reward, terminated, truncated))
        return *to_numpy, {}


class RLlibEnv(NextStepVectorEnv):
    """What an RLlib env runner builds (``config.environment(RLlibEnv, env_config={"env", "env_kwargs", "seed"})``,
    ``gym_env_vectorize_mode="vector_entry_point"``): the native vector env made from its portable id (a fresh worker
    process has not imported ``torchfabrics.envs``), with next-step autoreset.

    RLlib seeds env runner w with ``config.seed + w``, so the sub-envs of neighbouring runners (seeds s + w + i) would
    replay each other's episodes shifted by one; ``assign_seed_block`` (the ``on_environment_created`` callback) gives
    runner w the block ``seed + (w - 1) * num_envs + i`` (w = 0, the driver, when it samples itself) instead, and a
    seeded reset restarts that block: the run's sub-envs together play env seeds seed + j, as in the SB3 path."""

    def __init__(self, context: dict):
        native = gym.make_vec(
            portable_id(context["env"]),
            num_envs=context["num_envs"],
            vectorization_mode="vector_entry_point",
            **context["env_kwargs"],
        )
        super().__init__(native, context["seed"])
        self.run_seed = self.first_seed  # the run's first env seed; env runner w plays a block after it

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return super().reset(seed=None if seed is None else self.first_seed, options=options)


def assign_seed_block(env_runner, env, **_) -> None:
    """RLlib's ``on_environment_created`` callback (before the first reset): env runner w (1, 2, ...; 0 samples in
    the driver) plays the seed block ``seed + (w - 1) * num_envs`` (``RLlibEnv``)."""
    block = max((env_runner.worker_index or 0) - 1, 0)
    env.first_seed = check_seed(env.run_seed + block * env.num_envs, "the env runner's seed block", env.num_envs)
