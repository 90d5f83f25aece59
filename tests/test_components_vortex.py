"""Random vortices (eq. 145-148): the radial switch, its gradient, the summed metric and the metric-weighted
vortex geometry; homogeneity, zero work, positive semidefinite priority, bad input."""

import pytest
import torch

import torchfabrics as tf
from torchfabrics.components import BaseInertia, VortexSwitch, Vortices
from torchfabrics.energy import lagrangian_terms

D = torch.float64
TIGHT = 1e-10  # float64 agreement of two exact formulas (~1e-15 rounding on O(1) numbers)


def two_vortices(mass=0.5):
    return Vortices([[0.0, 0.0], [1.5, 0.0]], signs=[1.0, -1.0], magnitudes=[2.0, 6.0], radius=1.0, mass=mass)


def test_switch_values_and_gradient_match_the_formula_and_autograd():
    switch = VortexSwitch([[0.0, 0.0]], radius=2.0)
    x = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, -1.5], [2.5, 0.0]], dtype=D)
    s, ds = switch(x)
    assert torch.allclose(s[:, 0], torch.tensor([1.0, 0.25, 0.0625, 0.0], dtype=D), atol=TIGHT)  # (1 - rho / r)^2
    torch.manual_seed(0)
    y = (0.3 + torch.rand(8, 2, dtype=D)) * torch.tensor([1.0, -1.0], dtype=D)  # inside, away from the centre
    yg = y.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(switch(yg)[0].sum(), yg)
    assert torch.allclose(switch(y)[1][:, 0], grad, atol=TIGHT)
    assert torch.equal(ds[0, 0], torch.zeros(2, dtype=D)) and torch.equal(ds[3, 0], torch.zeros(2, dtype=D))


def test_energy_terms_equal_the_general_euler_lagrange_terms():
    """Le = m sum_j s_j |xd|^2 (eq. 147): metric 2 m sum_j s_j I, by the Isotropic fast path == by autograd."""
    leaf = two_vortices(mass=0.5)
    torch.manual_seed(1)
    x = torch.tensor([[0.4, 0.3], [1.2, -0.2], [0.8, 0.1], [3.0, 3.0]], dtype=D)
    xd = torch.randn(4, 2, dtype=D)
    M, f, H = leaf.energy(x, xd)
    s = leaf.energy.weight.switch

    def L(x_, v):
        return 0.5 * s(x_[None])[0].sum() * (v * v).sum()  # m = 0.5: m sum s |v|^2

    Ma, fa, Ha = lagrangian_terms(L, x, xd)
    for got, want in ((M, Ma), (f, fa), (H, Ha)):
        assert torch.allclose(got, want, atol=TIGHT)
    assert torch.equal(M[3], torch.zeros(2, 2, dtype=D))  # outside every vortex: no priority
    assert bool((torch.linalg.eigvalsh(M) >= 0).all())  # positive semidefinite everywhere


def test_geometry_is_homogeneous_does_no_work_and_turns_by_the_sign():
    leaf = two_vortices()
    torch.manual_seed(2)
    x = torch.tensor([[0.3, 0.2], [1.7, 0.4], [0.75, 0.0], [5.0, 0.0]], dtype=D)
    xd = torch.randn(4, 2, dtype=D)
    h2 = leaf.geometry(x, xd)
    for a in (0.5, 2.0, 9.0):
        assert torch.allclose(leaf.geometry(x, a * xd), a * a * h2, atol=TIGHT)
    assert torch.allclose((h2 * xd).sum(-1), torch.zeros(4, dtype=D), atol=TIGHT)  # R xd is orthogonal to xd
    speed, turned = xd.norm(dim=-1, keepdim=True), torch.stack([-xd[:, 1], xd[:, 0]], -1)
    assert torch.allclose(h2[0], 2.0 * speed[0] * turned[0], atol=TIGHT)  # only vortex 0 (+, f = 2)
    assert torch.allclose(h2[1], -6.0 * speed[1] * turned[1], atol=TIGHT)  # only vortex 1 (-, f = 6)
    # midway both switches are 1/4: the metric-weighted average (2 - 6) / 2 = -2 (Prop. 6.2)
    assert torch.allclose(h2[2], -2.0 * speed[2] * turned[2], atol=TIGHT)
    assert torch.equal(h2[3], torch.zeros(2, dtype=D))


def test_a_particle_entering_a_vortex_circles_with_its_sign():
    """Unforced and energized: inside a + vortex the path turns counter-clockwise (angular momentum about
    the centre grows positive), inside a - vortex clockwise; outside, straight lines."""
    fab_pos = tf.Fabric([BaseInertia(), Vortices([[0.0, 0.0]], [1.0], [5.0], mass=1.0)])
    fab_neg = tf.Fabric([BaseInertia(), Vortices([[0.0, 0.0]], [-1.0], [5.0], mass=1.0)])
    q, qd = torch.tensor([[-0.5, 0.0]], dtype=D), torch.tensor([[1.0, 0.0]], dtype=D)
    for fab, sign in ((fab_pos, 1.0), (fab_neg, -1.0)):
        qs, qds = tf.rollout(fab, q, qd, dt=0.005, steps=100)
        momentum = qs[0, :, 0] * qds[0, :, 1] - qs[0, :, 1] * qds[0, :, 0]  # x vy - y vx, 0 at the start
        assert sign * float(momentum[-1]) > 0.1  # measured 0.174 (for both signs)
    far = tf.Fabric([BaseInertia(), Vortices([[0.0, 0.0]], [1.0], [5.0])])
    qs, _ = tf.rollout(far, torch.tensor([[3.0, 2.0]], dtype=D), qd, dt=0.01, steps=50)
    assert float(qs[0, :, 1].sub(2.0).abs().max()) < TIGHT  # y stays 2: never within r = 1 of the centre


def test_random_vortices_are_reproducible_and_in_range():
    a = Vortices.random(30, (-4.0, -2.0), (4.0, 2.0), generator=torch.Generator().manual_seed(7))
    b = Vortices.random(30, (-4.0, -2.0), (4.0, 2.0), generator=torch.Generator().manual_seed(7))
    centers, strength = a.energy.weight.switch.centers, a.geometry.strength
    assert torch.equal(centers, b.energy.weight.switch.centers) and torch.equal(strength, b.geometry.strength)
    assert bool((centers.abs() <= torch.tensor([4.0, 2.0], dtype=D)).all())
    assert bool(((strength.abs() >= 2.0) & (strength.abs() <= 10.0)).all())  # f ~ U(2, 10)
    assert bool((strength > 0).any() and (strength < 0).any())


def test_bad_vortex_input_is_rejected():
    with pytest.raises(ValueError, match="centers"):
        Vortices([[0.0, 0.0, 0.0]], [1.0], [2.0])
    with pytest.raises(ValueError, match="signs"):
        Vortices([[0.0, 0.0]], [0.5], [2.0])
    with pytest.raises(ValueError, match="magnitudes"):
        Vortices([[0.0, 0.0]], [1.0], [-2.0])
    with pytest.raises(ValueError, match="radius"):
        Vortices([[0.0, 0.0]], [1.0], [2.0], radius=0.0)
    with pytest.raises(ValueError, match="count"):
        Vortices.random(0)
    with pytest.raises(ValueError, match=r"x must have shape \(B, 2\)"):
        two_vortices().geometry(torch.zeros(1, 3, dtype=D), torch.zeros(1, 3, dtype=D))
