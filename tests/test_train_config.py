"""Run configs: every shipped config loads and round-trips; unknown keys and wrong types are rejected with
a message naming the key; overrides and ``base`` merge as documented."""

import re

import pytest
import yaml

from torchfabrics.train.config import CONFIG_DIR, config_path, from_dict, load_config, parse_override

SHIPPED = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
MINIMAL = {"env": "torchfabrics/PointMass-v0", "algo": "ppo", "total_steps": 1000}


def write(tmp_path, data, name="run"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_configs_load_and_round_trip(name):
    if "panda" in name:
        pytest.importorskip("torchfabrics.envs.panda_reach")
    config = load_config(name)
    assert config.name == (name if config.env != "torchfabrics/Reach-v0" else f"{name}-ur5_like")
    assert from_dict(config.to_dict()) == config  # what train() saves reads back equal


def test_a_reach_run_is_named_after_its_robot():
    """``reach_ppo`` trains any robot; its runs are named after it (so two robots' runs never share a folder), unless
    the config names the run."""
    iiwa = "tests/data/iiwa_like_description/urdf/iiwa_like.urdf"
    assert load_config("reach_ppo", [f"env_kwargs.urdf={iiwa}"]).name == "reach_ppo-iiwa_like"
    assert load_config("reach_ppo", ["env_kwargs.urdf=ur5_like"]).name == "reach_ppo-ur5_like"
    assert load_config("reach_ppo", [f"env_kwargs.urdf={iiwa}", "name=mine"]).name == "mine"


def test_the_default_configs_exist():
    assert {"planar_arm_ppo", "planar_arm_ppo_acceleration", "point_mass_ppo", "point_mass_sac"} <= set(SHIPPED)


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"totl_steps": 5}, "totl_steps"),
        ({"hyperparams": {"n_step": 5}}, "hyperparams.n_step"),
        ({"env_kwargs": {"trap_fraktion": 1.0}}, "env_kwargs.trap_fraktion"),
        ({"policy_kwargs": {"net": [8]}}, "policy_kwargs.net"),
        ({"eval": {"every_steps": 5}}, "eval.every_steps"),
        ({"hyperparams": {"buffer_size": 10}}, "hyperparams.buffer_size"),  # a SAC argument in a PPO config
    ],
)
def test_unknown_keys_are_rejected_by_name(patch, key):
    with pytest.raises(ValueError, match=re.escape(repr(key))):
        from_dict({**MINIMAL, **patch})


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"total_steps": "many"}, "total_steps"),
        ({"total_steps": 1.5}, "total_steps"),
        ({"seed": True}, "seed"),  # a bool is not an int
        ({"hyperparams": {"learning_rate": "3e-4"}}, "hyperparams.learning_rate"),
        ({"hyperparams": {"n_steps": 32.0}}, "hyperparams.n_steps"),
        ({"hyperparams": {"normalize_advantage": 1}}, "hyperparams.normalize_advantage"),
        ({"env_kwargs": {"trap_fraction": "half"}}, "env_kwargs.trap_fraction"),
        ({"env_kwargs": {"trap_distance": [1.0]}}, "env_kwargs.trap_distance"),
        ({"policy_kwargs": {"net_arch": [64, "wide"]}}, "policy_kwargs.net_arch[1]"),
        ({"eval": {"episodes": [10]}}, "eval.episodes"),
        ({"env_kwargs": []}, "env_kwargs"),
    ],
)
def test_wrong_types_are_rejected_by_name(patch, key):
    with pytest.raises(TypeError, match=re.escape(key)):
        from_dict({**MINIMAL, **patch})


def test_yaml_float_hint():
    with pytest.raises(TypeError, match=r"write 3\.0e-4"):
        from_dict({**MINIMAL, "hyperparams": {"learning_rate": yaml.safe_load("3e-4")}})


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"env": "torchfabrics/Nope-v0"}, "env must be one of"),
        ({"algo": "dqn"}, "algo must be one of"),
        ({"num_envs": 0}, "num_envs must be >= 1"),
        ({"eval": {"every": -1}}, "eval.every must be >= 0"),
        ({"env_kwargs": {"action_mode": "torque"}}, "env_kwargs.action_mode must be one of"),
        ({"env_kwargs": {"trap_fraction": 2.0}}, "env_kwargs: trap_fraction must be in [0, 1]"),  # the env's check
    ],
)
def test_bad_values_are_rejected(patch, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        from_dict({**MINIMAL, **patch})


def test_env_kwargs_may_ask_for_the_compiled_step_with_a_bool():
    assert from_dict({**MINIMAL, "env_kwargs": {"compile": True}}).env_kwargs == {"compile": True}
    with pytest.raises(TypeError, match="compile"):
        from_dict({**MINIMAL, "env_kwargs": {"compile": "yes"}})


def test_missing_keys_are_named():
    with pytest.raises(ValueError, match=r"missing config key\(s\) \['total_steps'\]"):
        from_dict({"env": "torchfabrics/PointMass-v0", "algo": "ppo"})


def test_types_are_normalised():
    config = from_dict({**MINIMAL, "env_kwargs": {"trap_distance": [1, 2]}, "hyperparams": {"gamma": 1}})
    assert config.env_kwargs["trap_distance"] == (1.0, 2.0) and config.hyperparams["gamma"] == 1.0
    assert isinstance(config.hyperparams["gamma"], float)


def test_overrides_and_base(tmp_path):
    write(tmp_path, {**MINIMAL, "hyperparams": {"n_steps": 64, "gamma": 0.9}, "eval": {"episodes": 7}}, "parent")
    child = write(tmp_path, {"base": "parent", "hyperparams": {"gamma": 0.95}}, "child")
    config = load_config(child, ["hyperparams.n_steps=32", "seed=3", "env_kwargs.trap_fraction=1.0"])
    assert config.name == "child" and config.seed == 3 and config.eval.episodes == 7
    assert config.hyperparams == {"n_steps": 32, "gamma": 0.95}  # deep merge: the override and the child win
    assert config.env_kwargs == {"trap_fraction": 1.0}
    with pytest.raises(ValueError, match="'hyperparams.n_stepz'"):
        load_config(child, ["hyperparams.n_stepz=32"])
    with pytest.raises(ValueError, match="key=value"):
        parse_override("seed")
    cycle = write(tmp_path, {"base": "cycle"}, "cycle")
    with pytest.raises(ValueError, match="cycle"):
        load_config(cycle)


def test_the_acceleration_baseline_shares_the_default_budget():
    potential, acceleration = load_config("planar_arm_ppo"), load_config("planar_arm_ppo_acceleration")
    assert acceleration.env_kwargs["action_mode"] == "acceleration"
    assert potential.env_kwargs["action_mode"] == "target"
    same = ("env", "algo", "total_steps", "num_envs", "hyperparams", "policy_kwargs", "eval")
    assert all(getattr(potential, k) == getattr(acceleration, k) for k in same)


def test_unknown_config_names_list_the_shipped_ones():
    with pytest.raises(ValueError, match="planar_arm_ppo"):
        config_path("no_such_config")
