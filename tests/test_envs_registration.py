"""Registration: every torchfabrics id makes a single env and (through vector_entry_point) the native vector
env, from any working directory after the one install."""

import subprocess
import sys

import gymnasium as gym
import pytest
from gymnasium.vector import AutoresetMode

import torchfabrics.envs as tfe
from torchfabrics.envs.base import FabricEnv, FabricVectorEnv

IDS = sorted(tfe.ENVS)


def test_ids_are_registered_under_the_namespace():
    assert IDS == [
        "torchfabrics/PandaReach-v0",
        "torchfabrics/PlanarArm-v0",
        "torchfabrics/PointMass-v0",
        "torchfabrics/Reach-v0",
    ]
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.namespace == "torchfabrics" and spec.version == 0
        assert spec.vector_entry_point is not None and spec.max_episode_steps == tfe.ENVS[env_id][3].max_episode_steps


@pytest.mark.parametrize("env_id", IDS)
def test_make_and_make_vec_return_the_native_classes(env_id):
    env = gym.make(env_id)
    assert isinstance(env.unwrapped, FabricEnv)
    vec = gym.make_vec(env_id, num_envs=3)
    assert isinstance(vec, FabricVectorEnv) and vec.num_envs == 3
    assert vec.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert vec.max_episode_steps == gym.spec(env_id).max_episode_steps


def test_register_envs_is_idempotent():
    before = len(gym.registry)
    tfe.register_envs()
    assert len(gym.registry) == before


@pytest.mark.parametrize(
    "code",
    [
        "import gymnasium as gym, torchfabrics.envs; gym.make('torchfabrics/PointMass-v0').reset(seed=0)",
        "import gymnasium as gym; gym.make('torchfabrics.envs:torchfabrics/PlanarArm-v0').reset(seed=0)",
        "import gymnasium as gym, torchfabrics.envs; gym.make_vec('torchfabrics/PointMass-v0', num_envs=2).reset()",
    ],
    ids=["import", "module-prefix", "make_vec"],
)
def test_registration_from_another_directory(tmp_path, code):
    """The installed package registers from an unrelated cwd, and installs no top-level `envs` module."""
    check = code + "; import importlib.util as u; assert u.find_spec('envs') is None, 'top-level envs installed'"
    done = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
