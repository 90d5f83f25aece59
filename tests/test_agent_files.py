"""Run directories cannot run code (``train/agent_files.py``): agents come back as tensors only, replay buffers as
numpy arrays; a payload planted in ``model.zip`` runs under SB3's own ``load`` and not under ours."""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from torchfabrics.envs.sb3 import make_sb3_env
from torchfabrics.train import load_agent, load_config
from torchfabrics.train.agent_files import read_replay_buffer, write_replay_buffer
from torchfabrics.train.algos import make_model

PPO_SMALL = ["num_envs=2", "hyperparams.n_steps=8", "hyperparams.batch_size=16", "hyperparams.n_epochs=1"]
SAC_SMALL = ["num_envs=2", "hyperparams.buffer_size=100", "hyperparams.learning_starts=8", "hyperparams.batch_size=8"]


class Plant:
    """Unpickling this touches ``marker``: the stand-in for a stranger's code."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return Path.touch, (Path(self.marker),)


def trained(name: str, overrides: list[str], steps: int):
    torch.set_num_threads(1)
    config = load_config(name, overrides)
    env = VecMonitor(make_sb3_env(config.env, config.num_envs, **config.env_kwargs))
    model = make_model(config.algo, env, config.hyperparams, config.policy_kwargs, config.seed)
    model.learn(steps)
    return config, env, model


@pytest.fixture(scope="module")
def ppo():
    config, env, model = trained("point_mass_ppo", PPO_SMALL, 32)
    yield config, model
    env.close()


def plant(path: Path, marker: Path) -> None:
    """Rewrite ``path``'s ``data`` so that its observation space unpickles ``Plant(marker)``."""
    with zipfile.ZipFile(path) as archive:
        files = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(files["data"])
    data["observation_space"][":serialized:"] = base64.b64encode(pickle.dumps(Plant(str(marker)))).decode()
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in files.items():
            archive.writestr(name, content)


def test_a_planted_payload_runs_under_sb3_load_and_not_under_load_agent(ppo, tmp_path):
    config, model = ppo
    path, marker = tmp_path / "model.zip", tmp_path / "pwned"
    model.save(path)
    plant(path, marker)
    loaded = load_agent(config, path)
    assert not marker.exists()
    for name, value in model.policy.state_dict().items():  # the weights came back all the same
        assert torch.equal(loaded.policy.state_dict()[name], value), name
    assert loaded.num_timesteps == model.num_timesteps
    try:  # the control: the payload is real (SB3 unpickles it; it may then fail to use the result)
        PPO.load(path, device="cpu")
    except Exception:
        pass
    assert marker.exists()


def test_a_missing_or_foreign_agent_file_is_named(ppo, tmp_path):
    config, model = ppo
    with pytest.raises(FileNotFoundError, match=r"no agent file .*model\.zip$"):
        load_agent(config, tmp_path / "model.zip")
    (tmp_path / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="model.zip is not a ppo agent of this config"):
        load_agent(config, tmp_path / "model.zip")
    wider = load_config("point_mass_ppo", PPO_SMALL + ["policy_kwargs.net_arch=[8]"])
    model.save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match="is not a ppo agent of this config: RuntimeError"):
        load_agent(wider, tmp_path / "model.zip")


def test_the_replay_buffer_round_trips_as_arrays_and_refuses_pickles(tmp_path):
    config, env, model = trained("point_mass_sac", SAC_SMALL, 64)
    path = tmp_path / "replay_buffer.npz"
    write_replay_buffer(model, path)
    fresh = make_model(config.algo, env, config.hyperparams, config.policy_kwargs, config.seed)
    read_replay_buffer(fresh, path)
    old, new = model.replay_buffer, fresh.replay_buffer
    assert new.pos == old.pos and new.full == old.full and new.size() == old.size() > 0
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        assert np.array_equal(getattr(new, name), getattr(old, name)), name
    arrays = dict(np.load(path))
    np.savez(path, **{**arrays, "rewards": np.array([Plant(str(tmp_path / "pwned"))], dtype=object)})
    with pytest.raises(ValueError, match="allow_pickle"):
        read_replay_buffer(fresh, path)
    assert not (tmp_path / "pwned").exists()
    np.savez(path, **{**arrays, "actions": arrays["actions"][:10]})
    with pytest.raises(ValueError, match=r"replay_buffer.npz: actions must be float32 of shape \(50, 2, 2\)"):
        read_replay_buffer(fresh, path)
    env.close()
