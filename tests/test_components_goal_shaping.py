"""The horizontally gated goal geometry (eq. 167-169): gate value and gradient, energy terms, geometry sign
and homogeneity, and that it makes a point descend onto the goal from above."""

import pytest
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics.components import BaseInertia, GoalShaping, HorizontalGate
from torchfabrics.energy import lagrangian_terms

D = torch.float64
TIGHT = 1e-10  # float64 agreement of two exact formulas (~1e-15 rounding on O(1) numbers)


def test_gate_depends_only_on_the_horizontal_distance():
    gate = HorizontalGate(lam=2.0, sigma=0.5)
    x = torch.tensor([[0.0, 0.0], [0.0, 3.0], [0.5, 0.0], [0.5, -2.0]], dtype=D)  # goal offsets
    expected = 2.0 * torch.exp(-(torch.tensor([0.0, 0.0, 0.5, 0.5], dtype=D) ** 2) / (2 * 0.25))
    assert torch.allclose(gate(x), expected, atol=TIGHT)
    tilted = HorizontalGate(normal=(1.0, 1.0), lam=1.0, sigma=1.0)
    assert torch.allclose(tilted(torch.tensor([[2.0, 2.0]], dtype=D)), torch.ones(1, dtype=D), atol=TIGHT)
    torch.manual_seed(0)
    y = torch.randn(6, 2, dtype=D)
    yg = y.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(tilted(yg).sum(), yg)
    assert torch.allclose(tilted.gradient(y), grad, atol=TIGHT)


def test_leaf_terms_on_the_goal_offset():
    hand = tf.Identity()
    leaf = GoalShaping(hand, lam=2.0, sigma=0.3)
    torch.manual_seed(1)
    q, qd, goal = torch.randn(5, 2, dtype=D), torch.randn(5, 2, dtype=D), torch.randn(5, 2, dtype=D)
    x, J, Jdqd = jacobians(leaf.map, q, qd, goal=goal)
    assert torch.allclose(x, q - goal, atol=TIGHT) and torch.equal(Jdqd, torch.zeros_like(Jdqd))
    h2 = leaf.geometry(x, qd)
    assert torch.allclose(-h2, qd.square().sum(-1, keepdim=True) * (goal - q), atol=TIGHT)  # |xd|^2 (x_g - x)
    for a in (0.5, 3.0):
        assert torch.allclose(leaf.geometry(x, a * qd), a * a * h2, atol=TIGHT)
    M, f, H = leaf.energy(x, qd)
    gate = leaf.energy.weight
    Ma, fa, Ha = lagrangian_terms(lambda x_, v: 0.5 * gate(x_[None])[0] * (v * v).sum(), x, qd)
    for got, want in ((M, Ma), (f, fa), (H, Ha)):
        assert torch.allclose(got, want, atol=TIGHT)
    assert bool((torch.linalg.eigvalsh(M) > 0).all())


def test_the_gate_makes_paths_above_the_goal_bend_down_onto_it():
    """Unforced geometry paths at equal speed 1 heading right, 0.5 above the floor: above the goal (s = 0)
    the path is pulled down toward it, far to the side (s = 2) the gated geometry has no say."""
    fab = tf.Fabric([BaseInertia(), GoalShaping(tf.Identity(), lam=2.0, sigma=0.3)])
    goal = torch.zeros(2, 2, dtype=D)
    q = torch.tensor([[0.0, 0.5], [-2.0, 0.5]], dtype=D)
    qd = torch.tensor([[1.0, 0.0], [1.0, 0.0]], dtype=D)
    acc = fab.geometry(q, qd, goal=goal)
    # weighted average: w / (1 + w) * |xd|^2 (x_g - x), w = 2 exp(-s^2 / 0.18)
    w = 2.0 * torch.exp(-torch.tensor([0.0, 4.0], dtype=D) / 0.18)
    expected = (w / (1 + w)).unsqueeze(-1) * (goal - q)
    assert torch.allclose(acc, expected, atol=TIGHT)
    assert float(acc[0, 1]) < -0.3 and abs(float(acc[1, 1])) < 1e-8


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="sigma"):
        GoalShaping(tf.Identity(), sigma=0.0)
    with pytest.raises(ValueError, match="normal"):
        GoalShaping(tf.Identity(), normal=(0.0, 0.0))
    leaf = GoalShaping(tf.Identity(), name="target")
    assert leaf.map.inputs == ("target",)
    with pytest.raises(ValueError, match=r"target must have shape \(1, 2\)"):
        jacobians(leaf.map, torch.zeros(1, 2, dtype=D), torch.zeros(1, 2, dtype=D), target=torch.zeros(1, 3, dtype=D))
