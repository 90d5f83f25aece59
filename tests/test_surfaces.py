"""The true body's clearance (``envs.surfaces.LinkSurfaces``): surface samples of the link geometry against the
exact obstacle shapes, evaluated only where the link spheres' bound says they may be near, equal the evaluation of
every sample there, and the harness measures it."""

import dataclasses
import math

import pytest
import torch

from torchfabrics.envs import PandaReachTask, ReachTask, ReachVectorEnv
from torchfabrics.envs.harness import stress
from torchfabrics.envs.policies import mixed
from torchfabrics.envs.rng import episode_key
from torchfabrics.envs.scene import gaps, smallest
from torchfabrics.envs.surfaces import NEAR, LinkSurfaces

torch.set_num_threads(1)
SCENES = {  # a static scene on the Panda (its real collision meshes), a moving one on the UR5-like arm (its shapes)
    "panda shelf": (PandaReachTask, {"table": "box", "shelf": True}),
    "ur5 moving": (ReachTask, {"moving": 3, "moving_speed": 1.0}),
}


def states(task, count: int = 48, seed: int = 0):
    """Configurations drawn within the limits (continuous joints within +-pi), the measured sets and the scene of
    ``count`` resets."""
    scene = task.reset(episode_key(torch.arange(count), torch.zeros(count, dtype=torch.int64)))[0].scene
    g = torch.Generator().manual_seed(seed)
    lo, hi = task.lower.clamp(min=-3.1), task.upper.clamp(max=3.1)
    q = lo + (hi - lo) * torch.rand(count, task.n, generator=g, dtype=torch.float64)
    return q, task.sets(scene, "measured"), scene


@pytest.mark.parametrize("name", SCENES)
def test_the_pruned_clearance_equals_every_sample_where_it_is_near(name):
    """Below ``NEAR`` the pruned clearance equals the evaluation of every sample exactly; elsewhere it is a lower
    bound of at least ``NEAR``. Both are at least the link spheres' clearance (the spheres cover the samples: every
    group's excess is negative), and some rows are near (the comparison is not empty)."""
    cls, options = SCENES[name]
    task = cls(dtype=torch.float64, **options)
    surfaces = LinkSurfaces.of(task)
    q, sets, scene = states(task)
    pruned, every = surfaces.clearance(task, sets, q), surfaces.clearance(task, sets, q, every=True)
    samples = task.surface_samples()  # every sample moved by the robot's own point map, base left out (static sets)
    names = [link for link, points in samples.items() for _ in range(len(points))]
    world = task.robot.points(names, torch.cat(list(samples.values()))).to(torch.float64)(q).view(len(q), -1, 3)
    base = torch.tensor([task.robot.chain.locate(name)[0] == 0 for name in names])
    brute = smallest(gaps(sets, world, None, base))
    torch.testing.assert_close(every, brute, rtol=0, atol=1e-12)
    near = every < NEAR
    assert 0 < int(near.sum()) < len(q)
    torch.testing.assert_close(pruned[near], every[near], rtol=0, atol=0)
    assert bool((pruned[~near] >= NEAR).all()) and bool((pruned[~near] <= every[~near]).all())
    assert max(surfaces.excess) < 0
    spheres = task.clearance(q, scene)
    assert bool((every >= spheres).all())


def test_samples_outside_their_sphere_are_still_found():
    """Samples moved 4 cm out (each group's excess grown by 4 cm: a sample moved by 4 cm is at most 4 cm further
    out of its sphere) are still evaluated wherever one of them is near: the pruned result equals every sample's
    below ``NEAR``, and it moved (the widened bound was needed)."""
    task = PandaReachTask(dtype=torch.float64, table="box", shelf=True)
    surfaces = LinkSurfaces.of(task)
    out = torch.tensor([0.0, 0.0, -0.04], dtype=torch.float64)  # along each joint frame's -z
    widened = dataclasses.replace(
        surfaces, points=tuple(p + out for p in surfaces.points), excess=tuple(e + 0.04 for e in surfaces.excess)
    )
    q, sets, _ = states(task, seed=1)
    pruned, every = widened.clearance(task, sets, q), widened.clearance(task, sets, q, every=True)
    near = every < NEAR
    assert bool(near.any())
    torch.testing.assert_close(pruned[near], every[near], rtol=0, atol=0)
    assert bool((every < surfaces.clearance(task, sets, q, every=True)).any())


def test_a_link_without_spheres_is_evaluated_every_time():
    """A group whose sphere is taken away (sphere -1: nothing bounds it) is evaluated in every row that has an
    obstacle: the pruned clearance still equals every sample's below ``NEAR``, and an empty scene gives +inf."""
    task = PandaReachTask(dtype=torch.float64, table="box", shelf=True)
    surfaces = LinkSurfaces.of(task)
    g = max(range(len(surfaces.points)), key=lambda g: len(surfaces.points[g]))
    owners, excess = list(surfaces.spheres), list(surfaces.excess)
    owners[g], excess[g] = -1, math.inf
    unbounded = dataclasses.replace(surfaces, spheres=tuple(owners), excess=tuple(excess))
    q, sets, _ = states(task, seed=2)
    pruned, every = unbounded.clearance(task, sets, q), unbounded.clearance(task, sets, q, every=True)
    near = every < NEAR
    assert bool(near.any())
    torch.testing.assert_close(pruned[near], every[near], rtol=0, atol=0)
    torch.testing.assert_close(every, surfaces.clearance(task, sets, q, every=True), rtol=0, atol=0)
    empty = tuple(dataclasses.replace(s, mask=torch.zeros_like(s.active)) for s in sets)
    assert bool(torch.isinf(unbounded.clearance(task, empty, q)).all())


def test_the_harness_measures_the_true_body_of_a_shelf_scene():
    """Uniform, bang-bang and adversarial actions on Reach-v0 with a table and a shelf: no step brings the UR5-like
    arm's collision shapes into the exact shapes, and the true body is never nearer than its covering spheres."""
    env = ReachVectorEnv(num_envs=16, table="box", shelf=True)
    r = stress(env, mixed(16, seed=1), 40, seed=3, surfaces=LinkSurfaces.of(env.task))
    assert r.steps == 640 and r.violations == r.raises == r.surface_violations == 0
    assert r.min_clearance > 0 and r.min_surface_clearance >= r.min_clearance
    assert r.min_surface_clearance < NEAR  # the arm came near the shelf: the measurement saw something
