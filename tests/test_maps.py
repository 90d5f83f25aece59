"""Task maps: every analytic (x, J, Jdot qd) equals forward-mode autograd, composition follows the chain
rule, the Jacobians by autograd equal hand-derived ones, and a shared map is evaluated once per call."""

import pytest
import torch
from random_fabrics import D, SineMap, jacobians

import torchfabrics as tf
from torchfabrics.components import GoalOffset, LimitMargins, Polar, SphereDistance, Spheres
from torchfabrics.maps import autograd_jacobians
from torchfabrics.robots import PlanarArm

TIGHT = 1e-12  # float64 agreement of two exact formulas for the same derivatives (a few ulps of O(1) numbers)


def assert_matches_autograd(map_, q, qd, **inputs):
    x, J, Jdqd = jacobians(map_, q, qd, **inputs)
    xa, Ja, Jdqda = autograd_jacobians(lambda q_: map_(q_, **inputs), q, qd)
    for name, got, want in (("x", x, xa), ("J", J, Ja), ("Jdot qd", Jdqd, Jdqda)):
        err = float((got - want).abs().max())
        assert err < TIGHT * max(1.0, float(want.abs().max())), f"{type(map_).__name__} {name}: {err:.2e}"


def state(B=6, n=2, seed=0, scale=1.0):
    g = torch.Generator().manual_seed(seed)
    return scale * torch.randn(B, n, generator=g, dtype=D), torch.randn(B, n, generator=g, dtype=D)


def test_autograd_jacobians_match_hand_derivatives():
    """phi(q) = (q0^2 q1, sin q0): J = [[2 q0 q1, q0^2], [cos q0, 0]],
    Jdot qd = (2 q1 v0^2 + 4 q0 v0 v1, -sin q0 v0^2)."""
    q, v = state()
    x, J, Jdqd = autograd_jacobians(lambda p: torch.stack([p[:, 0] ** 2 * p[:, 1], torch.sin(p[:, 0])], -1), q, v)
    q0, q1, v0, v1 = q[:, 0], q[:, 1], v[:, 0], v[:, 1]
    J_hand = torch.stack([torch.stack([2 * q0 * q1, q0**2], -1), torch.stack([q0.cos(), 0 * q0], -1)], 1)
    Jdqd_hand = torch.stack([2 * q1 * v0**2 + 4 * q0 * v0 * v1, -q0.sin() * v0**2], -1)
    assert float((J - J_hand).abs().max()) < TIGHT
    assert float((Jdqd - Jdqd_hand).abs().max()) < TIGHT
    assert float((x[:, 1] - q0.sin()).abs().max()) == 0.0


def test_identity_goal_offset_and_limits_match_autograd():
    q, qd = state(n=3)
    assert_matches_autograd(tf.Identity(), q, qd)
    assert_matches_autograd(GoalOffset(), q, qd, goal=torch.randn(6, 3, dtype=D))
    assert_matches_autograd(LimitMargins([-9.0] * 3, [9.0] * 3), q, qd)
    inf = float("inf")  # a continuous joint and a one-sided limit: their infinite margins left out
    assert_matches_autograd(LimitMargins([-9.0, -inf, -inf], [9.0, inf, 9.0], skip_infinite=True), q, qd)


def test_polar_matches_autograd_and_its_definition():
    q, qd = state(scale=2.0)
    polar = Polar(center=(0.3, -0.2))
    assert_matches_autograd(polar, q, qd)
    y = q - torch.tensor([0.3, -0.2], dtype=D)
    x = polar(q)
    assert float((x[:, 0] * x[:, 1].cos() - y[:, 0]).abs().max()) < TIGHT  # r cos(theta) = y_1
    assert float((x[:, 0] * x[:, 1].sin() - y[:, 1]).abs().max()) < TIGHT


def test_sphere_distance_matches_autograd_for_points_and_an_arm():
    q, qd = state(scale=3.0)
    obstacles = Spheres(torch.randn(6, 4, 2, dtype=D) * 0.2, torch.full((6, 4), 0.1, dtype=D))
    q = q + 1.0  # keep the points clear of the small spheres near the origin
    assert_matches_autograd(SphereDistance(dim=2), q, qd, obstacles=obstacles)
    arm = PlanarArm((1.0, 0.8, 0.6))
    qa, qda = state(n=3, seed=1)
    far = Spheres(torch.full((6, 2, 2), 5.0, dtype=D), torch.full((6, 2), 0.5, dtype=D))
    assert_matches_autograd(SphereDistance(arm.link_points(2), dim=2), qa, qda, obstacles=far)


def test_planar_points_and_a_random_sine_map_match_autograd():
    q, qd = state(n=3, seed=2)
    assert_matches_autograd(PlanarArm((1.0, 0.7, 0.4)).link_points(3), q, qd)
    assert_matches_autograd(SineMap(3, 4, torch.Generator().manual_seed(3)), q, qd)


def test_composition_is_the_chain_rule():
    """outer @ inner: J = Jo Ji and Jdot qd = Jo Jidot qd + Jodot (Ji qd), checked against autograd of x(q)."""
    g = torch.Generator().manual_seed(4)
    inner, outer = SineMap(3, 2, g), Polar(center=(50.0, 50.0))  # the offset keeps r > 0
    composed = outer @ inner
    q, qd = state(n=3, seed=5)
    assert_matches_autograd(composed, q, qd)
    goal = torch.randn(6, 2, dtype=D)
    assert_matches_autograd(GoalOffset() @ inner, q, qd, goal=goal)
    assert (GoalOffset() @ inner).inputs == ("goal",)


def test_shared_map_is_evaluated_once_per_fabric_call():
    class Counting(SineMap):
        calls = 0

        def linearize(self, ctx):
            Counting.calls += 1
            return super().linearize(ctx)

    shared = Counting(2, 2, torch.Generator().manual_seed(6))
    energy = tf.Riemannian(lambda x: torch.eye(2, dtype=x.dtype).expand(*x.shape[:-1], 2, 2))
    fabric = tf.Fabric(
        [tf.Leaf(tf.Identity(), tf.Euclidean()), tf.Leaf(shared, energy), tf.Leaf(shared, energy)],
        forcing=[tf.Forcing(shared, tf.FunctionPotential(lambda x: (x * x).sum(-1)))],
    )
    fabric(*state())
    assert Counting.calls == 1


@pytest.mark.parametrize("bad", [torch.zeros(4, 2, dtype=D), torch.tensor([[0.5, 0.0], [-0.5, 0.0]], dtype=D)])
def test_polar_rejects_the_center(bad):
    with pytest.raises(ValueError, match="polar center"):
        jacobians(Polar(center=tuple(bad[-1].tolist())), bad, torch.ones_like(bad))
