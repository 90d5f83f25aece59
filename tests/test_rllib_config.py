"""``engine: rllib`` in the config schema: what RLlib cannot run as SB3 would is refused by name, SB3's defaults
fill what a config leaves out, and the package works without Ray (a clear error names the extra)."""

import inspect
import re
import subprocess
import sys

import pytest
from stable_baselines3 import PPO

from torchfabrics.train.config import from_dict, load_config
from torchfabrics.train.rllib_algos import PPO_TRAINING

MINIMAL = {"env": "torchfabrics/PointMass-v0", "algo": "ppo", "total_steps": 1000, "engine": "rllib"}


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"engine": "tianshou"}, "engine must be one of ['sb3', 'rllib']"),
        ({"algo": "sac"}, "algo must be one of ['ppo'] with engine 'rllib'"),
        ({"hyperparams": {"target_kl": 0.02}}, "hyperparams.target_kl must be None"),
        ({"hyperparams": {"clip_range_vf": 0.2}}, "hyperparams.clip_range_vf must be None"),
        ({"hyperparams": {"normalize_advantage": False}}, "hyperparams.normalize_advantage must be True"),
        (
            {"num_envs": 16, "rllib": {"num_env_runners": 3}},
            "num_envs (16) must be a multiple of rllib.num_env_runners",
        ),
        ({"rllib": {"num_env_runners": -1}}, "rllib.num_env_runners must be >= 0"),
        ({"rllib": {"num_runners": 2}}, "'rllib.num_runners'"),
    ],
)
def test_what_rllib_cannot_run_is_refused_by_name(patch, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        from_dict({**MINIMAL, **patch})


def test_the_sb3_engine_keeps_its_own_options():
    config = from_dict({**MINIMAL, "engine": "sb3", "hyperparams": {"target_kl": 0.02}})
    assert config.engine == "sb3" and from_dict(config.to_dict()) == config


def test_the_portable_id_names_the_same_env():
    portable = from_dict({**MINIMAL, "env": "torchfabrics.envs:torchfabrics/PointMass-v0"})
    assert portable == from_dict(MINIMAL) and portable.env == "torchfabrics/PointMass-v0"


def test_the_rllib_config_is_planar_arm_ppo_on_another_engine():
    sb3, rllib = load_config("planar_arm_ppo"), load_config("planar_arm_ppo_rllib")
    same = ("env", "algo", "total_steps", "num_envs", "env_kwargs", "hyperparams", "policy_kwargs", "eval")
    assert all(getattr(sb3, k) == getattr(rllib, k) for k in same)
    assert (sb3.engine, rllib.engine) == ("sb3", "rllib")


def test_sb3_defaults_fill_what_the_config_leaves_out():
    pytest.importorskip("ray.rllib")
    from torchfabrics.train.rllib import algorithm_config

    config = algorithm_config(from_dict({**MINIMAL, "num_envs": 4}), env_seed=0)
    defaults = {name: p.default for name, p in inspect.signature(PPO.__init__).parameters.items()}
    for sb3, rllib in PPO_TRAINING.items():
        assert getattr(config, rllib) == defaults[sb3], (sb3, rllib)
    assert config.rollout_fragment_length == defaults["n_steps"]
    assert config.train_batch_size_per_learner == defaults["n_steps"] * 4  # one rollout of every sub-env
    assert not config.use_kl_loss and config.vf_clip_param == float("inf")  # SB3 has neither


def test_the_package_works_without_ray_and_names_the_extra(tmp_path):
    code = """
import sys
sys.modules["ray"] = None  # as if Ray were not installed
from torchfabrics.train import load_config, train
config = load_config("point_mass_ppo", ["engine=rllib", "total_steps=64"])
try:
    train(config, sys.argv[1], progress_bar=False)
except ImportError as error:
    print(error)
"""
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert "pip install 'torchfabrics[rllib]'" in done.stdout, done.stderr[-2000:]
