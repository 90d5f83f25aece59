"""Link segments against circles: the segment distance map's analytic J and Jdot qd equal autograd (closest
points inside the segments and clamped to their ends), its distance equals a dense sampling of the segment,
and PlanarArm-v0 measures and keeps the true link clearance (no link enters a circle under the greedy policy)."""

import numpy as np
import pytest
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics.components import (
    BaseInertia,
    SegmentDistance,
    SegmentObstacles,
    Spheres,
    closest_on_segments,
    segment_gaps,
)
from torchfabrics.envs import PlanarArmVectorEnv
from torchfabrics.envs.core import Scene
from torchfabrics.envs.planar_arm import PlanarArmTask
from torchfabrics.maps import autograd_jacobians
from torchfabrics.robots import PlanarArm

D = torch.float64
LENGTHS, BASE = (1.2, 1.0, 0.8), (0.0, 0.2)  # PlanarArm-v0's arm
ARM = PlanarArm(LENGTHS, base=BASE)


def joints(q: torch.Tensor) -> torch.Tensor:
    """The base, joints and tip (B, n + 1, 2) of ``ARM`` (its lengths as it stores them), written out here,
    independent of the maps."""
    theta = q.cumsum(-1)
    steps = ARM.lengths.to(q.dtype) * torch.stack([theta.cos(), theta.sin()], -1).mT  # (B, 2, n)
    start = torch.as_tensor(ARM.base, dtype=q.dtype).expand(q.shape[0], 1, 2)
    return torch.cat([start, start + steps.mT.cumsum(1)], 1)


def sampled_gaps(vertices, centers, radii, mask, samples=10_001) -> torch.Tensor:
    """Brute force: min over ``samples`` evenly spaced points of each segment of |p - c| - r, (B, S, K)."""
    t = torch.linspace(0, 1, samples, dtype=vertices.dtype)[:, None]  # (T, 1)
    a, b = vertices[:, :-1, None], vertices[:, 1:, None]  # (B, S, 1, 2)
    points = a + t * (b - a)  # (B, S, T, 2)
    x, y = (points[..., i, None] - centers[:, None, None, :, i] for i in range(2))  # (B, S, T, K) each
    gap = torch.sqrt(x * x + y * y).amin(2) - radii[:, None]  # (B, S, K)
    return torch.where(mask[:, None], gap, float("inf"))


def scene(B=32, K=5, seed=0, masked=0.2):
    """Random arm states and circles around them: radii 0.6 of each circle's true distance to the arm (so x = 2/3
    for the nearest segment), a share ``masked`` of the circles masked (with radius 0 at a joint: the worst padding)."""
    g = torch.Generator().manual_seed(seed)
    q = (2 * torch.rand(B, 3, generator=g, dtype=D) - 1) * 3.0
    qd = torch.randn(B, 3, generator=g, dtype=D)
    centers = 2.0 * torch.randn(B, K, 2, generator=g, dtype=D) + torch.tensor([0.0, 1.0], dtype=D)
    v = joints(q)
    near = segment_gaps(v[:, :-1], v[:, 1:], centers, torch.zeros(B, K, dtype=D), torch.ones(B, K, dtype=torch.bool))
    radii = 0.6 * near.amin(1)  # (B, K)
    mask = torch.rand(B, K, generator=g) >= masked
    centers = torch.where(mask[..., None], centers, v[:, 1:2])  # padding centred on the elbow
    radii = torch.where(mask, radii, 0.0)
    return q, qd, Spheres(centers, radii, mask)


def test_segment_distance_matches_autograd_inside_and_at_the_ends():
    q, qd, obstacles = scene()
    v = joints(q)
    t, _ = closest_on_segments(v[:, :-1], v[:, 1:], obstacles.centers)
    t = t[obstacles.active[:, None].expand_as(t)]
    assert int(((t > 0) & (t < 1)).sum()) >= 50 and int((t == 0).sum()) >= 50 and int((t == 1).sum()) >= 50
    # capsule links (radii per link): circles of half their distance, links of 0.3 of the smallest distance
    capsules = Spheres(obstacles.centers, 0.5 / 0.6 * obstacles.radii, obstacles.mask)
    c = 0.3 / 0.6 * float(obstacles.radii[obstacles.active].min())
    cases = ((ARM.link_segments(), obstacles), (ARM.link_segments(radii=(c, 0.5 * c, c)), capsules))
    for m, obs in cases:
        x, J, Jdqd = jacobians(m, q, qd, obstacles=obs)
        xa, Ja, Jdqda = autograd_jacobians(lambda q_: m(q_, obstacles=obs), q, qd)  # noqa: B023
        assert float((x - xa).abs().max()) == 0.0
        for got, want in ((J, Ja), (Jdqd, Jdqda)):
            assert float((got - want).abs().max()) < 1e-12 * float(want.abs().max())  # measured ~1e-15 relative
    # the rows are the segment-circle pairs in (link, circle) order; masked circles give exactly 1, 0, 0
    x, J, Jdqd = jacobians(ARM.link_segments(), q, qd, obstacles=obstacles)
    pad = ~obstacles.active[:, None].expand(-1, 3, -1).flatten(1)  # (B, 3 K)
    assert torch.equal(x[pad], torch.ones_like(x[pad])) and not bool(J[pad].any()) and not bool(Jdqd[pad].any())
    nearest = x.view(*pad.shape[:1], 3, -1).amin(1)[obstacles.active]  # each circle's nearest link: rho = r / 0.6
    assert float((nearest - 2 / 3).abs().max()) < 1e-12


def test_general_segments_in_3d_match_autograd():
    """Any points map and segment list: here q holds the 3-D vertices of two segments sharing a point."""
    g = torch.Generator().manual_seed(1)
    B = 16
    q, qd = torch.randn(B, 9, generator=g, dtype=D), torch.randn(B, 9, generator=g, dtype=D)
    centers = 2.0 * torch.randn(B, 4, 3, generator=g, dtype=D)
    v = q.view(B, 3, 3)
    zero, every = torch.zeros(B, 4, dtype=D), torch.ones(B, 4, dtype=torch.bool)
    gaps = segment_gaps(v[:, [0, 2]], v[:, [2, 1]], centers, zero, every)  # (B, 2, 4): segment centre distances
    obstacles = Spheres(centers, 0.5 * gaps.amin(1))
    m = SegmentDistance(tf.Identity(), segments=[[0, 2], [2, 1]], dim=3)
    x, J, Jdqd = jacobians(m, q, qd, obstacles=obstacles)
    xa, Ja, Jdqda = autograd_jacobians(lambda q_: m(q_, obstacles=obstacles), q, qd)
    assert float((x - xa).abs().max()) == 0.0
    assert float((J - Ja).abs().max()) < 1e-12 * float(Ja.abs().max())
    assert float((Jdqd - Jdqda).abs().max()) < 1e-12 * float(Jdqda.abs().max())
    with pytest.raises(ValueError, match="segments index points"):
        SegmentDistance(tf.Identity(), segments=[[0, 3]], dim=3)(q, obstacles=obstacles)
    with pytest.raises(ValueError, match="two different points"):
        SegmentDistance(tf.Identity(), segments=[[1, 1]], dim=3)


def test_batched_equals_per_sample():
    q, qd, obstacles = scene(B=8, seed=2)
    m = ARM.link_segments()
    x, J, Jdqd = jacobians(m, q, qd, obstacles=obstacles)
    for b in range(8):
        one = Spheres(obstacles.centers[b : b + 1], obstacles.radii[b : b + 1], obstacles.mask[b : b + 1])
        xb, Jb, Jdqdb = jacobians(m, q[b : b + 1], qd[b : b + 1], obstacles=one)
        for got, want in ((xb, x[b : b + 1]), (Jb, J[b : b + 1]), (Jdqdb, Jdqd[b : b + 1])):
            assert torch.allclose(got, want, rtol=1e-14, atol=1e-14)


def test_the_distance_is_the_dense_sampling_of_the_segment():
    q, qd, obstacles = scene(seed=3)
    m = ARM.link_segments()
    x = m(q, obstacles=obstacles).view(-1, 3, obstacles.radii.shape[1])  # (B, links, K)
    r = obstacles.radii[:, None]
    brute = sampled_gaps(joints(q), obstacles.centers, obstacles.radii, obstacles.mask)
    active = obstacles.active[:, None].expand_as(x)
    assert float(((x + 1) * r - r - brute)[active].abs().max()) < 1e-3  # measured ~1e-8 (the sampling's error)
    # the helper the env measures with: also inside circles (negative), against the same brute force
    inside = Spheres(obstacles.centers, obstacles.radii * 3.0, obstacles.mask)
    gaps = segment_gaps(joints(q)[:, :-1], joints(q)[:, 1:], inside.centers, inside.radii, inside.active)
    brute = sampled_gaps(joints(q), inside.centers, inside.radii, inside.active)
    assert bool((brute[active] < 0).any())
    assert float((gaps - brute)[active].abs().max()) < 1e-3
    assert torch.equal(gaps[~active], brute[~active])  # +inf


def test_masked_circles_leave_the_fabric_bit_for_bit_unchanged():
    """Two real circles, then two padded slots (radius 0, centred on the elbow: the worst padding)."""
    fabric = tf.Fabric([BaseInertia(), SegmentObstacles(ARM.joint_points(), dim=2)])
    q, qd, real = scene(B=8, K=2, seed=4, masked=0.0)
    elbow = joints(q)[:, 1:2].expand(8, 2, 2)
    padded = Spheres(
        torch.cat([real.centers, elbow], 1),
        torch.cat([real.radii, torch.zeros(8, 2, dtype=D)], 1),
        torch.tensor([True, True, False, False]).expand(8, 4),
    )
    assert torch.equal(fabric(q, qd, obstacles=padded), fabric(q, qd, obstacles=real))


def test_the_map_raises_when_a_link_enters_a_circle_between_its_points():
    """A circle on link 1's middle, 0.2 m from the nearest points of ``link_points(3)``, radius 0.15."""
    q = torch.tensor([[0.3, 0.5, -0.4]], dtype=D)
    middle = joints(q)[:, :2].mean(1, keepdim=True)  # (1, 1, 2)
    circle = Spheres(middle, torch.tensor([[0.15]], dtype=D))
    points = ARM.link_points(3)(q).view(1, -1, 2)
    assert float(circle.signed_distance(points).min()) > 0.04  # every sample point is outside
    with pytest.raises(ValueError, match="segment is inside"):
        ARM.link_segments()(q, obstacles=circle)
    task = PlanarArmTask(dtype=D)
    with pytest.raises(ValueError, match="inside an obstacle"):  # the env's start check measures the links
        task.reset(torch.tensor([7]), {"q": q[0], "centers": middle[0], "radii": [0.15]})
    one = Scene(q[:, :2], (Spheres(middle, torch.tensor([[0.15]], dtype=D)),))
    assert float(task.clearance(q, one)) == pytest.approx(-0.15)  # the circle's centre is on the link


def test_the_floor_points_include_every_joint_and_the_tip():
    """The floor barrier stays on ``link_points(points_per_link)``: exact for the floor, since they include every
    link's ends (a straight link's lowest points; the base is fixed at 0.2 m)."""
    task = PlanarArmTask(dtype=D)
    q = torch.tensor([[2.2, -2.2, -1.6], [0.4, 1.0, 2.0]], dtype=D)
    floor = task.fabric.leaves[3]
    assert floor.map.points is task.points_map
    points, ends = task.points_map(q).view(2, -1, 2), joints(q)[:, 1:]  # (B, 9, 2), (B, 3, 2)
    assert torch.allclose(points[:, task.config.points_per_link - 1 :: task.config.points_per_link], ends, atol=1e-12)
    assert torch.equal(task.floor_heights(q), task.body_points(q)[..., 1])


def true_clearance(q, centers, radii, mask, samples=2001) -> torch.Tensor:
    """Brute force (B,): sampled link gaps to the circles and joint heights above the floor y = 0."""
    v = joints(q)
    return torch.minimum(sampled_gaps(v, centers, radii, mask, samples).flatten(1).amin(-1), v[..., 1].amin(-1))


def test_min_clearance_is_the_true_link_clearance_along_a_greedy_rollout():
    """One substep per step, so that info["min_clearance"] is the clearance of the state the step returns."""
    env = PlanarArmVectorEnv(num_envs=16, dtype=D, substeps=1, trap_fraction=1.0)
    env.reset(seed=11)
    first = env._state.scene
    reset_gap = true_clearance(env._state.q, first.centers, first.radii, first.mask)
    assert torch.allclose(env.task.clearance(env._state.q, first), reset_gap, atol=1e-3)
    errors, smallest = [], float("inf")
    for _ in range(60):
        s = env._state.scene
        _, _, terminated, truncated, info = env.step(np.zeros((16, 2)))
        want = true_clearance(torch.as_tensor(info["q"]), s.centers, s.radii, s.mask)
        errors.append(float((torch.as_tensor(info["min_clearance"]) - want).abs().max()))
        smallest = min(smallest, float(want.min()))
    assert max(errors) < 1e-3  # measured <= 1e-7 (the sampling)
    assert 0 < smallest < 0.1  # the rollout does press links against the trap walls


SAMPLES = 101  # points per link of the guarantee check


def test_greedy_policy_keeps_every_link_out_of_every_circle():
    """1000 episodes of PlanarArm-v0 under the greedy policy (target = goal): no link segment enters a circle
    and no link goes below the floor, measured by sampling the links (independent of the segment map).
    Before the links were segments (9 link points), 12 of these 1000 episodes put a link 7 cm into a circle."""
    N = 1000
    env = PlanarArmVectorEnv(num_envs=N)
    env.reset(seed=0)
    episodes, penetrations, smallest = 0, 0, float("inf")
    for _ in range(env.max_episode_steps):
        s = env._state.scene
        _, _, terminated, truncated, info = env.step(np.zeros((N, 2)))
        gap = true_clearance(torch.as_tensor(info["q"]), s.centers, s.radii, s.mask, samples=SAMPLES)
        penetrations += int((gap <= 0).sum())
        smallest = min(smallest, float(gap.min()))
        assert not info["collision"].any()
        episodes += int((terminated | truncated).sum())
    assert episodes >= N  # every first episode ends within max_episode_steps; successes restart earlier
    assert penetrations == 0
    # between samples h = 1.2 m / 100 apart, a link is at most h^2 / (8 r) = 1.2e-4 m closer to a circle of radius
    # r >= 0.15 than its nearest sample: the sampled clearance above that bound is a true clearance > 0
    bound = (max(LENGTHS) / (SAMPLES - 1)) ** 2 / (8 * 0.15)
    assert smallest > 0.01 > bound  # measured 0.028 m (float32)
