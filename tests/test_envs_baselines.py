"""There is something to learn: the greedy policy "target = goal" fails in a measurable share of episodes
(the trap scenes), while a scripted detour through the same action space solves them."""

import functools

import pytest

from torchfabrics.envs import PlanarArmVectorEnv, PointMassVectorEnv
from torchfabrics.envs.harness import first_episode_success
from torchfabrics.envs.policies import greedy, waypoint

# env, num_envs, detour policy, greedy bounds (overall, trap max, open min), detour trap min
CASES = [
    (PointMassVectorEnv, 1024, waypoint, (0.4, 0.6), 0.05, 0.95, 0.95),
    (PlanarArmVectorEnv, 256, functools.partial(waypoint, prefer=(0.0, 1.0)), (0.35, 0.7), 0.45, 0.6, 0.85),
]


@pytest.mark.parametrize(
    ("env_class", "num_envs", "detour", "overall", "trap_max", "open_min", "detour_min"),
    CASES,
    ids=["PointMass", "PlanarArm"],
)
def test_greedy_fails_on_traps_and_a_detour_solves_them(
    env_class, num_envs, detour, overall, trap_max, open_min, detour_min
):
    success, trap = first_episode_success(env_class(num_envs=num_envs), greedy, seed=11)
    rate, trap_rate, open_rate = success.mean(), success[trap].mean(), success[~trap].mean()
    print(f"{env_class.__name__} greedy: {rate:.3f} (trap {trap_rate:.3f}, open {open_rate:.3f})")
    assert 0.3 < trap.mean() < 0.7  # about half the scenes are traps (trap_fraction = 0.5)
    assert overall[0] < rate < overall[1]  # clearly below 100 %
    assert trap_rate < trap_max and open_rate > open_min
    solved, _ = first_episode_success(env_class(num_envs=num_envs, trap_fraction=1.0), detour, seed=11)
    print(f"{env_class.__name__} scripted detour on traps: {solved.mean():.3f}")
    assert solved.mean() > detour_min  # the traps are solvable by moving the target
