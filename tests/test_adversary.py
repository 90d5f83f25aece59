"""Adversaries against the guarantee: a hill-climbing search over open-loop action sequences on the true geometry,
and random valid env configs x starts near the boundaries x the mixed adversary (0 violations, 0 raises)."""

import math

import pytest
import torch

from torchfabrics.envs import PandaReachTask, PlanarArmTask, PointMassTask
from torchfabrics.envs.adversary import hill_climb
from torchfabrics.envs.policies import mixed


@pytest.mark.parametrize(
    ("task_class", "scenes", "rounds"), [(PointMassTask, 8, 4), (PlanarArmTask, 6, 3)], ids=["PointMass", "PlanarArm"]
)
def test_hill_climbing_finds_no_violation_and_does_search(task_class, scenes, rounds):
    result = hill_climb(task_class(), scenes=scenes, horizon=30, rounds=rounds, population=12, seed=1)
    assert result.raises == 0 and result.violations == 0 and result.min_score > 0
    assert bool((result.best <= result.greedy).all()) and bool((result.best < result.greedy).any())  # it searches


def test_hill_climbing_on_the_panda_finds_no_violation():
    result = hill_climb(PandaReachTask(), scenes=3, horizon=15, rounds=2, population=6, seed=2)
    assert result.raises == 0 and result.violations == 0 and result.min_score > 0


def test_the_same_search_finds_violations_without_the_fabric():
    """In acceleration mode (no fabric) the adversary crashes the point mass within a few rounds: the search can
    fail the test above."""
    result = hill_climb(PointMassTask(action_mode="acceleration"), scenes=8, horizon=30, rounds=3, population=12)
    assert result.violations > 0 and result.min_score < 0


def near_boundary_starts(task, keys: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Sampled starts with one coordinate moved to within 1e-4 .. 1e-2 of a limit (rows that then touch an
    obstacle keep their sampled start)."""
    q, scene = task.sample(task.draws.draw(keys, task.dtype, task.device))  # the scenes reset(keys) draws
    B, n = q.shape
    j = torch.randint(0, n, (B,), generator=gen)
    upper = torch.rand(B, generator=gen) < 0.5
    margin = (10 ** (-4 + 2 * torch.rand(B, generator=gen))).to(q.dtype)
    edge = torch.where(upper, task.upper[j] - margin, task.lower[j] + margin)
    moved = q.clone()
    moved[torch.arange(B), j] = edge
    ok = task.clearance(moved, scene) > 1e-3
    return torch.where(ok[:, None], moved, q), scene


def random_config(task_class, gen: torch.Generator) -> dict:
    u = lambda lo, hi: float(lo + (hi - lo) * torch.rand(1, generator=gen))  # noqa: E731
    config = {
        "method": ["euler", "semi_implicit", "rk4"][int(torch.randint(0, 3, (1,), generator=gen))],
        "dt": u(0.005, 0.1),
        "substeps": int(torch.randint(1, 4, (1,), generator=gen)),
        "damping_minimum": 10 ** u(-2, 0.3),
        "attractor_gain": 10 ** u(0, 1.3),
        "rest_barrier": 0.0 if u(0, 1) < 0.3 else 10 ** u(-4, -1.5),
    }
    if task_class is PointMassTask:
        config["damping_radius"] = u(0.0, 2.0)
    return config


@pytest.mark.parametrize("task_class", [PointMassTask, PlanarArmTask], ids=["PointMass", "PlanarArm"])
def test_random_valid_configs_and_near_boundary_starts_never_violate(task_class):
    """4 random configs (any integrator, dt up to the documented maximum 0.1, damping down to the paper's 0.01, gains
    up to 20, no rest barrier in 30 %; the second in target_gain mode, the fourth in joint_target mode), each with 32
    starts near a limit under the mixed adversary for 25 steps (longer runs per documented option:
    ``python -m bench.bench_safety``)."""
    gen = torch.Generator().manual_seed(7)
    for trial in range(4):
        config = random_config(task_class, gen)
        mode = ("target", "target_gain", "target", "joint_target")[trial]  # the gain too; a configuration
        task = task_class(action_mode=mode, **config)
        keys = torch.arange(32) + 1000 * trial
        q, _ = near_boundary_starts(task, keys, gen)
        state, _ = task.reset(keys, options={"q": q})
        assert float(task.limit_margin(state.q).min()) < 1e-2  # the starts are near a boundary
        policy = mixed(32, seed=trial)
        for _ in range(25):
            state, _, _, _, info = task.step(state, policy(task, state))
            assert not bool((info["collision"] | info["joint_limit_violation"]).any()), (mode, config)
            assert bool(torch.isfinite(state.q).all() and torch.isfinite(state.qd).all()), (mode, config)
        assert math.isfinite(float(info["energy"].max()))



def test_the_panda_with_euler_from_starts_at_its_elbow_limits_never_violates():
    """The issue's cases: ``method="euler"`` (it left the limits by 6,694 rad in 3.5 % of greedy episodes) and starts
    0.05 rad (it ended at -24.5 rad) or 1e-3 rad from the elbow's limits, under greedy and mixed actions."""
    task = PandaReachTask(method="euler")
    keys = torch.arange(24)
    q, scene = task.sample(task.draws.draw(keys, task.dtype, task.device))
    margin = torch.tensor([0.05, 1e-3], dtype=q.dtype).repeat(12)
    q[:, 3] = torch.where(torch.arange(24) % 4 < 2, task.upper[3] - margin, task.lower[3] + margin)
    ok = task.clearance(q, scene) > 1e-3
    state, _ = task.reset(keys[ok], options={"q": q[ok]})
    policy = mixed(int(ok.sum()), seed=0)
    for t in range(30):
        action = policy(task, state) if t % 2 else torch.zeros(int(ok.sum()), 3, dtype=task.dtype)
        state, _, _, _, info = task.step(state, action)
        assert not bool((info["collision"] | info["joint_limit_violation"]).any())
        assert bool(torch.isfinite(state.qd).all())
    assert int(ok.sum()) >= 12


def test_a_config_dt_above_the_tested_maximum_is_refused():
    with pytest.raises(ValueError, match=r"dt must be <= 0.1"):
        PointMassTask(dt=0.2)
