"""The env step in named parts: ``step`` is ``outcome(transition(...))`` and its parts agree with each other; the
scene sampler's draws are allocated by name; the envs expose their state read-only; the episode loop."""

import numpy as np
import pytest
import torch

from torchfabrics.envs import PlanarArmTask, PlanarArmVectorEnv, PointMassEnv, PointMassTask
from torchfabrics.envs.episodes import episode_steps, first_episodes
from torchfabrics.envs.harness import first_episode_success
from torchfabrics.envs.policies import greedy
from torchfabrics.envs.rng import Draws, episode_key, uniform


@pytest.mark.parametrize("task_class", [PointMassTask, PlanarArmTask])
def test_step_is_its_named_parts(task_class):
    task = task_class()
    state, _ = task.reset(torch.arange(16))
    action = torch.linspace(-1.5, 1.5, 16 * task.action_dim).view(16, -1)
    a, clipped = task.check_action(action, 16)
    transition = task.transition(state, a)
    result = task.step(state, action)
    new, obs, reward, terminated, info = result  # unpacks as before
    assert torch.equal(obs, result.observation) and torch.equal(new.q, transition.state.q)
    torch.testing.assert_close(obs, task.observation(new))  # the end effector passed on is the one observed
    measured = task.measure(new.q, new.scene)  # the last substep's measurement is part of the step's worst
    assert bool((transition.measurement.clearance <= measured.clearance).all())
    termination = task.termination(transition)
    assert torch.equal(terminated, termination.terminated)
    assert torch.equal(reward, task.reward(transition, termination))
    assert torch.equal(info["action_clipped"], clipped) and torch.equal(info["target"], transition.command.target)
    whole, fast = transition.whole, task.transition(state, a, fast=True)
    assert bool(whole.any())  # where every substep was taken whole, the fast path is the safe step
    assert torch.equal(fast.state.q[whole], transition.state.q[whole]) and torch.equal(fast.whole, whole)


def test_draws_are_allocated_by_name_in_order():
    keys = torch.arange(5)
    draws = Draws(first=(), pair=(2,), grid=(2, 3))
    assert draws.count == 9
    u, named = uniform(keys, 9, torch.float64), draws.draw(keys, torch.float64)
    assert torch.equal(named.first, u[:, 0]) and torch.equal(named.pair, u[:, 1:3])
    assert torch.equal(named.grid, u[:, 3:].view(5, 2, 3))
    with pytest.raises(ValueError, match="draw 'bad'"):
        Draws(bad=(0,))


def test_the_state_is_public_and_read_only():
    env = PointMassEnv()
    assert env.state is None
    env.reset(seed=0)
    assert env.state.q.shape == (1, 2)
    with pytest.raises(AttributeError):
        env.state = None


def test_first_episodes_are_the_vector_envs_first_episodes():
    """The core's episode loop meets the episodes a vector env seeded s gives its sub-envs, and stops once all end."""
    env = PlanarArmVectorEnv(num_envs=8)
    obs, _ = env.reset(seed=5)
    episodes = first_episodes(env.task, 5, 8, lambda state, obs: greedy(env.task, state), batch=3)
    np.testing.assert_array_equal(episodes.start.q.numpy(), env.state.q.numpy())
    success, trap = first_episode_success(env, greedy, seed=5)
    np.testing.assert_array_equal(success, episodes.success.numpy())
    np.testing.assert_array_equal(trap, episodes.start.scene.mask[:, 0].numpy())
    assert bool((episodes.steps[episodes.success] > 0).all()) and bool((episodes.steps[~episodes.success] == 0).all())
    keys = episode_key(torch.arange(5, 7), torch.zeros(2, dtype=torch.int64))
    steps = list(episode_steps(env.task, keys, lambda state, obs: torch.zeros(2, 2)))
    assert len(steps) <= env.task.config.max_episode_steps and not bool(steps[-1].ongoing.any())
