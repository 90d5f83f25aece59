"""The env RLlib samples (``train/rllib_env.py``): next-step autoreset that replays the native env's episodes
transition for transition, and disjoint seed blocks per env runner (no Ray needed)."""

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

from torchfabrics.train.rllib_env import NextStepVectorEnv, RLlibEnv, assign_seed_block

ENV = "torchfabrics/PointMass-v0"
N, LIMIT = 8, 15
QUICK = {"max_episode_steps": LIMIT, "success_radius": 1.5, "hold_steps": 1}  # episodes that end both ways


def policy(obs):
    return 0.2 * np.tanh(3 * obs[:, :2])  # deterministic in the observation


def native_episodes(steps: int) -> list[list]:
    """Per sub-env, its finished episodes as (obs, reward, next obs, terminated, truncated) transitions."""
    env = gym.make_vec(ENV, num_envs=N, **QUICK)
    obs, _ = env.reset(seed=5)
    rows = [[[]] for _ in range(N)]
    for _ in range(steps):
        nxt, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated | truncated
        last = np.where(done[:, None], info["final_obs"], nxt) if done.any() else nxt
        for i in range(N):
            rows[i][-1].append((obs[i], reward[i], last[i], terminated[i], truncated[i]))
            if done[i]:
                rows[i].append([])
        obs = nxt
    return [row[:-1] for row in rows]


def next_step_episodes(steps: int) -> tuple[list[list], int]:
    """The same from ``NextStepVectorEnv``, checking that a step after an episode's end only resets."""
    env = NextStepVectorEnv(gym.make_vec(ENV, num_envs=N, **QUICK))
    obs, _ = env.reset(seed=5)
    rows, ended, resets = [[[]] for _ in range(N)], np.zeros(N, bool), 0
    for _ in range(steps):
        nxt, reward, terminated, truncated, info = env.step(policy(obs))
        assert info == {}
        for i in range(N):
            if ended[i]:  # the reset step: the next episode's first observation, nothing else
                assert (reward[i], terminated[i], truncated[i]) == (0.0, False, False)
                rows[i].append([])
                resets += 1
            else:
                rows[i][-1].append((obs[i], reward[i], nxt[i], terminated[i], truncated[i]))
        ended, obs = terminated | truncated, nxt
    return [[episode for episode in row if episode and (episode[-1][3] or episode[-1][4])] for row in rows], resets


def test_next_step_autoreset_replays_the_native_episodes_exactly():
    native, (ours, resets) = native_episodes(60), next_step_episodes(70)
    assert resets > N  # the sub-envs ended several episodes each
    endings = [episode[-1][3] for row in native for episode in row]
    assert any(endings) and not all(endings)  # terminated and truncated episodes both occur
    for i in range(N):
        assert len(ours[i]) >= 3
        for mine, theirs in zip(ours[i], native[i], strict=False):
            assert len(mine) == len(theirs)
            for a, b in zip(mine, theirs, strict=True):
                assert np.array_equal(a[0], b[0]) and a[1] == b[1] and np.array_equal(a[2], b[2])
                assert (a[3], a[4]) == (b[3], b[4])


def test_env_runners_get_disjoint_seed_blocks_and_keep_them_across_resets():
    context = {"env": ENV, "env_kwargs": {}, "seed": 1000, "num_envs": 4}
    firsts = {}
    for runner in (0, 1, 2, 3):
        env = RLlibEnv(context)
        assign_seed_block(SimpleNamespace(worker_index=runner), env)
        assign_seed_block(SimpleNamespace(worker_index=runner), env)  # a re-created env gets the same block
        obs, _ = env.reset(seed=1000 + runner)  # RLlib's seed for runner w: config.seed + w
        again, _ = env.reset(seed=7)
        assert np.array_equal(obs, again)  # a seeded reset restarts the block, whatever the seed
        firsts[runner] = obs
    assert np.array_equal(firsts[0], firsts[1])  # the driver samples alone when there are no runners
    blocks = [set(map(bytes, firsts[w])) for w in (1, 2, 3)]
    assert all(len(b) == 4 for b in blocks) and len(set.union(*blocks)) == 12  # 3 blocks of 4 distinct starts
    native, _ = gym.make_vec(ENV, num_envs=12).reset(seed=1000)
    assert np.array_equal(np.concatenate([firsts[w] for w in (1, 2, 3)]), native)  # together: env seeds 1000 + j


def test_next_step_env_checks_its_input():
    with pytest.raises(TypeError, match="FabricVectorEnv"):
        NextStepVectorEnv(gym.make_vec(ENV, num_envs=2, vectorization_mode="sync"))
    env = NextStepVectorEnv(gym.make_vec(ENV, num_envs=2))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="first_seed"):
        NextStepVectorEnv(gym.make_vec(ENV, num_envs=2), first_seed=-1)
