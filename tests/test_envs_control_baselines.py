"""The baseline action modes without a fabric (``envs.core``): "joint_pd", joint targets tracked by a saturated,
critically damped PD law, and "ee_delta", end-effector steps through damped least squares and the same law. They
are real controllers: a held free joint target is reached, the IK step lands where it aims to first order, and the
Jacobian it uses is the end effector's. That they violate under the harness (they have no barriers) is tested in
``test_envs_guarantees.py``."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import torchfabrics.envs as tfe
from torchfabrics.envs.core import BASELINE_MODES
from torchfabrics.envs.point_mass import PointMassTask

D = torch.float64


@pytest.mark.parametrize("mode", ["joint_pd", "ee_delta"])
@pytest.mark.parametrize("env_id", sorted(tfe.ENVS))
def test_the_baselines_are_valid_envs_with_their_action_spaces(env_id, mode):
    env = gym.make(env_id, action_mode=mode)
    task = env.unwrapped.task
    assert env.action_space.shape == ((task.n,) if mode == "joint_pd" else (task.dim,))
    check_env(env.unwrapped, skip_render_check=True)
    assert mode in BASELINE_MODES


def test_the_pd_law_is_critically_damped_and_saturated():
    task = PointMassTask(action_mode="joint_pd", dtype=D, pd_gain=16.0, accel_scale=4.0)
    target = torch.tensor([[0.5, -0.5], [3.0, 0.0]], dtype=D)
    q = torch.tensor([[0.4, -0.45], [-3.0, 0.0]], dtype=D)
    qd = torch.tensor([[0.1, 0.0], [0.0, 0.0]], dtype=D)
    qdd = task.pd_law(target)(q, qd)
    expected = 16.0 * (target[0] - q[0]) - 8.0 * qd[0]  # kd = 2 sqrt(16)
    assert torch.allclose(qdd[0], expected, rtol=0, atol=1e-12)
    assert torch.equal(qdd[1], torch.tensor([4.0, 0.0], dtype=D))  # 16 * 6 saturated at accel_scale


@pytest.mark.parametrize(("env_id", "action"), [("torchfabrics/PointMass-v0", (0.3, -0.2)),
                                                 ("torchfabrics/PlanarArm-v0", (0.0, 0.1, -0.1))])  # fmt: skip
def test_a_held_free_joint_target_is_reached(env_id, action):
    """Without circles, PointMass anywhere and PlanarArm near the middle of its joint ranges (free of the floor): the
    PD law holds q* within 1e-4 at rest after 8 s (no overshoot into anything on the way)."""
    env = gym.make(env_id, action_mode="joint_pd", dtype=D, max_episode_steps=1000)
    env.reset(seed=2, options={"centers": np.zeros((0, 2)), "radii": np.zeros(0)})  # no circles
    task, a = env.unwrapped.task, np.asarray(action)
    for _ in range(80):
        *_, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated)  # (the task's goal does not lie on these paths)
    state, goal = env.unwrapped.state, task.joint_target(torch.as_tensor(a, dtype=D)[None])
    assert float((state.q - goal).abs().max()) < 1e-4 and float(state.qd.abs().max()) < 1e-3


@pytest.mark.parametrize("env_id", ["torchfabrics/PlanarArm-v0", "torchfabrics/PandaReach-v0", "torchfabrics/Reach-v0"])
def test_the_ik_step_uses_the_end_effector_jacobian_and_lands_where_it_aims(env_id):
    env = gym.make(env_id, action_mode="ee_delta", dtype=D)
    env.reset(seed=4)
    task, state = env.unwrapped.task, env.unwrapped.state
    q = state.q
    ee, J = task.end_effector_jacobian(q)
    eps = 1e-6
    fd = torch.stack([(task.end_effector(q + eps * e) - task.end_effector(q - eps * e)) / (2 * eps)
                      for e in torch.eye(task.n, dtype=D)], -1)  # fmt: skip
    assert torch.allclose(J, fd, rtol=0, atol=1e-8)
    assert torch.equal(ee, task.end_effector(q))
    # a small step: the joint target's end effector lies within O(step^2) of x*, far nearer than the step itself
    a = torch.full((1, task.dim), 0.1, dtype=D)
    command = task.command(state, a)
    x_star = torch.maximum(torch.minimum(ee + task.config.ee_scale * a, task.workspace_hi), task.workspace_lo)
    assert torch.equal(command.target, x_star)
    pull = command.control(q, torch.zeros_like(q))  # kp (q* - q) where unsaturated
    assert float(pull.abs().max()) < task.config.accel_scale
    q_star = q + pull / task.config.pd_gain
    step = float((x_star - ee).norm())
    assert step > 0
    assert float((task.end_effector(q_star) - x_star).norm()) < 0.1 * step
