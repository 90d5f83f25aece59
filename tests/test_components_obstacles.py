"""Sphere obstacles (eq. 139-141): obstacle validation, distances, masks that contribute exactly nothing,
points inside, and a forced fabric whose particles never enter the obstacle."""

import pytest
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics.components import BaseInertia, GoalOffset, SphereDistance, SphereObstacles, Spheres, attractor
from torchfabrics.robots import PlanarArm

D = torch.float64
TIGHT = 1e-12  # float64 agreement of two exact formulas on O(1) numbers


def test_spheres_reject_bad_shapes_and_radii():
    c, r = torch.zeros(2, 3, 2, dtype=D), torch.ones(2, 3, dtype=D)
    with pytest.raises(ValueError, match=r"obstacles.centers must have shape \(B, K, d\)"):
        Spheres(torch.zeros(3, 2, dtype=D), r)
    with pytest.raises(ValueError, match=r"obstacles.radii must have shape \(2, 3\)"):
        Spheres(c, torch.ones(2, 2, dtype=D))
    with pytest.raises(ValueError, match="obstacles.radii must be > 0"):
        Spheres(c, -r)
    with pytest.raises(ValueError, match="obstacles.mask must be a bool tensor of shape"):
        Spheres(c, r, torch.ones(2, 3))
    with pytest.raises(TypeError, match="obstacles.centers must be a floating-point tensor"):
        Spheres(torch.zeros(2, 3, 2, dtype=torch.long), r)
    with pytest.raises(ValueError, match="obstacles.radii must be finite"):
        Spheres(c, torch.full((2, 3), float("nan"), dtype=D))
    # a masked (padding) sphere may have any radius, 0 included
    Spheres(c, torch.zeros(2, 3, dtype=D), torch.zeros(2, 3, dtype=torch.bool))


def test_distance_map_checks_the_obstacles_against_the_points():
    dist = SphereDistance(dim=2)
    q = torch.ones(2, 2, dtype=D)
    with pytest.raises(TypeError, match="Spheres"):
        dist(q, obstacles=torch.zeros(2, 1, 2, dtype=D))
    with pytest.raises(ValueError, match=r"obstacles.centers must have shape \(2, K, 2\)"):
        dist(q, obstacles=Spheres(torch.zeros(2, 1, 3, dtype=D), torch.ones(2, 1, dtype=D)))
    with pytest.raises(ValueError, match=r"obstacles.centers must have shape \(2, K, 2\)"):
        dist(q, obstacles=Spheres(torch.zeros(1, 1, 2, dtype=D), torch.ones(1, 1, dtype=D)))
    with pytest.raises(ValueError, match="inside an obstacle at batch entries \\[1\\]"):
        dist(
            torch.tensor([[3.0, 0.0], [0.5, 0.0]], dtype=D),
            obstacles=Spheres(torch.zeros(2, 1, 2, dtype=D), torch.ones(2, 1, dtype=D)),
        )


def test_distance_is_eq_139_and_signed_distance_agrees():
    obs = Spheres(torch.tensor([[[1.0, 1.0], [-2.0, 0.0]]], dtype=D), torch.tensor([[0.5, 2.0]], dtype=D))
    q = torch.tensor([[1.0, 3.0]], dtype=D)
    x = SphereDistance(dim=2)(q, obstacles=obs)
    rho = torch.tensor([2.0, 18**0.5], dtype=D)
    assert torch.allclose(x[0], rho / torch.tensor([0.5, 2.0], dtype=D) - 1, atol=TIGHT)  # |q - c| / r - 1
    assert torch.allclose(obs.signed_distance(q[:, None])[0, 0], rho - torch.tensor([0.5, 2.0], dtype=D), atol=TIGHT)


def test_masked_spheres_contribute_exactly_zero():
    """A padded obstacle list (radius 0, centred on a point: the worst padding) gives the same fabric output,
    bit for bit, as the unpadded list; the padded map entries are x = 1, J = 0, Jdot qd = 0."""
    arm = PlanarArm((1.0, 1.0))
    points = arm.link_points(1)  # elbow and hand
    fab = tf.Fabric([BaseInertia(), SphereObstacles(points, dim=2)])
    q = torch.tensor([[0.3, 0.4], [1.0, -0.5]], dtype=D)
    qd = torch.tensor([[0.5, -1.0], [0.2, 0.3]], dtype=D)
    real = Spheres(torch.tensor([[[2.0, 1.5]], [[0.0, -1.5]]], dtype=D), torch.tensor([[0.3], [0.4]], dtype=D))
    elbow = points(q).view(2, 2, 2)[:, 0]  # (B, 2)
    padded = Spheres(
        torch.cat([real.centers, elbow[:, None]], 1),
        torch.cat([real.radii, torch.zeros(2, 1, dtype=D)], 1),
        torch.tensor([[True, False], [True, False]]),
    )
    assert torch.equal(fab(q, qd, obstacles=padded), fab(q, qd, obstacles=real))
    x, J, Jdqd = jacobians(fab.leaves[1].map, q, qd, obstacles=padded)
    pad = torch.tensor([False, True, False, True])  # (P, K) = (elbow, hand) x (real, pad), flattened
    assert torch.equal(x[:, pad], torch.ones(2, 2, dtype=D))
    assert torch.equal(J[:, pad], torch.zeros(2, 2, 2, dtype=D)) and torch.equal(
        Jdqd[:, pad], torch.zeros(2, 2, dtype=D)
    )


def test_particles_never_enter_the_obstacle_between_them_and_the_goal():
    """14 particles aimed at (and around) a unit circle that sits on the line to the goal, forced and damped:
    the barrier bends every path around it (clearance measured at every RK4 step) and all reach the goal."""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    fab = tf.Fabric([BaseInertia(), SphereObstacles(dim=2), leaf], [force], tf.Damping(map=goal_map), tf.SpeedControl())
    B = 14
    spread = torch.linspace(-0.6, 0.6, B, dtype=D)
    q = torch.tensor([-3.0, 0.0], dtype=D).expand(B, 2)
    qd = 1.5 * torch.stack([spread.cos(), spread.sin()], -1)
    obstacles = Spheres(torch.zeros(B, 1, 2, dtype=D), torch.ones(B, 1, dtype=D))
    goal = torch.tensor([3.0, 0.0], dtype=D).expand(B, 2)
    qs, _ = tf.rollout(fab, q, qd, dt=0.01, steps=1500, goal=goal, obstacles=obstacles)
    clearance = qs.norm(dim=-1) - 1.0
    assert float(clearance.min()) > 0.02  # measured 0.0995
    assert float((qs[:, -1] - goal).norm(dim=-1).max()) < 1e-8  # measured 3.3e-11
