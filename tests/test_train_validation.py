"""Training configs are range-checked (issue 10, part 5): out-of-range hyperparameters, policy options and seeds
raise a ValueError naming the key; checkpoints are written atomically, and a corrupted checkpoint is named and
the run resumes from the previous good one. (Key names and types: tests/test_train_config.py.)"""

import json
import math
import re

import pytest
import torch
from stable_baselines3.common.vec_env import VecMonitor

import torchfabrics.train.callbacks as callbacks
from torchfabrics.envs.sb3 import make_sb3_env
from torchfabrics.train import load_config, train
from torchfabrics.train.algos import make_model
from torchfabrics.train.callbacks import (
    CHECKPOINT,
    PREVIOUS,
    STAGING,
    Clock,
    CorruptCheckpoint,
    load_state,
    save_checkpoint,
)
from torchfabrics.train.config import from_dict
from torchfabrics.train.training import resume

PPO = {"env": "torchfabrics/PointMass-v0", "algo": "ppo", "total_steps": 1000}
SAC = {**PPO, "algo": "sac"}
NAN, INF = math.nan, math.inf

# (base config, section, key, value)
BAD = [
    (PPO, "hyperparams", "gamma", 2.0),
    (PPO, "hyperparams", "gamma", 0.0),
    (PPO, "hyperparams", "gamma", NAN),
    (PPO, "hyperparams", "n_steps", 0),
    (PPO, "hyperparams", "learning_rate", INF),
    (PPO, "hyperparams", "learning_rate", 0.0),
    (PPO, "hyperparams", "learning_rate", -3e-4),
    (PPO, "hyperparams", "batch_size", 0),
    (PPO, "hyperparams", "n_epochs", 0),
    (PPO, "hyperparams", "gae_lambda", 1.5),
    (PPO, "hyperparams", "clip_range", 0.0),
    (PPO, "hyperparams", "clip_range_vf", -0.2),
    (PPO, "hyperparams", "ent_coef", -0.01),
    (PPO, "hyperparams", "vf_coef", NAN),
    (PPO, "hyperparams", "max_grad_norm", 0.0),
    (PPO, "hyperparams", "target_kl", 0.0),
    (PPO, "hyperparams", "sde_sample_freq", -2),
    (SAC, "hyperparams", "tau", 0.0),
    (SAC, "hyperparams", "tau", 1.5),
    (SAC, "hyperparams", "gamma", 1.01),
    (SAC, "hyperparams", "buffer_size", 0),
    (SAC, "hyperparams", "learning_starts", -1),
    (SAC, "hyperparams", "batch_size", -64),
    (SAC, "hyperparams", "train_freq", 0),
    (SAC, "hyperparams", "gradient_steps", 0),
    (SAC, "hyperparams", "gradient_steps", -2),
    (SAC, "hyperparams", "target_update_interval", 0),
    (SAC, "hyperparams", "ent_coef", "manual"),
    (SAC, "hyperparams", "ent_coef", "auto_-0.1"),
    (SAC, "hyperparams", "ent_coef", INF),
    (SAC, "hyperparams", "target_entropy", "auto_1"),
    (SAC, "hyperparams", "target_entropy", -INF),
    (PPO, "policy_kwargs", "log_std_init", NAN),
    (SAC, "policy_kwargs", "log_std_init", INF),
    (PPO, "policy_kwargs", "net_arch", [64, 0]),
    (PPO, "policy_kwargs", "activation", "gelu"),
    (SAC, "policy_kwargs", "n_critics", 0),
    (PPO, None, "seed", -1),
    (PPO, None, "seed", 2**50),  # env seeds seed * 2**20 + i would pass 2**63
    (PPO, "eval", "seed", 2**63),
    (PPO, "eval", "seed", -1),
]


@pytest.mark.parametrize(
    ("base", "section", "key", "value"),
    BAD,
    ids=[f"{b['algo']}-{s or ''}.{k}={v!r}" for b, s, k, v in BAD],
)
def test_out_of_range_values_raise_naming_the_key(base, section, key, value):
    data = {**base, **({key: value} if section is None else {section: {key: value}})}
    name = key if section is None else f"{section}.{key}"
    with pytest.raises(ValueError) as caught:
        from_dict(data)
    assert type(caught.value) is ValueError
    assert re.search(rf"\b{re.escape(name)}(\[\d+\])? must", str(caught.value)), str(caught.value)


@pytest.mark.parametrize(
    ("base", "hyperparams"),
    [
        (PPO, {"gamma": 1.0, "gae_lambda": 0.0, "ent_coef": 0.0, "sde_sample_freq": -1, "n_steps": 1}),
        (SAC, {"ent_coef": "auto", "target_entropy": "auto", "gradient_steps": -1, "learning_starts": 0}),
        (SAC, {"ent_coef": "auto_0.1", "tau": 1.0, "target_entropy": -2.0}),
    ],
)
def test_the_range_edges_are_accepted(base, hyperparams):
    config = from_dict({**base, "hyperparams": hyperparams, "policy_kwargs": {"net_arch": [], "log_std_init": -3}})
    assert config.hyperparams == hyperparams and config.policy_kwargs["log_std_init"] == -3.0


def test_env_config_range_errors_are_prefixed():
    with pytest.raises(ValueError, match=r"env_kwargs: damping_radius must be a finite number >= 0; got nan"):
        from_dict({**PPO, "env_kwargs": {"damping_radius": NAN}})


# checkpoints ----------------------------------------------------------------------------------------------
SMALL = ["num_envs=2", "hyperparams.n_steps=8", "hyperparams.batch_size=16", "hyperparams.n_epochs=1"]
SMALL += ["eval.episodes=2", "eval.final_episodes=2", "eval.every=0", "total_steps=64"]


@pytest.fixture(scope="module")
def agent():
    torch.set_num_threads(1)
    config = load_config("point_mass_ppo", SMALL)
    env = VecMonitor(make_sb3_env(config.env, config.num_envs, **config.env_kwargs))
    model = make_model(config.algo, env, config.hyperparams, config.policy_kwargs, config.seed)
    yield config, env, model
    env.close()


def checkpoints(model, run_dir, steps=(32, 48)):
    """Two checkpoints of ``model``: the previous one at steps[0] and the latest at steps[1]."""
    for s in steps:
        model.num_timesteps = s
        save_checkpoint(model, run_dir / CHECKPOINT, Clock(float(s), float(s)))
    return run_dir / CHECKPOINT, run_dir / PREVIOUS


def test_checkpoints_are_swapped_in_whole_and_keep_the_previous_one(agent, tmp_path, monkeypatch):
    _, _, model = agent
    latest, previous = checkpoints(model, tmp_path)
    assert load_state(latest)["steps"] == 48 and load_state(previous)["steps"] == 32
    assert not (tmp_path / STAGING).exists() and not list(latest.glob(".*.tmp"))

    def crash(path, text):
        raise OSError("disk full (injected)")

    monkeypatch.setattr(callbacks, "write_atomic", crash)  # dies after model.zip, before state.json and the swap
    model.num_timesteps = 64
    with pytest.raises(OSError, match="injected"):
        save_checkpoint(model, latest, Clock())
    assert load_state(latest)["steps"] == 48 and load_state(previous)["steps"] == 32  # untouched by the crash
    assert load_state(tmp_path / STAGING) is None  # the incomplete one is ignored (and replaced by the next save)


@pytest.mark.parametrize(
    ("damage", "name"),
    [
        (lambda folder: (folder / "state.json").write_text('{"steps": 4'), "state.json"),
        (lambda folder: (folder / "state.json").write_text('{"steps": -4, "wall_s": 1, "cpu_s": 1}'), "state.json"),
        (lambda folder: (folder / "state.json").write_text("[48]"), "state.json"),
        (lambda folder: (folder / "model.zip").write_bytes((folder / "model.zip").read_bytes()[:100]), "model.zip"),
        (lambda folder: (folder / "model.zip").write_bytes(b"not a zip"), "model.zip"),
    ],
    ids=["truncated-json", "negative-steps", "not-an-object", "truncated-zip", "garbage-zip"],
)
def test_a_corrupted_checkpoint_is_named_and_the_previous_one_used(agent, tmp_path, caplog, damage, name):
    config, env, model = agent
    latest, previous = checkpoints(model, tmp_path)
    damage(latest)
    with caplog.at_level("WARNING"):
        resumed, state, folder = resume(config, tmp_path, env)
    assert folder == previous and state["steps"] == 32 and resumed.num_timesteps == 32
    assert str(latest / name) in caplog.text or (name == "model.zip" and str(latest) in caplog.text)
    damage(previous)  # both corrupted: an error naming both files, no silent fresh start
    with pytest.raises(CorruptCheckpoint, match="no readable checkpoint") as caught:
        resume(config, tmp_path, env)
    assert str(latest) in str(caught.value) and str(previous) in str(caught.value)
    assert isinstance(caught.value, ValueError)


def test_a_state_that_disagrees_with_the_model_is_corrupted(agent, tmp_path, caplog):
    config, env, model = agent
    latest, previous = checkpoints(model, tmp_path)
    (latest / "state.json").write_text(json.dumps({"steps": 40, "wall_s": 1.0, "cpu_s": 1.0}))
    with caplog.at_level("WARNING"):
        _, state, folder = resume(config, tmp_path, env)
    assert folder == previous and "model.zip holds 48 steps, state.json 40" in caplog.text


def test_training_resumes_from_the_previous_checkpoint_when_the_latest_is_corrupted(agent, tmp_path, caplog):
    config, _, model = agent
    latest, previous = checkpoints(model, tmp_path, steps=(32, 48))
    (latest / "model.zip").write_bytes(b"\0" * 64)
    with caplog.at_level("INFO"):
        summary = train(config, tmp_path, progress_bar=False)
    assert f"corrupted checkpoint file {latest / 'model.zip'}" in caplog.text
    assert f"resuming at 32 steps from {previous}" in caplog.text
    assert summary["steps"] == config.total_steps
    json.loads((tmp_path / "summary.json").read_text())
    (tmp_path / "summary.json").write_text("{")
    with pytest.raises(ValueError, match=re.escape(f"corrupted run file {tmp_path / 'summary.json'}")):
        train(config, tmp_path, progress_bar=False)
