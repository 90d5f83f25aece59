"""The spec algebra (Sec. 3-4): pullback, combination, canonical acceleration, zero-work projection and
energization, each against its defining formula or property."""

import torch
from random_fabrics import D

import torchfabrics as tf
from torchfabrics.spec import mv, solve

TIGHT = 1e-12  # float64 evaluations of the same formula (well-conditioned metrics, O(1) entries)


def random_spec(B=5, m=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    A = torch.randn(B, m, m, generator=g, dtype=D)
    return tf.spec.Spec(A @ A.mT + torch.eye(m, dtype=D), torch.randn(B, m, generator=g, dtype=D)), g


def test_pull_is_eq_4_and_combination_adds():
    spec, g = random_spec()
    J, Jdqd = torch.randn(5, 3, 2, generator=g, dtype=D), torch.randn(5, 3, generator=g, dtype=D)
    pulled = spec.pull(J, Jdqd)
    for b in range(5):  # per sample, written out: J^T M J and J^T (f + M Jdot qd)
        assert torch.allclose(pulled.M[b], J[b].T @ spec.M[b] @ J[b], rtol=TIGHT, atol=TIGHT)
        assert torch.allclose(pulled.f[b], J[b].T @ (spec.f[b] + spec.M[b] @ Jdqd[b]), rtol=TIGHT, atol=TIGHT)
    total = spec + spec
    assert torch.equal(total.M, 2 * spec.M) and torch.equal(total.f, 2 * spec.f)


def test_pulled_accelerations_are_consistent_with_the_map():
    """For a square invertible J the pulled spec's qdd maps to the leaf's xdd: J qdd + Jdot qd = xdd (eq. 4)."""
    spec, g = random_spec(m=2)
    J = torch.randn(5, 2, 2, generator=g, dtype=D) + 3 * torch.eye(2, dtype=D)
    Jdqd = torch.randn(5, 2, generator=g, dtype=D)
    qdd = spec.pull(J, Jdqd).accel()
    assert float((mv(J, qdd) + Jdqd - spec.accel()).abs().max()) < TIGHT


def test_accel_and_from_accel_are_inverse():
    spec, g = random_spec()
    a = spec.accel()
    assert float((mv(spec.M, a) + spec.f).abs().max()) < TIGHT  # M xdd + f = 0
    back = tf.spec.Spec.from_accel(spec.M, a)
    assert float((back.f - spec.f).abs().max()) < TIGHT


def test_energize_conserves_the_energy_and_keeps_the_path():
    """Energizing xdd = -h with (Me, fe) (eq. 42): the result satisfies xd^T (Me xdd + fe) = 0 (zero power, so
    He is constant), and it differs from -h only along xd (the same path, reparameterised)."""
    geometry, g = random_spec(seed=1)
    energy, _ = random_spec(seed=2)
    xd = torch.randn(5, 3, generator=g, dtype=D)
    xdd = geometry.energize(energy, xd).accel()
    power = (xd * (mv(energy.M, xdd) + energy.f)).sum(-1)
    assert float(power.abs().max()) < TIGHT
    diff = xdd - geometry.accel()
    alpha = (diff * xd).sum(-1, keepdim=True) / (xd * xd).sum(-1, keepdim=True)
    assert float((diff - alpha * xd).abs().max()) < 1e-11
    assert torch.allclose(alpha.squeeze(-1), tf.spec.energy_alpha(energy.M, energy.f, xd, geometry.accel()), rtol=1e-10)


def test_projection_does_no_work_and_alpha_vanishes_at_rest():
    spec, g = random_spec(seed=3)
    xd, force = torch.randn(5, 3, generator=g, dtype=D), torch.randn(5, 3, generator=g, dtype=D)
    projected = spec.project(force, xd)
    # Pe g does no work on the energy: xd^T M (M^-1 Pe g) = xd^T Pe g = 0
    assert float((xd * projected.f).sum(-1).abs().max()) < TIGHT
    at_rest = tf.spec.energy_alpha(spec.M, spec.f, torch.zeros_like(xd), force)
    assert torch.equal(at_rest, torch.zeros(5, dtype=D))  # the limit xd -> 0, not NaN


def test_solve_matches_inverse_for_vectors_and_matrices():
    spec, g = random_spec(seed=4)
    rhs = torch.randn(5, 3, 2, generator=g, dtype=D)
    assert float((solve(spec.M, rhs) - torch.linalg.inv(spec.M) @ rhs).abs().max()) < TIGHT
    assert float((solve(spec.M, rhs[..., 0]) - mv(torch.linalg.inv(spec.M), rhs[..., 0])).abs().max()) < TIGHT


def test_unrolled_cholesky_solve_matches_lu_and_is_not_finite_off_positive_definite():
    """``cholesky_solve`` (the compiled fabrics' factorization of small metrics) equals LU on positive definite
    metrics of every size it is used for, and gives non-finite values (the compiled edge check's signal to run
    the eager LU path) for indefinite and singular ones."""
    from torchfabrics.spec import UNROLLED, cholesky_solve

    g = torch.Generator().manual_seed(5)
    for n in range(1, UNROLLED + 1):
        A = torch.randn(6, n, n, generator=g, dtype=D)
        M = A @ A.mT + 0.1 * torch.eye(n, dtype=D)
        rhs = torch.randn(6, n, 3, generator=g, dtype=D)
        want = torch.linalg.solve(M, rhs)
        assert float((cholesky_solve(M, rhs) - want).abs().max()) < 1e-9 * (1 + float(want.abs().max()))
        if n > 1:
            bad = M.clone()
            bad[0] = -bad[0]  # negative definite
            bad[1, :, 0] = bad[1, :, 1] = bad[1, 0, :] = bad[1, 1, :] = 1.0  # two equal rows: singular
            finite = torch.isfinite(cholesky_solve(bad, rhs)).flatten(1).all(1)
            assert finite.tolist() == [False, False, True, True, True, True]
