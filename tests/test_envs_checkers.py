"""Gymnasium's and SB3's env checkers pass for every registered id, and every action mode constructs,
steps and renders."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import torchfabrics.envs as tfe
from torchfabrics.envs.core import ACTION_MODES

IDS = sorted(tfe.ENVS)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_env_checker(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings count as failures
        check_env(gym.make(env_id, render_mode="rgb_array").unwrapped, skip_render_check=False)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_env_checker(env_id):
    sb3_check_env(gym.make(env_id), warn=True, skip_render_check=True)


# every mode on every env; "potential" on the arms (a point has no posture term: refused, test_envs_target_gain.py)
MODES = [(env_id, mode) for env_id in IDS for mode in ACTION_MODES if mode != "potential" or "PointMass" not in env_id]


@pytest.mark.parametrize(("env_id", "mode"), MODES)
def test_every_mode_constructs_and_steps(env_id, mode):
    env = gym.make(env_id, action_mode=mode)
    obs, _ = env.reset(seed=0)
    n, d = env.unwrapped.task.n, env.unwrapped.task.dim
    dims = {"target": d, "target_gain": d + 1, "potential": d + 2, "ee_delta": d}  # the joint modes: n
    assert env.action_space.shape == (dims.get(mode, n),)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert -6.0 <= reward <= 5.0  # the documented reward bounds
    for key in ("q", "qd", "success", "collision", "joint_limit_violation", "min_clearance", "energy"):
        assert key in info
    assert info["q"].shape == (n,) and np.isfinite(info["energy"])


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not blank: obstacles, goal and robot are drawn
    vec = gym.make_vec(env_id, num_envs=2, render_mode="rgb_array")
    vec.reset(seed=0)
    assert len(vec.render()) == 2


@pytest.mark.parametrize("env_id", IDS)
def test_float64_mode(env_id):
    env = gym.make(env_id, dtype=torch.float64)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float64 and env.observation_space.dtype == np.float64
    assert env.step(np.zeros(env.action_space.shape))[0].dtype == np.float64
