"""The SB3 VecEnv adapter: same-step reset with terminal_observation / TimeLimit.truncated, and PPO and SAC
train on it."""

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import VecMonitor

import torchfabrics.envs as tfe
from torchfabrics.envs.sb3 import SB3VecEnv, make_sb3_env

IDS = sorted(tfe.ENVS)


@pytest.mark.parametrize("env_id", IDS)
def test_adapter_reports_episode_ends_like_sb3(env_id):
    env = make_sb3_env(env_id, num_envs=3, max_episode_steps=5)
    env.seed(2)
    obs = env.reset()
    assert obs.shape == (3, *env.observation_space.shape)
    for t in range(1, 11):
        env.step_async(np.zeros((3, *env.action_space.shape), np.float32))
        obs, rewards, dones, infos = env.step_wait()
        assert rewards.dtype == np.float32 and len(infos) == 3
        if t % 5 == 0:  # every env truncates: SB3 bootstraps from terminal_observation
            assert dones.all()
            for info in infos:
                assert info["TimeLimit.truncated"] and not info["is_success"]
                assert info["terminal_observation"].shape == obs.shape[1:]
                assert not np.allclose(info["terminal_observation"], obs[0])
        else:
            assert not dones.any() and all("terminal_observation" not in info for info in infos)
    with pytest.raises(TypeError, match="FabricVectorEnv"):
        SB3VecEnv(object())


def test_seeded_adapter_matches_the_vector_env():
    env = make_sb3_env("torchfabrics/PointMass-v0", num_envs=2)
    env.seed(9)
    vec = env.env.__class__(num_envs=2)
    np.testing.assert_array_equal(env.reset(), vec.reset(seed=9)[0])


@pytest.mark.parametrize("env_id", IDS)
def test_ppo_and_sac_train(env_id):
    env = VecMonitor(make_sb3_env(env_id, num_envs=4, max_episode_steps=20))
    ppo = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, device="cpu", seed=0)
    ppo.learn(256)
    assert ppo.num_timesteps >= 256 and len(ppo.ep_info_buffer) > 0  # episodes ended and were logged
    sac = SAC("MlpPolicy", make_sb3_env(env_id, num_envs=2), learning_starts=32, device="cpu", seed=0)
    sac.learn(96)
    assert sac.num_timesteps >= 96 and sac.replay_buffer.size() > 0
    action, _ = sac.predict(env.reset(), deterministic=True)
    assert action.shape == (4, *env.action_space.shape) and np.all(np.abs(action) <= 1)
