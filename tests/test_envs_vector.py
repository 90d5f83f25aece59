"""The native vector env equals N single envs run with the same seeds and actions (autoresets included),
and its per-env step counters, autoreset and seeding behave as documented."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import torchfabrics.envs as tfe
import torchfabrics.integrate as tfi
from torchfabrics.envs.core import REDRAWS

IDS = sorted(tfe.ENVS)


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_equals_single_envs(env_id):
    """float64, 4 envs, 60 steps with max_episode_steps=25: every env truncates and autoresets twice."""
    N, T, seed = 4, 60, 7
    vec = gym.make_vec(env_id, num_envs=N, dtype=torch.float64, max_episode_steps=25)
    singles = [gym.make(env_id, dtype=torch.float64, max_episode_steps=25) for _ in range(N)]
    obs_v, _ = vec.reset(seed=seed)
    obs_s = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)  # same scenes: same counter-based draws
    actions = np.random.default_rng(0).uniform(-1, 1, (T, *vec.action_space.shape))
    ends = 0
    for t in range(T):
        obs_v, rew_v, term_v, trunc_v, info_v = vec.step(actions[t])
        for i, env in enumerate(singles):
            obs, rew, term, trunc, info = env.step(actions[t, i])
            assert (term, trunc) == (term_v[i], trunc_v[i])
            if term or trunc:
                np.testing.assert_allclose(info_v["final_obs"][i], obs, rtol=0, atol=1e-9)
                obs, _ = env.reset()
                ends += 1
            # batched and single-row float64 kernels may round differently: 1e-9 after 60 steps
            np.testing.assert_allclose(obs_v[i], obs, rtol=0, atol=1e-9)
            np.testing.assert_allclose(rew_v[i], rew, rtol=0, atol=1e-9)
            np.testing.assert_allclose(info_v["q"][i], info["q"], rtol=0, atol=1e-9)
    assert ends >= 2 * N


@pytest.mark.parametrize("env_id", IDS)
def test_step_counters_and_same_step_autoreset(env_id):
    vec = gym.make_vec(env_id, num_envs=3, max_episode_steps=4)
    vec.reset(seed=0)
    for t in range(1, 9):
        obs, _, terminated, truncated, info = vec.step(np.zeros(vec.action_space.shape))
        if t % 4 == 0:
            assert (truncated | terminated).all()
            assert info["_final_obs"].all() and info["final_obs"].shape == obs.shape
            assert not np.allclose(info["final_obs"], obs)  # the returned obs is the next episode's first
        else:
            assert not truncated.any() and "final_obs" not in info


@pytest.mark.parametrize("env_id", IDS)
def test_seeding_reproduces_episodes_and_options_fix_the_scene(env_id):
    env = gym.make(env_id)
    first = [env.reset(seed=3)[0] for _ in range(2)]
    np.testing.assert_array_equal(*first)
    nxt = env.reset()[0]
    assert not np.array_equal(first[0], nxt)  # the next episode has a new scene
    np.testing.assert_array_equal(env.reset(seed=3)[0], first[0])
    task = env.unwrapped.task
    d = task.dim  # 2-D points, or 3-D (Panda) by repeating them
    goal, radii = np.resize([0.5, 1.0], d), [0.3, 0.25]
    centers = np.stack([np.resize([-1.5, 2.0], d), np.resize([2.0, 2.0], d)])
    env.reset(seed=4, options={"goal": goal, "centers": centers, "radii": radii})
    scene = env.unwrapped.state.scene
    np.testing.assert_allclose(scene.goal[0].numpy(), goal, atol=1e-6)
    assert scene.mask[0].tolist() == [True, True] + [False] * (task.num_obstacles - 2)
    np.testing.assert_allclose(scene.radii[0, :2].numpy(), radii, atol=1e-6)


def test_a_colliding_draw_is_drawn_again_and_autoreset_never_wedges(monkeypatch):
    """A sampler whose starts are outside the limits whenever x > 0 (about half the draws): resets and autoresets
    draw those rows again with new keys and go on; a sampler that never gives a free start raises, naming the
    draws."""
    vec = gym.make_vec("torchfabrics/PointMass-v0", num_envs=8, max_episode_steps=3)
    task = vec.unwrapped.task
    original = task.sample

    def sample(u):
        q, scene = original(u)
        return torch.where(q[:, :1] > 0, task.upper + 1.0, q), scene

    monkeypatch.setattr(task, "sample", sample)
    vec.reset(seed=3)
    for _ in range(30):  # 10 autoresets of every env
        vec.step(np.zeros((8, 2)))
        assert bool((task.limit_margin(vec.unwrapped.state.q) > 0).all())
    monkeypatch.setattr(task, "sample", lambda u: (original(u)[0] + 100.0, original(u)[1]))
    with pytest.raises(ValueError, match=rf"after {REDRAWS} draws \(the scene sampler leaves no free start\)"):
        vec.reset(seed=4)


def test_a_row_held_where_it_is_is_frozen_even_after_accepted_substeps():
    """Explicit Euler 1e-4 from a limit with the env's rest potential: each step accepts a few substeps (the first
    from rest raises He by 1/2 h^2 |qdd|^2 before q moves) and stalls having moved q by ~1e-18: frozen, the episode
    truncated (it had stalled every step with 6 substeps, never ending). Semi-implicit Euler gets away."""
    for method, frozen in (("euler", True), ("semi_implicit", False)):
        env = gym.make("torchfabrics/PointMass-v0", dtype=torch.float64, method=method)
        task = env.unwrapped.task
        q = (task.lower + task.upper) / 2
        q[0] = task.lower[0] + 1e-4
        env.reset(seed=0, options={"q": q.tolist()})
        *_, terminated, truncated, info = env.step(np.zeros(2))
        assert bool(info["stalled"]) and bool(info["frozen"]) == frozen and truncated == frozen and not terminated
        assert info["substeps"] > 0


@pytest.mark.parametrize("offset", [1e-4, 1e-6])
def test_a_start_next_to_a_limit_moves_away_and_a_stall_ends_the_episode(offset):
    """PointMass-v0 at rest ``offset`` from its lower x limit: the default safe step gets it away (it froze there with
    16 halvings: every step stalled, 0 substeps); a safe step allowed one proposal freezes, and that step truncates."""
    env = gym.make("torchfabrics/PointMass-v0", dtype=torch.float64)
    task = env.unwrapped.task
    q = (task.lower + task.upper) / 2
    q[0] = task.lower[0] + offset
    env.reset(seed=0, options={"q": q.tolist()})
    for _ in range(5):  # the first steps may stall after many substeps (getting away): never frozen, never ended
        *_, terminated, truncated, info = env.step(np.zeros(2))
        assert info["substeps"] > 0 and not info["frozen"] and not truncated
    assert float(task.limit_margin(env.unwrapped.state.q)) > 0.01 and not info["stalled"]
    task.safety = tfi.Safety(max_halvings=1, max_proposals=1)
    env.reset(seed=0, options={"q": q.tolist()})
    *_, terminated, truncated, info = env.step(np.zeros(2))
    assert info["frozen"] and info["stalled"] and truncated and not terminated
    vec = gym.make_vec("torchfabrics/PointMass-v0", num_envs=2, dtype=torch.float64)
    vec.unwrapped.task.safety = tfi.Safety(max_halvings=1, max_proposals=1)
    vec.reset(seed=0, options={"q": q.tolist()})
    *_, terminated, truncated, info = vec.step(np.zeros((2, 2)))
    assert info["frozen"].all() and truncated.all() and not terminated.any()
