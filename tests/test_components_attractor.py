"""Goal reaching (eq. 123-125, 153-156): goal offset, weights, the quadrature potential (its autograd
gradient == the analytic one), its bounded gradient, the attractor leaf and the attractor geometry; base
inertia."""

import pytest
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics.components import (
    AttractorGeometry,
    AttractorPotential,
    BaseInertia,
    GoalOffset,
    RBFWeight,
    SwitchWeight,
    attractor,
)

D = torch.float64
TIGHT = 1e-10  # float64 agreement of two exact formulas (~1e-15 rounding on O(1) numbers)


def points(B=32, seed=0, scale=2.0):
    return scale * torch.randn(B, 2, generator=torch.Generator().manual_seed(seed), dtype=D)


def autograd_gradient(potential, x):
    xg = x.clone().requires_grad_(True)
    return torch.autograd.grad(potential(xg).sum(), xg)[0]


def test_goal_offset_is_y_minus_goal_and_checks_the_goal():
    y, goal = points(4), points(4, seed=1)
    x, J, Jdqd = jacobians(GoalOffset(), y, torch.ones_like(y), goal=goal)
    assert torch.equal(x, y - goal) and torch.equal(J, torch.eye(2, dtype=D).expand(4, 2, 2))
    assert torch.equal(Jdqd, torch.zeros_like(y))
    with pytest.raises(ValueError, match=r"goal must have shape \(4, 2\)"):
        GoalOffset()(y, goal=goal[:1])
    with pytest.raises(ValueError, match="goal must be finite"):
        GoalOffset()(y, goal=torch.full_like(y, float("nan")))


@pytest.mark.parametrize(
    "weight", [RBFWeight(), RBFWeight(3.0, 0.1, 2.0), SwitchWeight(), SwitchWeight(2.0, 0.5, 3.0, 1.5)]
)
def test_weight_gradients_match_autograd_and_stay_within_their_range(weight):
    x = points()
    assert torch.allclose(weight.gradient(x), autograd_gradient(weight, x), atol=TIGHT)
    w = weight(x)
    assert bool((w >= weight.m_lo - TIGHT).all() and (w <= weight.m_hi + TIGHT).all())


def test_rbf_weight_is_eq_125():
    w = RBFWeight(m_hi=2.0, m_lo=0.3, a_m=0.75)
    r = torch.tensor([0.0, 1.0, 4.0], dtype=D)
    x = torch.stack([r, torch.zeros_like(r)], -1)
    assert torch.allclose(w(x), 1.7 * torch.exp(-((0.75 * r) ** 2)) + 0.3, atol=TIGHT)


def test_attractor_potential_value_by_quadrature_has_the_analytic_gradient():
    """psi = int_0^|x| w(s) k tanh(a s) ds by 64-point Gauss-Legendre: its autograd gradient equals the
    analytic d psi = w(|x|) k tanh(a |x|) x / |x| (eq. 113-117) to 1e-6 relative (a = 10 makes tanh steep
    near 0, the quadrature's hardest part), and psi(0) = 0."""
    psi = AttractorPotential()  # paper: k 5, a 10, m_hi 2, m_lo 0.3, a_m 0.75
    x = points(64, scale=3.0)
    analytic, by_autograd = psi.gradient(x), autograd_gradient(psi, x)
    assert float((analytic - by_autograd).abs().max()) < 1e-6 * float(analytic.abs().max())
    assert float(psi(torch.zeros(1, 2, dtype=D))) == 0.0
    # radial and increasing away from the goal
    r = torch.linspace(0.1, 6.0, 30, dtype=D)
    values = psi(torch.stack([r, torch.zeros_like(r)], -1))
    assert bool((values.diff() > 0).all())
    assert torch.allclose(psi(torch.stack([torch.zeros_like(r), -r], -1)), values, atol=TIGHT)


def test_the_goal_term_weighs_only_near_the_goal_and_keeps_psi_a_potential():
    """RBFWeight's m_goal exp(-(|x| / r_goal)^2) (``presets.goal_weight``'s extra weight at the goal): w(0) =
    m_hi + m_goal, beyond a few r_goal eq. 125 to 1e-12, the gradient equals autograd; the attractor potential with
    it (the Panda-size constants at weight 100: m_goal = 198, r_goal = 0.05) still has the analytic gradient of its
    quadrature value (1e-6 relative), and m_goal = 0 is eq. 125 bit for bit."""
    plain, bumped = RBFWeight(2.0, 0.3, 0.75), RBFWeight(2.0, 0.3, 0.75, m_goal=198.0, r_goal=0.05)
    x = points(64, scale=0.2)
    assert torch.allclose(bumped.gradient(x), autograd_gradient(bumped, x), atol=1e-9)
    assert float(bumped(torch.zeros(1, 2, dtype=D))) == pytest.approx(200.0, abs=TIGHT)
    far = points(64, scale=3.0)
    far = far[far.norm(dim=-1) > 0.4]
    assert torch.allclose(bumped(far), plain(far), rtol=0, atol=1e-12)
    assert torch.equal(RBFWeight(2.0, 0.3, 0.75, m_goal=0.0)(x), plain(x))
    psi = AttractorPotential(5.0, 10.0, 2.0, 0.3, 0.75, m_goal=198.0, r_goal=0.05)
    for scale in (0.2, 3.0):
        y = points(64, scale=scale)
        analytic, by_autograd = psi.gradient(y), autograd_gradient(psi, y)
        assert float((analytic - by_autograd).abs().max()) < 1e-6 * float(analytic.abs().max())
    with pytest.raises(ValueError, match="m_goal"):
        RBFWeight(m_goal=-1.0)
    with pytest.raises(ValueError, match="r_goal"):
        RBFWeight(r_goal=0.0)


def test_attractor_potential_gradient_is_bounded():
    """A finite potential (Def. 4.3): |d psi| <= k max(m_hi, m_lo) everywhere, including far away and at 0."""
    psi = AttractorPotential(k=5.0, a=10.0, m_hi=2.0, m_lo=0.3)
    x = torch.cat([points(256, scale=10.0), torch.zeros(1, 2, dtype=D), torch.tensor([[1e6, -1e6]], dtype=D)])
    g = psi.gradient(x).norm(dim=-1)
    assert bool(torch.isfinite(g).all()) and float(g.max()) <= 10.0 + TIGHT
    assert float(g[-2]) == 0.0  # at the goal
    assert abs(float(g[-1]) - 5.0 * 0.3) < TIGHT  # far away: k m_lo


def test_attractor_leaf_and_forcing_share_the_map_and_the_metric_is_w_identity():
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    assert leaf.map is goal_map and force.map is goal_map
    x, xd = points(8), points(8, seed=3)
    M, _, _ = leaf.energy(x, xd)
    w = RBFWeight()(x)
    assert torch.allclose(M, w[:, None, None] * torch.eye(2, dtype=D), atol=TIGHT)
    assert bool((torch.linalg.eigvalsh(M) >= 0.3 - TIGHT).all())  # positive definite: w >= m_lo


def test_a_forced_damped_point_comes_to_rest_at_the_goal():
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    fab = tf.Fabric([BaseInertia(), leaf], [force], tf.Damping(map=goal_map), tf.SpeedControl(speed=2.0))
    q, qd, goal = points(6, seed=4), points(6, seed=5, scale=0.5), points(6, seed=6)  # 2.5 .. 5.8 apart
    qs, qds = tf.rollout(fab, q, qd, dt=0.01, steps=1600, goal=goal)
    assert float((qs[:, -1] - goal).norm(dim=-1).max()) < 1e-8  # measured <= 3.2e-12 after 16 s
    assert float(qds[:, -1].norm(dim=-1).max()) < 1e-8  # measured <= 1.1e-11


def test_attractor_geometry_pulls_toward_the_goal_with_a_switched_psd_priority():
    leaf = AttractorGeometry(GoalOffset())  # paper: gain 7, m 1 / 0, rate 25, radius 5, k 1, a 1
    x = torch.tensor([[3.0, 0.0], [0.0, -1.0], [7.0, 0.0]], dtype=D)  # goal offsets
    xd = torch.tensor([[0.0, 1.0], [2.0, 0.0], [1.0, 1.0]], dtype=D)
    h2 = leaf.geometry(x, xd)
    unit = x / x.norm(dim=-1, keepdim=True)
    expected = 7.0 * xd.square().sum(-1, keepdim=True) * torch.tanh(x.norm(dim=-1, keepdim=True)) * unit
    assert torch.allclose(h2, expected, atol=TIGHT)  # xdd = -h2 points at the goal
    M, _, _ = leaf.energy(x, xd)
    eig = torch.linalg.eigvalsh(M)
    assert bool((eig >= 0).all())
    assert float(eig[0].min()) > 0.99 and float(eig[2].max()) < 1e-20  # ~1 inside r = 5, ~0 outside


def test_base_inertia_is_a_flat_constant_metric():
    leaf = BaseInertia(scale=2.5)
    q, qd = points(4), points(4, seed=1)
    M, f, H = leaf.energy(q, qd)
    assert torch.allclose(M, 2.5 * torch.eye(2, dtype=D).expand(4, 2, 2), atol=TIGHT) and torch.equal(f, 0 * f)
    assert torch.allclose(H, 1.25 * qd.square().sum(-1), atol=TIGHT)
    assert leaf.geometry is None  # flat: with it alone, straight lines at constant speed
    qs, qds = tf.rollout(tf.Fabric([leaf]), q, qd, dt=0.1, steps=10)
    assert torch.allclose(qs[:, -1], q + qd, atol=TIGHT) and torch.allclose(qds[:, -1], qd, atol=TIGHT)
    with pytest.raises(ValueError, match="scale"):
        BaseInertia(scale=0.0)
