"""The compiled vector-env step's graphs: at batch one it takes the compiled path, and each compiled step has its
own compile cache (apart from ``test_envs_compiled.py``: the two compile-heavy files run on different workers)."""

import numpy as np
import pytest
import torch

from torchfabrics.envs import PandaReachVectorEnv, PointMassVectorEnv


@pytest.mark.slow
@pytest.mark.parametrize("env_class", [PointMassVectorEnv, PandaReachVectorEnv])
def test_compiled_step_takes_the_compiled_path_at_batch_one(env_class):
    """One env, 20 steps of small random actions from a seeded reset: every step after the first (eager) one is the
    compiled result, none recomputed eagerly, and it equals the eager step. (PlanarArm's batch-1 graph is
    miscompiled by inductor and caught by the acceptance test: that env steps eagerly after GIVE_UP fallbacks.)"""
    eager, compiled = env_class(num_envs=1), env_class(num_envs=1, compile=True)
    actions = np.random.default_rng(1).uniform(-0.5, 0.5, (20, 1, eager.single_action_space.shape[0]))
    eager.reset(seed=5)
    compiled.reset(seed=5)
    for a in actions:
        obs_e, *_ = eager.step(a)
        obs_c, *_ = compiled.step(a)
        np.testing.assert_allclose(obs_c, obs_e, rtol=0, atol=1e-5)
    assert compiled._step.fallbacks == 0


@pytest.mark.slow
def test_each_compiled_step_has_its_own_compile_cache():
    """Compiled envs in one process do not share a cache: with a recompile limit of 1, two compiled envs (a
    second task, a second batch size) still compile and step (a shared cache fails on the second)."""
    with torch._dynamo.config.patch(recompile_limit=1):
        for n in (3, 5):
            env = PointMassVectorEnv(num_envs=n, compile=True)
            env.reset(seed=0)
            for _ in range(3):  # eager warm-up, compile, compiled
                obs, *_ = env.step(np.zeros((n, 2)))
            assert obs.shape == (n, env.single_observation_space.shape[0])
