"""Redundancy resolution (eq. 161-163) and its quadratic potential: sign, homogeneity, metric, bad input; the leaf
weighted by a per-call input (``Weighted``, the potential action mode's posture weight)."""

import pytest
import torch

import torchfabrics as tf
from torchfabrics.components import BaseInertia, QuadraticPotential, RedundancyResolution

D = torch.float64
TIGHT = 1e-12  # float64 agreement of two exact formulas on O(1) numbers


def test_quadratic_potential_value_and_gradient():
    psi = QuadraticPotential((1.0, -2.0))
    x = torch.tensor([[1.0, -2.0], [2.0, 0.0]], dtype=D)
    assert torch.allclose(psi(x), torch.tensor([0.0, 2.5], dtype=D), atol=TIGHT)
    xg = x.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(psi(xg).sum(), xg)
    assert torch.allclose(psi.gradient(x), grad, atol=TIGHT)
    assert torch.allclose(QuadraticPotential().gradient(x), x, atol=TIGHT)  # centre None: the origin


def test_geometry_is_the_desired_acceleration_toward_q0_and_homogeneous():
    q0 = torch.tensor([0.5, -1.0, 2.0], dtype=D)
    leaf = RedundancyResolution(q0, lam=2.0)
    torch.manual_seed(0)
    q, qd = torch.randn(5, 3, dtype=D), torch.randn(5, 3, dtype=D)
    h2 = leaf.geometry(q, qd)
    assert torch.allclose(-h2, qd.square().sum(-1, keepdim=True) * (q0 - q), atol=TIGHT)  # qdd = |qd|^2 (q0 - q)
    for a in (0.25, 4.0):
        assert torch.allclose(leaf.geometry(q, a * qd), a * a * h2, atol=TIGHT)
    M, f, _ = leaf.energy(q, qd)
    assert torch.allclose(M, 2.0 * torch.eye(3, dtype=D).expand(5, 3, 3), atol=TIGHT)  # lam I
    assert torch.equal(f, torch.zeros_like(f))


def test_configuration_moves_toward_q0():
    """Sign pin: unforced and energized, a configuration moving tangentially at |q - q0| = 1 is bent toward
    q0 (speed 1: the posture pull lam / (1 + lam) |qd|^2 |q - q0| = 3/4 of the 1 that would hold the circle),
    while without the leaf it runs straight away: after 2 s, 1.28 versus sqrt(1 + 2^2) = 2.24 from q0."""
    q, qd = torch.tensor([[1.0, 0.0]], dtype=D), torch.tensor([[0.0, 1.0]], dtype=D)
    with_rr = tf.Fabric([BaseInertia(), RedundancyResolution((0.0, 0.0), lam=3.0)])
    qs, _ = tf.rollout(with_rr, q, qd, dt=0.01, steps=200)
    flat, _ = tf.rollout(tf.Fabric([BaseInertia()]), q, qd, dt=0.01, steps=200)
    d_rr, d_flat = qs[0].norm(dim=-1), flat[0].norm(dim=-1)
    assert abs(float(d_flat[-1]) - 5**0.5) < TIGHT
    assert bool((d_rr[1:] < d_flat[1:]).all())  # closer to q0 at every step
    assert float(d_rr[-1]) < 0.6 * float(d_flat[-1])  # measured 1.28 / 2.24
    # the sign flipped (h2 = |qd|^2 (q0 - q)) would push away: farther than the flat geometry
    away = tf.Fabric(
        [
            BaseInertia(),
            tf.Leaf(tf.Identity(), tf.Euclidean(3.0), tf.PotentialGeometry(QuadraticPotential((0.0, 0.0)), gain=-1.0)),
        ]
    )
    qa, _ = tf.rollout(away, q, qd, dt=0.01, steps=200)
    assert float(qa[0, -1].norm()) > float(d_flat[-1])


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="lam"):
        RedundancyResolution((0.0, 0.0), lam=0.0)
    with pytest.raises(ValueError, match=r"x must have shape \(B, 2\)"):
        RedundancyResolution((0.0, 0.0)).geometry(torch.zeros(1, 3, dtype=D), torch.zeros(1, 3, dtype=D))
    with pytest.raises(ValueError, match="center must be finite"):
        QuadraticPotential((0.0, float("nan")))


def _posture_fabric(leaf) -> tf.Fabric:
    pull = tf.Forcing(tf.Identity(), QuadraticPotential((1.0, 0.5, -0.5)))
    return tf.Fabric([BaseInertia(), leaf], [pull], tf.Damping(0.5, 0.0)).double()


def test_a_weighted_leaf_is_the_leaf_with_its_metric_scaled_row_by_row():
    """``Weighted(leaf, "w")`` at w is the same leaf with lam times w (its metric, forces and energy scale together),
    row by row in one batch; w = 0 removes it. A barrier leaf or a negative weight is refused."""
    q0 = torch.tensor([0.2, -0.3, 0.4], dtype=D)
    torch.manual_seed(1)
    q, qd = torch.randn(3, 3, dtype=D), torch.randn(3, 3, dtype=D)
    w = torch.tensor([0.25, 1.0, 4.0], dtype=D)
    weighted = _posture_fabric(tf.Weighted(RedundancyResolution(q0, lam=2.0), "w"))
    assert "w" in weighted.inputs
    qdd, info = weighted(q, qd, return_info=True, w=w)
    for i in range(3):
        plain = _posture_fabric(RedundancyResolution(q0, lam=2.0 * float(w[i])))
        ref, ref_info = plain(q[i : i + 1], qd[i : i + 1], return_info=True)
        assert torch.allclose(qdd[i], ref[0], rtol=0, atol=TIGHT)
        assert torch.allclose(info.energy[i], ref_info.energy[0], rtol=0, atol=TIGHT)
        assert torch.allclose(info.M[i], ref_info.M[0], rtol=0, atol=TIGHT)
    without = tf.Fabric([BaseInertia()], list(weighted.forcing), weighted.damping)
    assert torch.allclose(weighted(q, qd, w=torch.zeros(3, dtype=D)), without(q, qd), rtol=0, atol=TIGHT)
    with pytest.raises(ValueError, match="w .a leaf's weight. must be >= 0"):
        weighted(q, qd, w=-w)
    with pytest.raises(ValueError, match="leaf must not be a barrier leaf"):
        tf.Weighted(tf.components.JointLimits([-1.0] * 3, [1.0] * 3), "w")
    with pytest.raises(TypeError, match="weight_input must be an input name"):
        tf.Weighted(RedundancyResolution(q0), "not a name")
