"""The portable id ``torchfabrics.envs:<id>`` makes every registered env, single and native vector, in a fresh
process from the id alone (what RLlib env runners, subprocess vectorisation and other nodes do); the bare id
does not, which is the trap the portable form avoids."""

import subprocess
import sys

import pytest

from torchfabrics.envs import ENVS, portable_id

FRESH = """
import sys, gymnasium as gym
env_id = sys.argv[1]
assert "torchfabrics.envs" not in sys.modules
env = gym.make(env_id)
obs, _ = env.reset(seed=0)
vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
batch, _ = vec.reset(seed=0)
assert type(vec).__module__.startswith("torchfabrics.envs."), type(vec)
assert (batch[0] == obs).all(), "sub-env 0 of a vector env seeded 0 is the env seeded 0"
print(type(env.unwrapped).__name__, type(vec).__name__)
"""


def _fresh(code: str, *args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("env_id", sorted(ENVS))
def test_portable_id_makes_each_env_in_a_fresh_process(env_id, tmp_path):
    done = _fresh(FRESH, portable_id(env_id), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    single, vector = ENVS[env_id][1:3]
    assert done.stdout.split() == [single, vector]


def test_the_bare_id_is_unknown_in_a_fresh_process(tmp_path):
    code = (
        "import sys, gymnasium as gym\ntry:"
        "\n    gym.make(sys.argv[1])\nexcept gym.error.NamespaceNotFound:\n    print(1)"
    )
    done = _fresh(code, "torchfabrics/PointMass-v0", cwd=tmp_path)
    assert done.stdout.strip() == "1", done.stderr[-2000:]


def test_portable_id_accepts_both_forms_and_names_the_valid_ids():
    short = "torchfabrics/PlanarArm-v0"
    assert portable_id(short) == portable_id(portable_id(short)) == "torchfabrics.envs:torchfabrics/PlanarArm-v0"
    with pytest.raises(ValueError, match="torchfabrics/PointMass-v0"):
        portable_id("torchfabrics/Nope-v0")
