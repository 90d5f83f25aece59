"""The fabric's guarantees in discrete time: no action crosses a limit or enters an obstacle, and a held
action comes to rest; the same harness in the baseline modes (no fabric) does violate (so the test can fail)."""

import numpy as np
import pytest

from torchfabrics.envs import PandaReachVectorEnv, PlanarArmVectorEnv, PointMassVectorEnv, ReachVectorEnv
from torchfabrics.envs.core import BASELINE_MODES
from torchfabrics.envs.harness import stress
from torchfabrics.envs.policies import mixed

# (vector env, num_envs, vector steps): >= 1e5 env steps per policy mix and env
CASES = [(PointMassVectorEnv, 1024, 100), (PlanarArmVectorEnv, 512, 200)]


@pytest.mark.parametrize(("env_class", "num_envs", "steps"), CASES, ids=["PointMass", "PlanarArm"])
def test_no_action_violates_in_target_mode(env_class, num_envs, steps):
    env = env_class(num_envs=num_envs)
    result = stress(env, mixed(num_envs, seed=1), steps, seed=3)
    assert result.steps >= 100_000
    assert result.raises == 0  # no substep left the interior (the barrier maps raise there)
    assert result.violations == 0
    # measured, not assumed: every state of every substep stayed strictly inside
    assert result.min_clearance > 0 and result.min_limit_margin > 0


# (vector env, num_envs, vector steps): 2.5-3e4 env steps each, for the other fabric action modes on every env
AGENT_CASES = [(PointMassVectorEnv, 512, 60), (PlanarArmVectorEnv, 256, 100), (PandaReachVectorEnv, 256, 100),
               (ReachVectorEnv, 256, 100)]  # fmt: skip


# every other fabric mode on every env ("potential" on the arms: a point has no posture term, test_envs_target_gain.py)
MODE_CASES = [(mode, *case) for mode in ("target_gain", "potential", "joint_target") for case in AGENT_CASES
              if mode != "potential" or case[0] is not PointMassVectorEnv]  # fmt: skip


@pytest.mark.parametrize(("mode", "env_class", "num_envs", "steps"), MODE_CASES,
                         ids=lambda v: getattr(v, "__name__", str(v)))  # fmt: skip
def test_no_action_violates_in_the_other_fabric_modes(mode, env_class, num_envs, steps):
    """target_gain and potential: the adversary pulls as hard as allowed toward targets inside obstacles and past the
    limits (potential: with the posture term's weight set by the same mix);
    joint_target: it presses into the nearest joint limits or sweeps the arm to the opposite ones."""
    result = stress(env_class(num_envs=num_envs, action_mode=mode), mixed(num_envs, seed=1), steps, seed=3)
    assert result.steps >= 25_000 and result.raises == result.violations == 0
    assert result.min_clearance > 0 and result.min_limit_margin > 0  # measured: every substep stayed inside


@pytest.mark.parametrize("mode", BASELINE_MODES)
@pytest.mark.parametrize(("env_class", "num_envs", "steps"), CASES, ids=["PointMass", "PlanarArm"])
def test_the_same_harness_violates_in_every_baseline_mode(mode, env_class, num_envs, steps):
    """No fabric: raw accelerations, joint targets tracked by PD, end-effector targets through IK and PD (measured:
    3.3 / 1.9 / 1.3 % of the steps violate on PointMass, 8.4 / 4.1 / 2.2 % on PlanarArm)."""
    env = env_class(num_envs=num_envs, action_mode=mode)
    result = stress(env, mixed(num_envs, seed=1), steps // 4, seed=3)
    assert result.raises == 0  # no fabric is evaluated: violations are measured from the state
    assert result.violations > 0.005 * result.steps
    assert result.min_clearance < 0 or result.min_limit_margin < 0


HELD = [(PointMassVectorEnv, "target"), (PlanarArmVectorEnv, "target"), (PointMassVectorEnv, "target_gain"),
        (PlanarArmVectorEnv, "potential")]  # fmt: skip


@pytest.mark.parametrize(("env_class", "mode"), HELD, ids=["PointMass", "PlanarArm", "PointMass-target_gain",
                                                           "PlanarArm-potential"])  # fmt: skip
def test_a_held_action_comes_to_rest(env_class, mode):
    """Random fixed targets (traps included; in target_gain mode with random fixed gains in [1/4, 4], in potential
    mode with random posture weights too) held for 40 s: the fabric converges (Prop. 8.1)."""
    num_envs = 64
    env = env_class(num_envs=num_envs, max_episode_steps=10_000, action_mode=mode)
    env.reset(seed=5)
    action = np.random.default_rng(0).uniform(-1, 1, (num_envs, env.task.action_dim))
    energies, speeds, ended = [], [], np.zeros(num_envs, bool)
    for _ in range(400):
        _, _, terminated, _, info = env.step(action)
        energies.append(info["energy"])
        speeds.append(np.linalg.norm(info["qd"], axis=-1))
        ended |= terminated  # a success ends (and resets) the episode: judge only the others
        assert not (info["collision"] | info["joint_limit_violation"]).any()
    assert (~ended).sum() >= num_envs // 4
    final = speeds[-1][~ended]  # m/s or rad/s; the peak speed is ~1
    assert np.median(final) < 1e-3
    # the slowest arm still creeps at ~0.017 rad/s after 40 s (redundant self-motion along a joint-limit
    # barrier, its energy still falling ~1 % per 5 s): at rest up to that slow tail
    assert final.max() < 3e-2
    energy = np.stack(energies)[-300:, ~ended]  # He + psi of the fabric, after the start-up transient
    # non-increasing up to the integrator's error (semi-implicit Euler): 1e-3 of its scale
    rise = np.diff(energy, axis=0) / np.abs(energy).max(0)
    assert rise.max() < 1e-3
