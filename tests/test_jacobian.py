"""Structured Jacobians and the transform-tree pullback equal the dense ("star-shaped") computation.

Every map's ``linearize`` gives the same x, J qd and Jdot qd as its dense ``jacobians``; every structured
Jacobian applies, densifies and pulls specs back exactly like its dense matrix; and a whole fabric's root spec,
assembled along the tree (spaces summed per map, sphere distances pulled to their points first, dense rows
stacked), equals sum_i J_i^T M_i J_i computed leaf by leaf from the public ``jacobians`` and energies. All in
float64: the two computations differ only by rounding (relative 1e-10 leaves ~1e5 ulps of room).
"""

import pytest
import torch
from random_fabrics import D, SineMap, SineMetric, jacobians

import torchfabrics as tf
from torchfabrics import presets
from torchfabrics.components import (
    GoalOffset,
    LimitMargins,
    PlaneDistance,
    Polar,
    SelfCollisionDistance,
    SphereDistance,
    Spheres,
)
from torchfabrics.jacobian import (
    ChainJacobian,
    ConstantJacobian,
    DenseJacobian,
    IdentityJacobian,
    PointRows,
    assemble,
    full_metric,
)
from torchfabrics.maps import Context
from torchfabrics.robots import PlanarArm, load_panda

REL = 1e-10


def close(got, want, what: str) -> None:
    err = float((got - want).abs().max())
    assert err <= REL * max(1.0, float(want.abs().max())), f"{what}: {err:.2e}"


def metrics(B: int, m: int, g: torch.Generator) -> dict:
    """A diagonal, a full (symmetric) and a None metric of an m-dim task space."""
    A = torch.randn(B, m, m, generator=g, dtype=D)
    return {"diagonal": torch.rand(B, m, generator=g, dtype=D), "full": A @ A.mT, "none": None}


def panda_case(B: int = 5):
    robot = load_panda()
    g = torch.Generator().manual_seed(0)
    q = robot.ready + 0.3 * (2 * torch.rand(B, 7, generator=g, dtype=D) - 1)
    qd = 0.5 * torch.randn(B, 7, generator=g, dtype=D)
    centers = torch.tensor([[0.6, 0.35, 0.3], [0.1, -0.45, 0.5], [0.75, 0.0, 0.8]], dtype=D).expand(B, 3, 3)
    mask = torch.tensor([[True, True, False]]).expand(B, 3)  # a padded slot
    spheres = Spheres(centers.clone(), torch.tensor([0.08, 0.07, 0.08], dtype=D).expand(B, 3).clone(), mask)
    return robot, q, qd, spheres


def maps_and_states():
    """(name, map, q, qd, inputs) for every map with a structured linearize."""
    g = torch.Generator().manual_seed(1)
    q2, qd2 = torch.randn(6, 2, generator=g, dtype=D), torch.randn(6, 2, generator=g, dtype=D)
    circles = Spheres(
        torch.tensor([[[4.0, 0.0], [0.0, -4.0], [9.0, 9.0]]], dtype=D).expand(6, 3, 2), torch.ones(6, 3, dtype=D)
    )
    arm = PlanarArm()
    qa = 0.5 * torch.randn(6, 3, generator=g, dtype=D)
    far = Spheres(torch.tensor([[[5.0, 1.0], [-4.0, 3.0]]], dtype=D).expand(6, 2, 2), 0.5 * torch.ones(6, 2, dtype=D))
    robot, q, qd, spheres = panda_case(6)
    s = robot.spheres
    goal = {"goal": torch.randn(6, 3, generator=g, dtype=D)}
    return [
        ("identity", tf.Identity(), q2, qd2, {}),
        ("limits", LimitMargins([-9.0] * 2, [9.0] * 2), q2, qd2, {}),
        ("goal offset", GoalOffset(), q2, qd2, {"goal": torch.randn(6, 2, generator=g, dtype=D)}),
        ("point-mass spheres", SphereDistance(dim=2), q2, qd2, {"obstacles": circles}),
        ("planar-arm spheres", SphereDistance(arm.link_points(2), dim=2), qa, qd2.new_ones(6, 3), {"obstacles": far}),
        ("panda points", robot.collision_points(), q, qd, {}),
        ("panda tcp goal", GoalOffset() @ robot.end_effector(), q, qd, goal),
        ("panda spheres", SphereDistance(robot.collision_points(), 3, s.radii), q, qd, {"obstacles": spheres}),
        ("panda self-collision", SelfCollisionDistance(robot.collision_points(), s.radii, s.pairs), q, qd, {}),
        ("sine map", SineMap(3, 4, g) @ tf.Identity(), q2.new_ones(6, 3), qd2.new_ones(6, 3), {}),
        ("polar", Polar(center=(-5.0, 0.5)), q2, qd2, {}),
        ("floor heights", PlaneDistance(arm.link_points(2), normal=(0.3, 1.0)), qa, qd2.new_ones(6, 3), {}),
        ("planar joints", arm.joint_points(), qa, qd2.new_ones(6, 3), {}),
        ("planar-arm segments", arm.link_segments(), qa, qd2.new_ones(6, 3), {"obstacles": far}),
        ("panda floor", PlaneDistance(robot.collision_points(), offset=-1.0, dim=3), q, qd, {}),
    ]


@pytest.mark.parametrize("case", maps_and_states(), ids=lambda c: c[0])
def test_every_structured_linearize_matches_autograd(case):
    """``tf.check_map``: x, xd, Jdot qd, J, J v and the structured pullbacks equal forward-mode autograd."""
    name, map_, q, qd, inputs = case
    assert tf.check_map(map_, q, qd, **inputs) < 1e-8, name


def test_check_map_reports_a_wrong_curvature():
    class Wrong(SineMap):
        def linearize(self, ctx):
            lin = super().linearize(ctx)
            return lin._replace(Jdqd=lin.Jdqd * (1 + 1e-6))  # a 1e-6 relative error in Jdot qd

    g = torch.Generator().manual_seed(9)
    q, qd = torch.randn(4, 3, generator=g, dtype=D), torch.randn(4, 3, generator=g, dtype=D)
    with pytest.raises(AssertionError, match="Wrong.linearize: Jdqd differs from autograd"):
        tf.check_map(Wrong(3, 2, g), q, qd)


@pytest.mark.parametrize("case", maps_and_states(), ids=lambda c: c[0])
def test_structured_pullbacks_equal_dense_pullbacks(case):
    """J^T M J and J^T F along the structured J, for diagonal, full and no metric; ``assemble`` of one term."""
    name, map_, q, qd, inputs = case
    J = tf.linearize(map_, q, qd, **inputs).J
    Jd = J.dense()
    B, m, n = Jd.shape
    g = torch.Generator().manual_seed(3)
    F = torch.randn(B, m, 3, generator=g, dtype=D)
    for kind, metric in metrics(B, m, g).items():
        pulled_M, pulled_F = J.pull(metric, F)
        close(pulled_F, Jd.mT @ F, f"{name} {kind} J^T F")
        M, F_root = assemble([(J, metric, F)], n)
        close(F_root, Jd.mT @ F, f"{name} {kind} assembled J^T F")
        if metric is None:
            assert pulled_M is None
            continue
        want = Jd.mT @ full_metric(metric) @ Jd
        close(M, want, f"{name} {kind} assembled J^T M J")
        got = full_metric(pulled_M)
        if got.shape[-1] != n:  # a chain's pull gives the root metric; PointRows stops at its points
            continue
        close(got, want, f"{name} {kind} J^T M J")


def test_block_metrics_pull_like_their_full_matrices():
    """Diagonal blocks (B, P, d, d) through dense, identity, constant and chained Jacobians."""
    g = torch.Generator().manual_seed(4)
    B, P, d, n = 4, 3, 2, 5
    A = torch.randn(B, P, d, d, generator=g, dtype=D)
    blocks = A @ A.mT
    F = torch.randn(B, P * d, 2, generator=g, dtype=D)
    J = torch.randn(B, P * d, n, generator=g, dtype=D)
    S = torch.randn(P * d, n, generator=g, dtype=D)
    outer = (S[:, :, None] * S[:, None, :]).flatten(1)
    full = full_metric(blocks)
    assert float((full.view(B, P, d, P, d).diagonal(dim1=1, dim2=3).permute(0, 3, 1, 2) - blocks).abs().max()) == 0
    for name, jac, dense in (
        ("dense", DenseJacobian(J), J),
        ("constant", ConstantJacobian(S, outer, B), S.expand(B, P * d, n)),
        ("identity", IdentityJacobian(torch.zeros(B, P * d, dtype=D)), torch.eye(P * d, dtype=D).expand(B, -1, -1)),
    ):
        M, F_root = assemble([(jac, blocks, F)], dense.shape[-1])
        close(M, dense.mT @ full @ dense, f"{name} blocks J^T G J")
        close(F_root, dense.mT @ F, f"{name} blocks J^T F")
    rows = PointRows(torch.randn(d, 4, B, P, generator=g, dtype=D))
    chained = ChainJacobian(rows, DenseJacobian(J))
    close(chained.dense(), rows.dense() @ J, "chained rows J")


def star_root(fabric: tf.Fabric, q, qd, inputs):
    """The root spec leaf by leaf from the public dense Jacobians and energies: M, [f_h, f_e, d_q psi] (psi: the
    forcing terms' and the barrier leaves' rest potentials)."""
    n = q.shape[-1]
    M = torch.zeros(q.shape[0], n, n, dtype=D)
    F = torch.zeros(q.shape[0], n, 3, dtype=D)
    mv = lambda A, v: (A @ v.unsqueeze(-1)).squeeze(-1)  # noqa: E731
    for leaf in fabric.leaves:
        x, J, Jdqd = jacobians(leaf.map, q, qd, **{k: inputs[k] for k in leaf.map.inputs})
        xd = mv(J, qd)
        Me, fe, _ = leaf.energy(x, xd)
        Me = torch.diag_embed(Me) if Me.ndim == 2 else Me
        h2 = torch.zeros_like(x) if leaf.geometry is None else leaf.geometry(x, xd)
        M += J.mT @ Me @ J
        F[..., 0] += mv(J.mT, mv(Me, h2 + Jdqd))
        F[..., 1] += mv(J.mT, fe + mv(Me, Jdqd))
        if getattr(leaf, "rest", None) is not None:  # a barrier's rest potential (no activation switch here)
            F[..., 2] += mv(J.mT, leaf.rest.gradient(x))
    for term in fabric.forcing:
        x, J, _ = jacobians(term.map, q, qd, **{k: inputs[k] for k in term.map.inputs})
        F[..., 2] += mv(J.mT, term.potential.gradient(x))
    return M, F


def point_mass_fabric():
    """The preset with rest barriers on limits and obstacles and no speed control."""
    return presets.point_mass_fabric(presets.PointMassFabric(rest_barrier=0.4, speed=None))


def test_point_mass_fabric_tree_equals_star():
    g = torch.Generator().manual_seed(5)
    B = 7
    q = torch.rand(B, 2, generator=g, dtype=D) + torch.tensor([1.5, 2.0], dtype=D)
    qd = torch.randn(B, 2, generator=g, dtype=D)
    centers = torch.tensor([[-1.0, 0.0], [0.0, -1.5], [-2.0, -2.0]], dtype=D).expand(B, 3, 2).clone()
    inputs = {
        "goal": torch.randn(B, 2, generator=g, dtype=D),
        "obstacles": Spheres(centers, 0.3 * torch.ones(B, 3, dtype=D)),
    }
    fabric = point_mass_fabric()
    M, F, *_ = fabric._pull(Context(q, qd, inputs), False)
    M_star, F_star = star_root(fabric, q, qd, inputs)
    close(M, M_star, "point mass M")
    close(F, F_star, "point mass [f_h, f_e, force]")


def test_panda_fabric_tree_equals_star():
    """The full Panda reaching fabric (limits, posture, TCP attractor, sphere obstacles with a masked slot,
    self-collision) and a random Riemannian leaf on a composed map."""
    robot, q, qd, spheres = panda_case()
    fabric = presets.panda_fabric(robot, presets.ReachingFabric(activation=None))  # the star sums unswitched leaves
    g = torch.Generator().manual_seed(6)
    extra = tf.Leaf(SineMap(3, 4, g) @ robot.end_effector(), SineMetric(4, g))
    fabric = tf.Fabric([*fabric.leaves, extra], list(fabric.forcing), fabric.damping, fabric.speed)
    inputs = {"goal": torch.tensor([[0.45, 0.2, 0.4]], dtype=D).expand(q.shape[0], 3), "obstacles": spheres}
    M, F, *_ = fabric._pull(Context(q, qd, inputs), False)
    M_star, F_star = star_root(fabric, q, qd, inputs)
    close(M, M_star, "panda M")
    close(F, F_star, "panda [f_h, f_e, force]")
