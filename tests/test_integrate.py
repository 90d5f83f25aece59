"""Integrators and rollouts: convergence orders on an exactly solvable system, rollout == repeated steps,
checkpointed == plain (values and gradients), and gradients through a rollout equal finite differences."""

import math

import pytest
import torch
from random_fabrics import D, SoftDistance

import torchfabrics as tf
from torchfabrics.components import BaseInertia, GoalOffset


def oscillator(q, qd):
    """qdd = -q: q(t) = q0 cos t + qd0 sin t."""
    return -q


def final_error(method: str, dt: float) -> float:
    q0, qd0 = torch.tensor([[1.0, -0.5]], dtype=D), torch.tensor([[0.3, 2.0]], dtype=D)
    qs, _ = tf.rollout(oscillator, q0, qd0, dt, round(2.0 / dt), method)
    exact = q0 * math.cos(2.0) + qd0 * math.sin(2.0)
    return float((qs[:, -1] - exact).abs().max())


@pytest.mark.parametrize(("method", "order"), [("euler", 1), ("semi_implicit", 1), ("rk4", 4)])
def test_convergence_order(method, order):
    """Halving dt divides the global error at t = 2 by 2^order (measured ratio within 25% of it)."""
    ratio = final_error(method, 0.02) / final_error(method, 0.01)
    assert abs(math.log2(ratio) - order) < math.log2(1.25)


def test_rollout_includes_the_start_and_equals_repeated_steps():
    q, qd = torch.randn(3, 2, dtype=D), torch.randn(3, 2, dtype=D)
    qs, qds = tf.rollout(oscillator, q, qd, 0.05, 7, "semi_implicit")
    assert qs.shape == qds.shape == (3, 8, 2)
    assert torch.equal(qs[:, 0], q) and torch.equal(qds[:, 0], qd)
    for _ in range(7):
        q, qd = tf.step(oscillator, q, qd, 0.05, "semi_implicit")
    assert torch.equal(qs[:, -1], q) and torch.equal(qds[:, -1], qd)
    empty, _ = tf.rollout(oscillator, q, qd, 0.05, 0)
    assert empty.shape == (3, 1, 2)


def attractor_fabric() -> tf.Fabric:
    return tf.Fabric([BaseInertia()], [tf.Forcing(GoalOffset(), SoftDistance(2.0))], tf.Damping(minimum=0.5, gain=0.0))


def test_checkpointed_rollout_equals_plain_rollout_with_gradients():
    fabric = attractor_fabric()
    q, qd = torch.randn(4, 2, dtype=D), torch.randn(4, 2, dtype=D)
    results = []
    for every in (0, 3):
        goal = torch.tensor([[0.5, -1.0]], dtype=D).expand(4, 2).clone().requires_grad_(True)
        qs, _ = tf.rollout(fabric, q, qd, 0.05, 10, checkpoint_every=every, goal=goal)
        (grad,) = torch.autograd.grad(qs[:, -1].square().sum(), goal)
        results.append((qs, grad))
    assert torch.equal(results[0][0], results[1][0])
    assert float((results[0][1] - results[1][1]).abs().max()) < 1e-14


def test_gradcheck_through_a_short_rollout():
    """d(final q, qd)/d(q0, qd0, goal) of a 5-step RK4 rollout equals finite differences (gradcheck, float64)."""
    fabric = attractor_fabric()
    q = torch.randn(2, 2, dtype=D, requires_grad=True)
    qd = torch.randn(2, 2, dtype=D, requires_grad=True)
    goal = torch.randn(2, 2, dtype=D, requires_grad=True)

    def final(q, qd, goal):
        qs, qds = tf.rollout(fabric, q, qd, 0.05, 5, goal=goal)
        return qs[:, -1], qds[:, -1]

    assert torch.autograd.gradcheck(final, (q, qd, goal))
