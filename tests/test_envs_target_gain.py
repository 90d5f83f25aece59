"""The "target_gain" action mode: the agent sets the attractor's target and how hard it pulls (the goal's potential
times GAIN_RANGE ** a in [1/4, 4], ``presets.gained``). With the gain action at 0 it is the target mode exactly; a
stronger pull gets closer sooner. The "potential" mode adds the weight of the arms' posture term. Their
guarantee harness (the adversary pulling as hard as allowed toward targets inside obstacles and past the limits):
``test_envs_guarantees.py``."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import torchfabrics.envs as tfe
from torchfabrics.envs.core import GAIN_RANGE
from torchfabrics.train import load_config

IDS = sorted(tfe.ENVS)


@pytest.mark.parametrize("env_id", IDS)
def test_gain_zero_is_the_target_mode_and_a_stronger_pull_gets_closer_sooner(env_id):
    potential, gained = gym.make(env_id), gym.make(env_id, action_mode="target_gain")
    assert gained.action_space.shape == (potential.action_space.shape[0] + 1,) and GAIN_RANGE == 4.0
    assert "gain" in gained.unwrapped.task.fabric.inputs and "gain" not in potential.unwrapped.task.fabric.inputs
    check_env(gained.unwrapped, skip_render_check=True)
    rng = np.random.default_rng(0)
    potential.reset(seed=4)
    gained.reset(seed=4)
    for _ in range(8):  # gain action 0: the potential scaled by 4 ** 0 = 1, the same steps bit for bit
        a = rng.uniform(-1, 1, potential.action_space.shape).astype(np.float32)
        first, second = potential.step(a), gained.step(np.append(a, 0.0).astype(np.float32))
        assert np.array_equal(first[0], second[0]) and first[1] == second[1]
    distances = []
    for gain in (-1.0, 1.0):  # the target at the goal, pulled at 1/4 and at 4 times the attractor's gain
        gained.reset(seed=3)
        action = np.zeros(gained.action_space.shape, dtype=np.float32)
        action[-1] = gain
        for _ in range(10):
            *_, info = gained.step(action)
        distances.append(float(info["distance"]))
    assert distances[1] < 0.9 * distances[0], distances


ARMS = [env_id for env_id in IDS if "PointMass" not in env_id]


@pytest.mark.parametrize("env_id", ARMS)
def test_the_potential_mode_weights_the_posture_term(env_id):
    """``action_mode="potential"``: target, gain and the posture term's weight (its metric and forces times
    4 ** a[-1]; posture action 0: the target_gain mode bit for bit)."""
    gained, full = gym.make(env_id, action_mode="target_gain"), gym.make(env_id, action_mode="potential")
    task = full.unwrapped.task
    assert full.action_space.shape == (task.dim + 2,) and "posture" in task.fabric.inputs
    check_env(full.unwrapped, skip_render_check=True)
    rng = np.random.default_rng(1)
    gained.reset(seed=4)
    full.reset(seed=4)
    for _ in range(8):
        a = rng.uniform(-1, 1, gained.action_space.shape).astype(np.float32)
        first, second = gained.step(a), full.step(np.append(a, 0.0).astype(np.float32))
        assert np.array_equal(first[0], second[0]) and first[1] == second[1]


def test_a_heavier_posture_term_keeps_the_redundant_arm_nearer_its_ready_pose():
    """PandaReach-v0 (4 redundant joints), the target at the goal for 30 steps: with the posture term at 4 times its
    weight the arm ends nearer its ready pose than at 1/4 (measured: 0.62-0.74 times as far on these seeds)."""
    env = gym.make("torchfabrics/PandaReach-v0", action_mode="potential")
    ready = env.unwrapped.task.ready.numpy()
    for seed in range(3):
        off = []
        for weight in (-1.0, 1.0):
            env.reset(seed=seed)
            action = np.zeros(env.action_space.shape, dtype=np.float32)
            action[-1] = weight
            for _ in range(30):
                *_, info = env.step(action)
            off.append(float(np.linalg.norm(info["q"] - ready)))
        assert off[1] < 0.8 * off[0], (seed, off)


def test_the_potential_mode_needs_a_posture_term():
    with pytest.raises(ValueError, match="action_mode='potential' sets the weight of a posture term.*target_gain"):
        gym.make("torchfabrics/PointMass-v0", action_mode="potential")


def test_an_action_mode_is_checked_by_name_in_the_env_and_a_config():
    config = load_config("planar_arm_ppo", ["env_kwargs.action_mode=potential"])
    assert config.env_kwargs["action_mode"] == "potential"
    with pytest.raises(ValueError, match="action_mode must be one of"):
        gym.make("torchfabrics/PointMass-v0", action_mode="targets")
    with pytest.raises(ValueError, match="env_kwargs.action_mode must be one of"):
        load_config("point_mass_ppo", ["env_kwargs.action_mode=targets"])
