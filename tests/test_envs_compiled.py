"""The opt-in compiled vector-env step (``compile=True``) returns what the eager step returns, falls back to the
eager (safe) step where a row fails the safe step's acceptance test, and refuses RK4."""

import numpy as np
import pytest
import torch

from torchfabrics.envs import PandaReachVectorEnv, PlanarArmVectorEnv, PointMassVectorEnv
from torchfabrics.envs.compiled import CompiledStep

N, T = 32, 30


@pytest.mark.slow
@pytest.mark.parametrize("env_class", [PointMassVectorEnv, PlanarArmVectorEnv, PandaReachVectorEnv])
def test_compiled_step_equals_eager_step(env_class):
    """float32, random actions (a third of them outside [-1, 1]), 30 steps with episodes of 12: autoresets
    included. Compiled kernels reorder float32 sums, so entries agree to rounding, not bits: measured max
    differences 6e-8 (PointMass), 3e-7 (PlanarArm), 9e-7 (PandaReach); 1e-5 is ten times the largest."""
    eager = env_class(num_envs=N, max_episode_steps=12)
    compiled = env_class(num_envs=N, max_episode_steps=12, compile=True)
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, (T, N, eager.single_action_space.shape[0]))
    obs_e, _ = eager.reset(seed=3)
    obs_c, _ = compiled.reset(seed=3)
    np.testing.assert_array_equal(obs_e, obs_c)
    for t in range(T):
        obs_e, rew_e, term_e, trunc_e, info_e = eager.step(actions[t])
        obs_c, rew_c, term_c, trunc_c, info_c = compiled.step(actions[t])
        np.testing.assert_allclose(obs_c, obs_e, rtol=0, atol=1e-5)
        np.testing.assert_allclose(rew_c, rew_e, rtol=0, atol=1e-5)
        np.testing.assert_array_equal(term_c | trunc_c, term_e | trunc_e)
        np.testing.assert_array_equal(info_c["action_clipped"], info_e["action_clipped"])
    # a fast path whose acceptance test always fails: every step is recomputed eagerly and equals the eager step
    fast = compiled._step._fast_step
    compiled._step._fast_step = lambda *args: (*fast(*args)[:-1], torch.zeros(N, dtype=torch.bool))
    eager.reset(seed=4)
    compiled.reset(seed=4)
    for t in range(5):
        obs_e, rew_e, *_ = eager.step(actions[t])
        obs_c, rew_c, *_ = compiled.step(actions[t])
        np.testing.assert_array_equal(obs_c, obs_e)
        np.testing.assert_array_equal(rew_c, rew_e)
    bad = actions[0].copy()
    bad[5, 1] = np.nan
    with pytest.raises(ValueError, match="action must be finite"):
        compiled.step(bad)


def test_a_compiled_step_that_keeps_failing_steps_eagerly_for_good():
    """GIVE_UP eager recomputations in a row (here: a fast path, run uncompiled, whose acceptance test always fails)
    and the compiled path is not tried again, with one warning; every step equals the eager env's."""
    from torchfabrics.envs.compiled import GIVE_UP, _fast_step

    eager, compiled = PointMassVectorEnv(num_envs=3), PointMassVectorEnv(num_envs=3, compile=True)
    calls = []

    def failing(*args):
        calls.append(1)
        return (*_fast_step(*args)[:-1], torch.zeros(3, dtype=torch.bool))

    compiled._step._fast_step = failing
    eager.reset(seed=2)
    compiled.reset(seed=2)
    actions = np.random.default_rng(2).uniform(-1, 1, (GIVE_UP + 6, 3, 2))
    with pytest.warns(UserWarning, match=f"acceptance test {GIVE_UP} steps in a row") as caught:
        for a in actions:
            obs_e, rew_e, *_ = eager.step(a)
            obs_c, rew_c, *_ = compiled.step(a)
            np.testing.assert_array_equal(obs_c, obs_e)
            np.testing.assert_array_equal(rew_c, rew_e)
    assert len([w for w in caught if "acceptance test" in str(w.message)]) == 1
    assert len(calls) == GIVE_UP and compiled._step.gave_up  # the first step is the eager warm-up


def test_compiled_step_refuses_rk4():
    env = PointMassVectorEnv(num_envs=2, method="rk4")
    with pytest.raises(ValueError, match="compiled step needs method"):
        CompiledStep(env.task)


def test_compiled_step_refuses_the_ee_delta_baseline():
    env = PointMassVectorEnv(num_envs=2, action_mode="ee_delta")
    with pytest.raises(ValueError, match="does not run action_mode='ee_delta'.*compile=False"):
        CompiledStep(env.task)
