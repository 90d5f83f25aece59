"""Energies: the autograd Euler-Lagrange terms equal hand-derived ones, and every fast path (Riemannian,
DiagonalRiemannian, Euclidean, Isotropic, the barrier energy) equals the general ``lagrangian_terms`` /
``elementwise_lagrangian_terms`` of its own Lagrangian."""

import torch
from random_fabrics import CosinePotential, D, SineMetric, SoftDistance, randers, random_metric

import torchfabrics as tf
from torchfabrics.components import BarrierEnergy, RBFWeight
from torchfabrics.energy import elementwise_lagrangian_terms, lagrangian_terms

TIGHT = 1e-12  # two exact float64 evaluations of the same derivatives


def close(a, b, tol=TIGHT):
    return float((a - b).abs().max()) < tol * max(1.0, float(b.abs().max()))


def sample(B=7, m=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(B, m, generator=g, dtype=D), torch.randn(B, m, generator=g, dtype=D)


def test_lagrangian_terms_match_hand_derivation():
    """L = 1/2 (1 + x0^2) xd0^2 + x1 xd0 xd1. By hand: p = (( 1 + x0^2) xd0 + x1 xd1, x1 xd0), so
    M = [[1 + x0^2, x1], [x1, 0]]; d/dt p - dL/dx - M xdd = (2 x0 xd0^2 + xd1^2 - x0 xd0^2, xd1 xd0 - xd0 xd1),
    i.e. f = (x0 xd0^2 + xd1^2, 0); and H = p . xd - L = L (a quadratic form in xd)."""
    x, xd = sample(m=2)

    def L(x, v):
        return 0.5 * (1 + x[0] ** 2) * v[0] ** 2 + x[1] * v[0] * v[1]

    M, f, H = lagrangian_terms(L, x, xd)
    x0, x1, v0, v1 = x[:, 0], x[:, 1], xd[:, 0], xd[:, 1]
    M_hand = torch.stack([torch.stack([1 + x0**2, x1], -1), torch.stack([x1, 0 * x1], -1)], 1)
    f_hand = torch.stack([x0 * v0**2 + v1**2, 0 * x0], -1)
    H_hand = 0.5 * (1 + x0**2) * v0**2 + x1 * v0 * v1
    assert close(M, M_hand) and close(f, f_hand) and close(H, H_hand)


def test_riemannian_fast_path_equals_general_terms():
    G = random_metric(3, torch.Generator().manual_seed(1))
    x, xd = sample()
    fast = tf.Riemannian(G)(x, xd)
    general = lagrangian_terms(tf.Riemannian(G).lagrangian, x, xd)
    assert all(close(a, b) for a, b in zip(fast, general, strict=True))


def test_switched_riemannian_equals_general_terms_on_both_sides_of_the_switch():
    G = random_metric(3, torch.Generator().manual_seed(2))
    energy = tf.Riemannian(G, switch=lambda x, xd: (xd[..., 0] < 0).to(xd.dtype))
    x, xd = sample(B=16)
    fast, general = energy(x, xd), lagrangian_terms(energy.lagrangian, x, xd)
    assert all(close(a, b) for a, b in zip(fast, general, strict=True))
    off = xd[:, 0] >= 0
    assert bool(off.any()) and float(fast[0][off].abs().max()) == 0.0  # switched off: no metric at all


def test_diagonal_riemannian_equals_elementwise_and_general_terms():
    energy = tf.energy.DiagonalRiemannian(lambda x: 1.5 + torch.sin(x))
    x, xd = sample()
    g, f, H = energy(x, xd)
    ge, fe, He = elementwise_lagrangian_terms(energy.lagrangian, x, xd)
    M, fg, Hg = lagrangian_terms(lambda x_, v: energy.lagrangian(x_, v).sum(-1), x, xd)
    assert close(g, ge) and close(f, fe) and close(H, He)
    assert close(torch.diag_embed(g), M) and close(f, fg) and close(H, Hg)


def test_barrier_energy_equals_general_terms():
    energy = BarrierEnergy(lam=0.25)
    x, xd = sample(B=20)
    x = x.abs() + 0.1  # distances are positive
    ours = energy(x, xd)
    general = elementwise_lagrangian_terms(energy.lagrangian, x, xd)
    assert all(close(a, b) for a, b in zip(ours, general, strict=True))


def test_euclidean_and_isotropic_equal_general_terms_and_their_diagonal_terms():
    x, xd = sample()
    for energy in (tf.Euclidean(2.5), tf.energy.Isotropic(RBFWeight())):
        M, f, H = energy(x, xd)
        Mg, fg, Hg = lagrangian_terms(lambda x_, v, e=energy: e.lagrangian(x_[None], v[None])[0], x, xd)
        assert close(M, Mg) and close(f, fg) and close(H, Hg)
        diag, fd, Hd = energy.terms(x, xd)  # the fabric's diagonal fast path
        assert diag.shape == xd.shape and close(torch.diag_embed(diag), M) and close(fd, f) and close(Hd, H)


def test_finsler_hamiltonian_is_its_lagrangian_and_metric_is_homogeneous():
    """For Le = 1/2 Lg^2 with Lg homogeneous of degree 1: He = Le (eq. 65) and M(x, a xd) = M(x, xd) (a > 0)."""
    energy = randers(3, torch.Generator().manual_seed(3))
    x, xd = sample()
    M, f, H = energy(x, xd)
    assert close(H, energy.lagrangian(x, xd), 1e-11)
    for a in (0.3, 4.0):
        Ma, fa, _ = energy(x, a * xd)
        assert close(Ma, M, 1e-11) and close(fa, a * a * f, 1e-11)
    assert bool((torch.linalg.eigvalsh(M) > 0).all())  # the Randers metric is positive definite


def test_lagrangian_elementwise_equals_summed_general_terms():
    energy = tf.Lagrangian(lambda x, v: 0.5 * torch.exp(x) * v**2 + 0.1 * x * v**4, elementwise=True)
    x, xd = sample()
    g, f, H = energy(x, xd)
    M, fg, Hg = lagrangian_terms(lambda x_, v: energy.lagrangian(x_, v).sum(-1), x, xd)
    assert close(torch.diag_embed(g), M) and close(f, fg) and close(H, Hg)


def test_random_test_energies_and_potentials_match_autograd():
    """The analytic random energy and potentials the theory tests use equal autograd of their definitions."""
    g = torch.Generator().manual_seed(5)
    energy = SineMetric(3, g)
    x, xd = sample()
    analytic = energy(x, xd)
    for other in (tf.Riemannian(energy.metric)(x, xd), lagrangian_terms(energy.lagrangian, x, xd)):
        assert all(close(a, b) for a, b in zip(analytic, other, strict=True))
    for potential in (CosinePotential(3, g), SoftDistance(2.0)):
        assert close(potential.gradient(x), tf.FunctionPotential(potential.forward).gradient(x))
