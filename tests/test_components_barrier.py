"""Barriers and joint limits (eq. 130-135): potential and energy terms, boundary limiting, the approach switch,
limit margins and their errors, and a forced fabric that never crosses a limit."""

import pytest
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics.components import (
    BarrierEnergy,
    BarrierLeaf,
    BarrierPotential,
    BaseInertia,
    GoalOffset,
    JointLimits,
    LimitMargins,
    attractor,
)
from torchfabrics.energy import elementwise_lagrangian_terms

D = torch.float64
TIGHT = 1e-10  # float64 agreement of two exact formulas (relative, values up to ~1e6 near the boundary)


def close(a, b, tol=TIGHT):
    return float((a - b).abs().max()) <= tol * max(1.0, float(b.abs().max()))


def test_barrier_potential_gradient_matches_autograd_and_blows_up_at_zero():
    psi = BarrierPotential()  # paper: 0.4, 0.2, 20, 5
    x = torch.tensor([[1e-3, 0.05, 0.5, 2.0, 5.0, 12.0]], dtype=D)
    xg = x.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(psi(xg).sum(), xg)
    assert close(psi.gradient(x), grad)
    assert bool((psi.gradient(x) < 0).all())  # repulsive everywhere: psi decreases away from the boundary
    assert float(psi(x)[0, 0]) > 1e5  # 0.4 / x^2 = 4e5 at x = 1e-3
    # far from the boundary only the SmoothReLU slope is left: psi' -> -a2 a3 = -4 for x << a4, -> 0 for x >> a4
    assert abs(float(psi.gradient(torch.tensor([[2.0]], dtype=D))) + 4.0) < 0.11  # 2 a1 / 8 = 0.1 from 1/x^2
    assert abs(float(psi.gradient(torch.tensor([[12.0]], dtype=D)))) < 1e-3


METRICS = {"complete": lambda x: 0.25 * (1 / x + 0.1 / x**2), "paper": lambda x: 0.25 / x}  # g(x), lam 0.25


@pytest.mark.parametrize("metric", sorted(METRICS))
def test_barrier_energy_terms_match_autograd_and_switch_off_when_receding(metric):
    energy = BarrierEnergy(lam=0.25, metric=metric)
    x = torch.tensor([[0.1, 0.5, 2.0, 0.3]], dtype=D)
    xd = torch.tensor([[-1.0, -0.3, 0.7, 0.0]], dtype=D)  # approaching, approaching, receding, still
    M, f, H = energy(x, xd)
    g = METRICS[metric]
    Ma, fa, Ha = elementwise_lagrangian_terms(lambda x_, v: 0.5 * (v < 0) * g(x_) * v * v, x, xd)
    assert close(M, Ma) and close(f, fa) and close(H, Ha)
    assert torch.equal(M[0, 2:], torch.zeros(2, dtype=D))  # the switch (eq. 135): no priority unless approaching
    assert bool((M[0, :2] > 0).all())


def test_barrier_energy_is_unbounded_approaching_the_boundary():
    """Boundary limiting (Def. 4.14): at a fixed approach speed He = g(x) / 2 grows without bound as x -> 0, as
    lam / (2 x) with the paper's metric and as lam edge / (2 x^2) with the complete one; far from the boundary
    (x >> edge) the two agree."""
    x = torch.logspace(-1, -7, 7, dtype=D)[:, None]
    _, _, H = BarrierEnergy(lam=0.25, metric="paper")(x, -torch.ones_like(x))
    assert close(H, 0.125 / x[:, 0])
    assert bool((H[1:] / H[:-1] > 9.99).all())  # x / 10 -> He * 10
    _, _, H = BarrierEnergy(lam=0.25)(x, -torch.ones_like(x))
    assert close(H, 0.125 * (1 / x[:, 0] + 0.1 / x[:, 0] ** 2))
    assert bool((H[3:] / H[2:-1] > 99).all())  # x / 10 -> He * 100 once x << edge
    far = torch.tensor([[20.0]], dtype=D)
    ratio = BarrierEnergy(lam=0.25)(far, -torch.ones_like(far))[2] / BarrierEnergy(0.25, "paper")(far, -far / 20)[2]
    assert abs(float(ratio) - 1.005) < 1e-12  # 1 + edge / x


def test_barrier_leaf_geometry_repels_and_is_homogeneous():
    leaf = BarrierLeaf(tf.Identity(), gain=0.25)
    x = torch.tensor([[0.2, 1.0, 3.0]], dtype=D)
    xd = torch.tensor([[-0.5, 0.4, -2.0]], dtype=D)
    h2 = leaf.geometry(x, xd)
    assert bool((h2 < 0).all())  # xdd = -h2 > 0: pushed away from x = 0 whichever way it moves
    for a in (0.5, 3.0):
        assert close(leaf.geometry(x, a * xd), a * a * h2)


def test_limit_margins_values_and_errors():
    margins = LimitMargins([-1.0, 0.0], [2.0, 1.0])
    q = torch.tensor([[0.5, 0.25]], dtype=D)
    assert torch.equal(margins(q), torch.tensor([[1.5, 0.75, 1.5, 0.25]], dtype=D))  # [upper - q, q - lower]
    with pytest.raises(ValueError, match="lower < upper"):
        LimitMargins([0.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="lower < upper"):
        JointLimits([2.0], [1.0])
    with pytest.raises(ValueError, match="equal shapes"):
        LimitMargins([0.0, 0.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        LimitMargins([float("-inf")], [1.0])
    one_sided = LimitMargins([-1.0, float("-inf")], [2.0, 1.0], skip_infinite=True)
    assert torch.equal(one_sided(q), torch.tensor([[1.5, 0.75, 1.5]], dtype=D))  # q_2 - lower left out
    with pytest.raises(ValueError, match="at least one must be finite"):
        LimitMargins([float("-inf")], [float("inf")], skip_infinite=True)
    with pytest.raises(ValueError, match="q is outside the limits"):
        margins(torch.tensor([[0.5, 0.25], [2.5, 0.5]], dtype=D))
    with pytest.raises(ValueError, match=r"q must have shape \(B, 2\)"):
        jacobians(margins, torch.zeros(1, 3, dtype=D), torch.zeros(1, 3, dtype=D))


def test_a_start_state_outside_the_limits_is_rejected_by_the_fabric():
    fab = tf.Fabric([BaseInertia(), JointLimits([-1.0, -1.0], [1.0, 1.0])])
    with pytest.raises(ValueError, match="q is outside the limits"):
        fab(torch.tensor([[0.0, 1.0]], dtype=D), torch.zeros(1, 2, dtype=D))  # on the boundary: not interior


def test_joint_limits_hold_against_a_goal_outside_them():
    """The attractor pulls toward (3, 0.2), outside the box [-1, 1]^2: the particles stop inside it, pressed
    against x = 1 (the forcing is finite, the barrier unbounded).
    (A goal that drives particles into a corner of the box is the stiff case: see the fig. 3 example.)"""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    fab = tf.Fabric(
        [BaseInertia(), JointLimits([-1.0, -1.0], [1.0, 1.0]), leaf], [force], tf.Damping(minimum=1.0, gain=0.0)
    )
    B = 6
    angles = torch.arange(B, dtype=D) * (2 * torch.pi / B) + 0.3
    q, qd = torch.zeros(B, 2, dtype=D), 0.5 * torch.stack([angles.cos(), angles.sin()], -1)
    goal = torch.tensor([3.0, 0.2], dtype=D).expand(B, 2)
    qs, qds = tf.rollout(fab, q, qd, dt=0.01, steps=1000, goal=goal)
    margin = (1.0 - qs.abs()).amin((1, 2))
    assert bool((margin > 0.005).all())  # measured 0.0135 .. 0.0150 over every step
    # pressed against the limit nearest the goal (measured 0.9768 .. 0.9787: the complete metric's edge / x^2 term
    # slows the last approach, x decays at most exponentially; 0.985 with the paper's lam / x)
    assert bool((qs[:, -1, 0] > 0.975).all())
    assert float(qds[:, -1, 0].abs().max()) < 0.01  # and no longer moving across it (measured < 2e-3)
