"""The "target_gain" action mode: the agent sets the attractor's target and how hard it pulls (the goal's potential
times GAIN_RANGE ** a in [1/4, 4], ``presets.gained``). With the gain action at 0 it is the target mode exactly; a
stronger pull gets closer sooner. Its guarantee harness (the adversary pulling as hard as allowed toward targets
inside obstacles and past the limits): ``test_envs_guarantees.py``."""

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


def test_the_renamed_potential_mode_warns_and_is_the_target_mode():
    """``action_mode="potential"`` (the target mode's old name) still makes the target mode, with a FutureWarning,
    in the env and in a training config (stored under the new name); an unknown mode is refused by name."""
    with pytest.warns(FutureWarning, match="'target'"):
        old = gym.make("torchfabrics/PointMass-v0", action_mode="potential")
    new = gym.make("torchfabrics/PointMass-v0")
    assert old.unwrapped.task.action_mode == new.unwrapped.task.action_mode == "target"
    assert old.action_space == new.action_space
    a = np.linspace(-1, 1, 2, dtype=np.float32)
    assert np.array_equal(old.reset(seed=3)[0], new.reset(seed=3)[0])
    assert np.array_equal(old.step(a)[0], new.step(a)[0])
    with pytest.warns(FutureWarning, match="env_kwargs.action_mode"):
        config = load_config("point_mass_ppo", ["env_kwargs.action_mode=potential"])
    assert config.env_kwargs["action_mode"] == "target"
    with pytest.raises(ValueError, match="action_mode must be one of"):
        gym.make("torchfabrics/PointMass-v0", action_mode="targets")
