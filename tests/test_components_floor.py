"""Floor components: plane heights (analytic == autograd), floor barrier, floor lifting (eq. 164-166)."""

import math

import pytest
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics.components import BaseInertia, FloorAvoidance, FloorLifting, FloorWeight, LiftGeometry, PlaneDistance
from torchfabrics.energy import lagrangian_terms
from torchfabrics.robots import PlanarArm

D = torch.float64
TIGHT = 1e-10  # float64 agreement of two exact formulas (a few hundred flops: ~1e-14 rounding)


def test_plane_distance_heights_of_a_vertical_arm():
    arm = PlanarArm((1.0, 1.0, 1.0))
    heights = PlaneDistance(arm.link_points(1), offset=0.5)  # tips of the 3 links, floor y = 0.5
    q = torch.tensor([[math.pi / 2, 0.0, 0.0]], dtype=D)
    assert torch.allclose(heights(q), torch.tensor([[0.5, 1.5, 2.5]], dtype=D), atol=TIGHT)


def test_plane_distance_jacobians_match_autograd_through_an_arm():
    torch.manual_seed(0)
    arm = PlanarArm((1.0, 0.8, 0.6))
    points = arm.link_points(2)  # 6 points
    normal, offset = torch.tensor([0.3, 1.0], dtype=D), -0.2
    heights = PlaneDistance(points, normal=normal, offset=offset)
    q, qd = torch.randn(5, 3, dtype=D), torch.randn(5, 3, dtype=D)
    unit = normal / normal.square().sum().sqrt()
    reference = lambda q_: (points(q_).reshape(5, 6, 2) * unit).sum(-1) - offset  # noqa: E731
    x, J, Jdqd = jacobians(heights, q, qd)
    xa, Ja, Jdqda = tf.maps.autograd_jacobians(reference, q, qd)
    assert J.shape == (5, 6, 3) and Jdqd.shape == (5, 6)
    for got, want in ((x, xa), (J, Ja), (Jdqd, Jdqda)):
        assert torch.allclose(got, want, atol=TIGHT)


def test_plane_distance_in_three_dimensions_defaults_to_z_up():
    heights = PlaneDistance(dim=3, offset=1.0)
    q = torch.tensor([[5.0, -2.0, 3.0, 0.0, 0.0, 0.5]], dtype=D)  # two 3-D points
    assert torch.allclose(heights(q), torch.tensor([[2.0, -0.5]], dtype=D), atol=TIGHT)


def test_plane_distance_rejects_bad_input():
    with pytest.raises(ValueError, match="normal"):
        PlaneDistance(normal=(0.0, 0.0))
    with pytest.raises(ValueError, match="normal"):
        PlaneDistance(normal=(0.0, 0.0, 1.0), dim=2)
    with pytest.raises(ValueError, match="dim"):
        PlaneDistance(dim=0)
    with pytest.raises(ValueError, match=r"\(B, P\*2\)"):
        PlaneDistance()(torch.zeros(1, 3, dtype=D))
    with pytest.raises(ValueError, match="below the plane"):
        PlaneDistance(strict=True)(torch.tensor([[0.0, 1.0], [0.0, -0.1]], dtype=D))


def test_floor_avoidance_turns_a_fall_into_motion_along_the_floor():
    """Unforced, undamped: the barrier geometry flattens the path (vertical speed -> 0 while the height stays
    > 0) and energization conserves the energy. (A head-on fall with no tangential speed is the degenerate
    case: energized, it reaches the floor with vanishing speed in finite time, so it needs damping.)"""
    fab = tf.Fabric([BaseInertia(), FloorAvoidance()])
    q = torch.tensor([[0.0, 1.0], [1.0, 0.5], [0.0, 0.3]], dtype=D)
    qd = torch.tensor([[0.3, -2.0], [0.5, -4.0], [1.0, -1.0]], dtype=D)  # heading down fast
    qs, qds = tf.rollout(fab, q, qd, dt=0.005, steps=600)
    assert bool((qs[..., 1].min(1).values > 0.05).all())  # measured 0.080 .. 0.096
    assert bool((qds[:, -1, 1].abs() < 0.01 * qd[:, 1].abs()).all())  # the fall has stopped (measured < 3e-3)
    # speed along the floor: 1/2 |qd|^2 + the barrier's 1/2 g(x) xd_y^2, g = lam (1 / x + edge / x^2), stays at its
    # initial value
    x_end, v_end = qs[:, -1, 1], qds[:, -1]
    g = lambda x: 0.25 * (1 / x + 0.1 / x**2)  # noqa: E731
    he_end = 0.5 * v_end.square().sum(-1) + 0.5 * g(x_end) * v_end[:, 1] ** 2
    he_0 = 0.5 * qd.square().sum(-1) + 0.5 * g(q[:, 1]) * qd[:, 1] ** 2
    # RK4 error on the stiff fast fall (entry 1): 1.4e-3 / 1.1e-4 / 6.9e-6 at dt = 0.01 / 0.005 / 0.0025 (4th order)
    assert torch.allclose(he_end, he_0, rtol=5e-4)


def test_floor_avoidance_barrier_energy_grows_without_bound_at_the_floor():
    leaf = FloorAvoidance()
    heights = torch.tensor([[1e-1], [1e-3], [1e-6]], dtype=D)
    _, _, He = leaf.energy(heights, -torch.ones_like(heights))  # approaching at unit speed
    x = heights[:, 0]
    assert torch.allclose(He, 0.5 * 0.25 * (1 / x + 0.1 / x**2), rtol=TIGHT)  # 1/2 g(x) xd^2 (complete metric)
    assert bool((He[1:] >= 99 * He[:-1]).all())  # >= 100x per 100x closer: unbounded as x -> 0


def test_lift_geometry_is_homogeneous_of_degree_two_and_points_up():
    torch.manual_seed(1)
    n = torch.tensor([1.0, 1.0], dtype=D) / math.sqrt(2)
    x, xd = torch.randn(6, 2, dtype=D), torch.randn(6, 2, dtype=D)
    for gain in (1.0, 3.0):
        geom = LiftGeometry(normal=(1.0, 1.0), gain=gain)
        for a in (0.3, 2.0, 7.5):
            assert torch.allclose(geom(x, a * xd), a**2 * geom(x, xd), atol=TIGHT)
        assert torch.allclose(-geom(x, xd), gain * xd.square().sum(-1, keepdim=True) * n, atol=TIGHT)  # gain |xd|^2 n
    with pytest.raises(ValueError, match="gain"):
        LiftGeometry(gain=0.0)


def test_floor_weight_gradient_and_energy_terms_match_autograd():
    torch.manual_seed(2)
    w = FloorWeight(normal=(0.2, 1.0), offset=0.1, lam=1.5, sigma=0.3)
    x, xd = torch.randn(7, 2, dtype=D), torch.randn(7, 2, dtype=D)
    xg = x.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(w(xg).sum(), xg)
    assert torch.allclose(w.gradient(x), grad, atol=TIGHT)
    leaf = FloorLifting(tf.Identity(), normal=(0.2, 1.0), offset=0.1, lam=1.5, sigma=0.3)
    M, f, H = leaf.energy(x, xd)
    Ma, fa, Ha = lagrangian_terms(lambda x_, v: 0.5 * w(x_[None])[0] * (v * v).sum(), x, xd)
    for got, want in ((M, Ma), (f, fa), (H, Ha)):
        assert torch.allclose(got, want, atol=TIGHT)


def test_floor_lifting_metric_is_positive_and_decays_with_height():
    leaf = FloorLifting(tf.Identity(), lam=2.0, sigma=0.25)
    heights = torch.tensor([-0.5, 0.0, 0.5, 1.0], dtype=D)
    x = torch.stack([torch.zeros_like(heights), heights], -1)
    M, _, _ = leaf.energy(x, torch.ones_like(x))
    expected = 2.0 * torch.exp(-heights / 0.25)
    assert torch.allclose(M, expected[:, None, None] * torch.eye(2, dtype=D), rtol=TIGHT)
    assert bool((torch.linalg.eigvalsh(M) > 0).all())


def test_floor_lifting_bends_a_horizontal_path_upward():
    """Sign pin: a point skimming along the floor (x-axis) is lifted (nominal acceleration has +y), more so
    the faster it goes (|xd|^2) and the closer to the floor it is (the priority lam exp(-h / sigma))."""
    fab = tf.Fabric([BaseInertia(), FloorLifting(tf.Identity(), lam=1.0, sigma=0.2)])
    q = torch.tensor([[0.0, 0.05], [0.0, 0.05], [0.0, 1.0]], dtype=D)
    qd = torch.tensor([[1.0, 0.0], [2.0, 0.0], [1.0, 0.0]], dtype=D)
    acc = fab.geometry(q, qd)
    # root metric 1 + w, root h = w h2 / (1 + w): xdd_y = w |xd|^2 / (1 + w) with w = exp(-h / 0.2)
    w = torch.exp(-q[:, 1] / 0.2)
    assert torch.allclose(acc[:, 1], w * qd[:, 0] ** 2 / (1 + w), atol=TIGHT)
    assert torch.allclose(acc[:, 0], torch.zeros(3, dtype=D), atol=TIGHT)
    assert acc[1, 1] > acc[0, 1] > acc[2, 1] > 0
