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


def test_a_rollout_stops_at_its_tolerance_and_reports_which_rows_converged():
    """The damped attractor comes to rest at its goal: with a tolerance the rollout stops at the first step where
    every row is at rest (|qd|, |qdd| <= tol), equal to the full rollout up to there; the report says which rows
    converged (none after 5 steps), how many steps were taken and counts the safe steps' substeps. Checkpointed, it
    stops at the same step; a plain accel function and the layer stop too."""
    fabric = attractor_fabric()
    q, qd = torch.randn(3, 2, generator=torch.Generator().manual_seed(0), dtype=D), torch.zeros(3, 2, dtype=D)
    goal = torch.tensor([[0.5, -1.0]], dtype=D)
    full, full_qd, report = tf.rollout(fabric, q, qd, 0.05, 600, goal=goal, return_report=True)
    assert report.converged is None and report.steps == 600 and not bool(report.stalled.any())
    assert bool((report.substeps >= 600).all()) and bool((report.rejected == 0).all())
    tol = 1e-2
    qs, qds, report = tf.rollout(fabric, q, qd, 0.05, 600, goal=goal, tolerance=tol, return_report=True)
    full_qdd = torch.stack([fabric(full[:, k], full_qd[:, k], goal=goal) for k in range(601)], 1)  # (3, 601, 2)
    first = int(torch.nonzero(tf.integrate.at_rest(full_qd, full_qdd, tol).all(0))[0])  # every row at rest
    assert 0 < first < 600 and report.steps == first and qs.shape == (3, first + 1, 2)
    assert torch.equal(qs, full[:, : first + 1]) and bool(report.converged.all())
    assert float((qs[:, -1] - goal).abs().max()) < 0.02
    blocks, _, again = tf.rollout(fabric, q, qd, 0.05, 600, checkpoint_every=7, goal=goal, tolerance=tol,
                                  return_report=True)  # fmt: skip
    assert again.steps == first and torch.equal(blocks, qs)
    short = tf.rollout(fabric, q, qd, 0.05, 5, goal=goal, tolerance=tol, return_report=True)[2]
    assert short.steps == 5 and not bool(short.converged.any())  # not yet at rest after 5 steps
    damped = lambda q, qd: -(q - 1.0) - 2.0 * qd  # noqa: E731  (critically damped, a plain function)
    plain, _, report = tf.rollout(damped, q, qd, 0.05, 2000, "rk4", tolerance=tol, return_report=True)
    assert report.steps < 2000 and bool(report.converged.all()) and float((plain[:, -1] - 1).abs().max()) < 0.02
    layer = tf.FabricLayer(fabric, steps=600, dt=0.05, tolerance=tol)
    assert torch.equal(layer(q, qd, goal=goal)[0], qs)  # the layer stops where the rollout does
    with pytest.raises(ValueError, match="tolerance must be"):
        tf.rollout(fabric, q, qd, 0.05, 5, goal=goal, tolerance=-1.0)
