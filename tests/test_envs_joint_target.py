"""The "joint_target" action mode: the agent sets a configuration q* = mid + half a (the joint limits' middle and half
range) and the same fabric, its attractor and damping switch on q - q*, moves there: the same barriers, so no action
crosses a limit or enters an obstacle (the guarantee harness in ``test_envs_guarantees.py``, its adversary pressing
into the limits and sweeping the arm across its workspace), and a held target that the barriers do not block is
reached and held."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import torchfabrics.envs as tfe
from torchfabrics.train import GREEDY, evaluate


@pytest.mark.parametrize("env_id", sorted(tfe.ENVS))
def test_the_action_is_a_configuration_the_fabric_goes_to(env_id):
    env = gym.make(env_id, action_mode="joint_target")
    task = env.unwrapped.task
    assert env.action_space.shape == (task.n,)
    check_env(env.unwrapped, skip_render_check=True)
    mid, half = task.joint_range()
    a = torch.linspace(-0.2, 0.2, task.n, dtype=task.dtype)
    assert torch.equal(task.joint_target(a[None])[0], mid + half * a)
    top = task.joint_target(torch.ones(1, task.n, dtype=task.dtype))[0]  # a = 1: the upper limit (continuous: pi)
    assert torch.allclose(top, torch.where(torch.isfinite(task.upper), task.upper, torch.pi), rtol=0, atol=1e-6)
    env.reset(seed=0)
    scene = env.unwrapped.state.scene
    command = task.command(env.unwrapped.state, a[None])  # the fabric's goal is q*; the task's (reward, success) stays
    assert torch.equal(command.inputs["goal"], task.joint_target(a[None])) and torch.equal(command.target, scene.goal)


@pytest.mark.parametrize("env_id", ["torchfabrics/PointMass-v0", "torchfabrics/PlanarArm-v0"])
def test_a_held_free_target_is_reached_and_held(env_id):
    """Action 0 (the joint ranges' middle, free of the floor and the limits on these envs) held for 60 steps: the
    configuration ends within 1e-4 of it at rest (measured: 2.4e-7 rad / 1.2e-6 m), the task goal meanwhile ignored."""
    env = gym.make(env_id, action_mode="joint_target", dtype=torch.float64)
    env.reset(seed=1)
    task, zero = env.unwrapped.task, np.zeros(env.action_space.shape)
    for _ in range(60):
        *_, terminated, truncated, info = env.step(zero)
        if terminated or truncated:
            break
    mid, _ = task.joint_range()
    state = env.unwrapped.state
    assert float((state.q[0] - mid).abs().max()) < 1e-4 and float(state.qd.abs().max()) < 1e-3
    assert not (terminated or truncated) and not info["collision"]
    with pytest.raises(ValueError, match="needs a target action mode, not action_mode='joint_target'"):
        evaluate(GREEDY, env_id, {"action_mode": "joint_target"}, 1, 0)

