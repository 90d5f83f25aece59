"""Learnable constants: the parameterisations map every raw value (even +-1e3) into their range, the fabric is
unchanged when its constants become learnable, and at random extreme raw values the env's point-mass fabric
keeps a positive definite metric, the damping bound, finite accelerations, zero violations and convergence."""

import math

import pytest
import torch
from random_fabrics import D

import torchfabrics as tf
from torchfabrics.components import BarrierEnergy
from torchfabrics.envs import PointMassTask
from torchfabrics.envs.rng import episode_key
from torchfabrics.parameters import Bounded, Positive, constants, learnable, learnable_constants, make_learnable

EXTREME = 1e3  # raw values in the unconstrained space


@pytest.mark.parametrize("constraint", [Positive(0.01), Bounded(0.05, 20.0)])
def test_raw_values_map_into_the_range(constraint):
    raw = torch.tensor([-EXTREME, -30.0, -1.0, 0.0, 2.0, 30.0, EXTREME], dtype=D, requires_grad=True)
    value = constraint(raw)
    assert bool(torch.isfinite(value).all())
    low = constraint.floor if isinstance(constraint, Positive) else constraint.low
    high = EXTREME + 1 if isinstance(constraint, Positive) else constraint.high
    assert bool((value >= low).all()) and bool((value <= high * (1 + 1e-15)).all())
    (grad,) = torch.autograd.grad(value.sum(), raw)
    assert bool(torch.isfinite(grad).all()) and bool((grad >= 0).all())  # monotone, never NaN at saturation
    inside = torch.tensor([0.07, 1.0, 3.5, 19.0], dtype=D)
    assert float((constraint(constraint.right_inverse(inside)) - inside).abs().max()) < 1e-12  # round trip


def test_bad_constraints_raise():
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(ValueError, match="floor"):
            Positive(bad)
    for low, high in ((0.0, 1.0), (2.0, 1.0), (1.0, math.inf)):
        with pytest.raises(ValueError, match="low < high"):
            Bounded(low, high)


def test_learnable_makes_a_parameter_and_keeps_the_value():
    energy = BarrierEnergy(0.25)
    learnable(energy, "lam", Bounded(0.1, 1.0))
    assert abs(float(energy.lam.detach()) - 0.25) < 1e-15
    (raw,) = energy.parameters()
    assert raw is energy.parametrizations.lam.original
    x, xd = torch.full((1, 3), 0.5, dtype=D), -torch.ones(1, 3, dtype=D)
    (grad,) = torch.autograd.grad(energy(x, xd)[0].sum(), raw)  # the metric lam / x depends on the raw value
    assert float(grad) > 0
    with pytest.raises(ValueError, match="already learnable"):
        learnable(energy, "lam", Bounded(0.1, 1.0))
    with pytest.raises(ValueError, match="outside"):
        learnable(BarrierEnergy(0.25), "lam", Bounded(0.5, 1.0))
    with pytest.raises(TypeError, match="float constant"):
        learnable(BarrierEnergy(0.25), "forward", Bounded(0.1, 1.0))
    with pytest.raises(TypeError, match="Positive or Bounded"):
        learnable(BarrierEnergy(0.25), "lam", torch.nn.Softplus())


def env_fabric() -> tf.Fabric:
    return PointMassTask(dtype=D).fabric


def test_make_learnable_lists_the_constants_and_changes_nothing():
    task = PointMassTask(dtype=D)
    keys = episode_key(torch.arange(8), torch.zeros(8, dtype=torch.int64))
    state, _ = task.reset(keys)
    qd = torch.randn(8, 2, dtype=D, generator=torch.Generator().manual_seed(0))
    before = task.fabric(state.q, qd, goal=state.scene.goal, obstacles=_spheres(state))
    names = make_learnable(task.fabric)
    assert names == [
        "leaves.0.energy.scale",
        "leaves.1.energy.lam",
        "leaves.1.geometry.gain",
        "leaves.2.energy.lam",
        "leaves.2.geometry.gain",
        "leaves.3.energy.weight.m_hi",
        "leaves.3.energy.weight.m_lo",
        "forcing.0.potential.k",
        "damping.minimum",
        "damping.gain",
        "speed.speed",
    ]
    assert len(list(task.fabric.parameters())) == len(names)  # the attractor's shared weight counted once
    after = task.fabric(state.q, qd, goal=state.scene.goal, obstacles=_spheres(state))
    assert float((after - before).abs().max().detach()) < 1e-12  # the parameterisation round trip is exact to ~1e-16
    assert learnable_constants(task.fabric) == {}  # nothing left to parametrize


def test_make_learnable_picks_names_and_ranges():
    fabric = env_fabric()
    names = make_learnable(fabric, names=["forcing.0.potential.k"], ranges={"damping.minimum": (0.5, 4.0)})
    assert names == ["forcing.0.potential.k"]  # ranges only set the bounds of picked names
    fabric = env_fabric()
    make_learnable(fabric, ranges={"damping.minimum": (0.5, 4.0)})
    constraint = fabric.damping.parametrizations.minimum[0]
    assert (constraint.low, constraint.high) == (0.5, 4.0)
    with pytest.raises(ValueError, match="unknown learnable"):
        make_learnable(env_fabric(), names=["damping.typo"])
    with pytest.raises(ValueError, match="factor"):
        make_learnable(env_fabric(), factor=1.0)


def test_state_dict_round_trip_and_dtype_conversion():
    fabric = env_fabric()
    make_learnable(fabric)
    with torch.no_grad():
        for p in fabric.parameters():
            p.fill_(0.7)
    copy = env_fabric()
    make_learnable(copy)
    copy.load_state_dict(fabric.state_dict())
    assert all(float(a - b) == 0 for a, b in zip(constants(fabric).values(), constants(copy).values(), strict=True))
    copy = copy.float()
    q, qd, goal = torch.zeros(2, 2), torch.ones(2, 2), torch.ones(2, 2)
    obstacles = tf.components.Spheres(torch.full((2, 1, 2), -2.0), torch.full((2, 1), 0.5))
    assert copy(q, qd, goal=goal, obstacles=obstacles).dtype == torch.float32


def _spheres(state):
    scene = state.scene
    return tf.components.Spheres(scene.centers, scene.radii, scene.mask)


def extreme_patterns(count: int, random: int, seed: int = 0) -> list[list[float]]:
    """Sign patterns of the raw values: all +1e3, all -1e3, then ``random`` random +-1e3 patterns."""
    g = torch.Generator().manual_seed(seed)
    patterns = [[EXTREME] * count, [-EXTREME] * count]
    return patterns + [
        (EXTREME * (2.0 * torch.randint(0, 2, (count,), generator=g) - 1)).tolist() for _ in range(random)
    ]


def hold_target(task: PointMassTask, state, steps: int) -> tuple:
    """Run ``steps`` env steps with the potential fixed at "target = goal", checking after every env step: a
    positive definite root metric (>= the base inertia, as every other metric is PSD), the damping bound, finite
    accelerations, zero violations and a total energy He + psi that never rises by more than the integrator's
    slack (semi-implicit Euler: O(dt^2) per substep, 10 substeps: 1e-2). Returns the last state and step info."""
    inertia, minimum, total = float(task.fabric.leaves[0].energy.scale), float(task.fabric.damping.minimum), None
    for _ in range(steps):
        qdd, info = task.fabric(state.q, state.qd, return_info=True, goal=state.scene.goal, obstacles=_spheres(state))
        assert bool(torch.isfinite(qdd).all())
        assert float(torch.linalg.eigvalsh(info.M).min()) >= inertia * (1 - 1e-9)
        assert float((info.beta - torch.relu(info.alpha_ex - info.alpha_le)).min()) >= minimum * (1 - 1e-9)
        energy = info.energy + info.potential
        assert total is None or float((energy - total).max()) < 1e-2
        total = energy
        state, _, _, _, step_info = task.step(state, torch.zeros_like(state.q))
        assert float(step_info["min_clearance"].min()) > 0 and float(step_info["limit_margin"].min()) > 0
    return state, step_info


def extreme_task(patterns_seed: int = 0):
    """PointMass-v0's fabric (limits, up to 10 obstacles incl. U-traps, attractor, damping, speed control, fixed
    rest barriers) at dt = 0.01 (the env's dt / 5, 10 substeps per env step) with every constant in
    Bounded(v / 2, v * 2)."""
    task = PointMassTask(dtype=D, dt=0.01, substeps=10)
    make_learnable(task.fabric, factor=2.0)
    return task, list(task.fabric.parameters())


@torch.no_grad()
def test_extreme_parameters_keep_the_guarantees():
    """All raw values +1e3, all -1e3 and one random +-1e3 pattern: 3 s of held potentials from 24 seeded scenes
    (traps included) with the checks of ``hold_target``.

    At the env's own dt = 0.05 some factor-2 patterns step across a barrier (measured: 1 of 12 patterns): the upper
    bounds raise the stiffness a fixed dt must resolve, so a learned fabric needs its dt re-checked."""
    task, raw = extreme_task()
    start, _ = task.reset(episode_key(torch.arange(24), torch.zeros(24, dtype=torch.int64)))
    for pattern in extreme_patterns(len(raw), random=1):
        for p, value in zip(raw, pattern, strict=True):
            p.fill_(value)
        hold_target(task, start, 30)


@pytest.mark.slow
@torch.no_grad()
def test_random_extreme_parameters_converge():
    """Six extreme patterns: 6 s from 16 seeded scenes with obstacles and 15 s from the same scenes without them,
    with the checks of ``hold_target`` throughout (the total energy never rises: it converges); every obstacle-free
    scene reaches its goal (< 0.02 m), the potential's minimum. (With obstacles the fabric may come to rest in a
    trap's local minimum, or creep along a wall for longer than a test should take.)"""
    task, raw = extreme_task()
    keys = episode_key(torch.arange(16), torch.zeros(16, dtype=torch.int64))
    scenes, _ = task.reset(keys)
    free, _ = task.reset(keys, options={"centers": torch.zeros(0, 2), "radii": torch.zeros(0)})
    for pattern in extreme_patterns(len(raw), random=4):
        for p, value in zip(raw, pattern, strict=True):
            p.fill_(value)
        hold_target(task, scenes, 60)
        _, info = hold_target(task, free, 150)
        assert float(info["distance"].max()) < 0.02, pattern
