"""Geometries: every built-in generator is homogeneous of degree 2, so paths do not depend on speed
(Sec. 10.1, measured by arc length); the CHOMP-like geometry's sign is pinned; curvature through polar
coordinates is pinned by straight lines."""

import math

import pytest
import torch
from random_fabrics import D, jacobians, load_example, randers, random_metric

import torchfabrics as tf
from torchfabrics.components import (
    AttractorGeometry,
    BarrierPotential,
    ChompGeometry,
    FinslerRepulsionGeometry,
    GoalOffset,
    Polar,
    RepulsionGeometry,
)

GEOMETRIES = {
    "flat": tf.geometry.Flat(),
    "generator eq. 122": tf.geometry.Generator(lambda x, xd: -(xd * xd).sum(-1, keepdim=True) * x),
    "potential eq. 110": tf.PotentialGeometry(tf.FunctionPotential(lambda x: torch.cos(x).sum(-1)), gain=0.7),
    "barrier eq. 132": tf.PotentialGeometry(BarrierPotential(), gain=0.25),
    "lagrangian (Riemannian)": tf.geometry.LagrangianGeometry(
        tf.Riemannian(random_metric(2, torch.Generator().manual_seed(0)))
    ),
    "lagrangian (Finsler, Thm. 5.8)": tf.geometry.LagrangianGeometry(randers(2, torch.Generator().manual_seed(1))),
    "attractor eq. 153": AttractorGeometry(GoalOffset()).geometry,
    "repulsion eq. 119": RepulsionGeometry((0.0, 0.0), 0.5),
    "chomp eq. 120": ChompGeometry((0.0, 0.0), 0.5),
    "finsler repulsion eq. 121": FinslerRepulsionGeometry((0.0, 0.0), 0.5),
}


@pytest.mark.parametrize("name", GEOMETRIES)
def test_every_geometry_is_homogeneous_of_degree_two(name):
    """h2(x, a xd) = a^2 h2(x, xd) at random points for a in {0.1, 0.5, 2, 7}; float64, relative 1e-12
    (the Finsler one is 1e-10: its metric is inverted numerically)."""
    g = torch.Generator().manual_seed(2)
    x = 2.0 + torch.rand(32, 2, generator=g, dtype=D)  # distances for the barrier, clear of the obstacles
    xd = torch.randn(32, 2, generator=g, dtype=D)
    geometry, tol = GEOMETRIES[name], 1e-10 if "Finsler" in name else 1e-12
    h = geometry(x, xd)
    scale = max(1e-300, float(h.abs().max()))
    for a in (0.1, 0.5, 2.0, 7.0):
        assert float((geometry(x, a * xd) - a * a * h).abs().max()) <= tol * a * a * scale, a


def test_sec_10_1_paths_do_not_depend_on_speed():
    """Fig. 1: each obstacle geometry traces the same path at the paper's two speeds, compared by arc length
    (Hermite-resampled at common stations), and every path stays outside the circle. What remains is RK4's
    error at dt = 0.01: < 1e-6 for eq. 119 and 121; the CHOMP-like geometry speeds particles up near the
    circle, so its error is larger (< 1e-3), and halving dt must shrink it >= 8x (RK4: 16x), showing it is
    integration error and not a different path."""
    fig1 = load_example("fig1_path_consistency")
    starts = (-1.65, -0.15, 0.45, 1.35)  # includes the innermost, hardest starts
    coarse = fig1.compute(0.01, starts, 500, length=5.0)  # 5 units: past the obstacle
    inner = fig1.compute(0.01, starts[1:3], 500, names=[name for name in coarse if "CHOMP" in name], length=5.0)
    for name, result in coarse.items():
        assert result["deviation"] < (1e-3 if "CHOMP" in name else 1e-6), name
        assert result["clearance"] > 0.3, name
    (chomp,) = inner
    fine = fig1.compute(0.005, starts[1:3], 500, names=[chomp], length=5.0)
    assert inner[chomp]["deviation"] > 1e-6  # there is an error to shrink
    assert fine[chomp]["deviation"] < inner[chomp]["deviation"] / 8


def test_chomp_geometry_sign_bends_paths_away():
    """eq. 120 sign pin: with xdd = -h2 = +Me^-1 fe a particle aimed to pass 0.3 from the unit circle swings
    wide (never closer than 1.5); the energy's own geodesics (xdd = -Me^-1 fe) bend toward it (closer than 0.3)."""
    geometry = ChompGeometry((0.0, 0.0), 1.0)
    q0, qd0 = torch.tensor([[-4.0, 1.3]], dtype=D), torch.tensor([[1.0, 0.0]], dtype=D)
    ours, _ = tf.rollout(lambda q, qd: -geometry(q, qd), q0, qd0, 0.01, 800)
    geodesic, _ = tf.rollout(lambda q, qd: geometry(q, qd), q0, qd0, 0.01, 800)
    clearance = lambda qs: float((torch.sqrt((qs * qs).sum(-1)) - 1).min())  # noqa: E731
    assert clearance(ours) > 1.5
    assert clearance(geodesic) < 0.29


def polar_state(B=16, seed=3):
    g = torch.Generator().manual_seed(seed)
    angle = (torch.rand(B, generator=g, dtype=D) - 0.5) * 2.0
    radius = 1.0 + torch.rand(B, generator=g, dtype=D)
    return torch.stack([radius * angle.cos(), radius * angle.sin()], -1), torch.randn(B, 2, generator=g, dtype=D)


def test_cartesian_straight_lines_through_polar_coordinates():
    """The flat Cartesian geometry written in polar coordinates is the geodesic spray of G = diag(1, r^2)
    (r_dd = r theta_d^2, theta_dd = -2 r_d theta_d / r). Pulled back through ``Polar`` it must give qdd = 0
    (the curvature term Jdot qd cancels it exactly; a wrong sign would give -2 J^-1 Jdot qd), and the
    energized fabric's paths are straight lines (max distance from the initial line < 1e-9 over 1 s, RK4)."""
    energy = tf.Riemannian(lambda x: torch.diag_embed(torch.stack([torch.ones_like(x[..., 0]), x[..., 0] ** 2], -1)))
    fabric = tf.Fabric([tf.Leaf(Polar(), energy, tf.geometry.LagrangianGeometry(energy))])
    q, qd = polar_state()
    assert float(fabric.geometry(q, qd).abs().max()) < 1e-12
    assert float(fabric(q, qd).abs().max()) < 1e-12
    qs, _ = tf.rollout(fabric, q, 0.3 * qd, dt=0.01, steps=100)
    direction = qd / torch.sqrt((qd * qd).sum(-1, keepdim=True))
    offset = qs - q[:, None]  # (B, T, 2)
    across = offset[..., 0] * direction[:, None, 1] - offset[..., 1] * direction[:, None, 0]
    assert float(across.abs().max()) < 1e-9


def test_flat_polar_geometry_moves_linearly_in_polar_coordinates():
    """The flat geometry in the polar leaf (r_dd = 0, theta_dd = 0), pulled back, makes r and theta change
    linearly in time: after 1 s (RK4, dt = 0.01) r = r0 + r_d0 t and theta = theta0 + theta_d0 t to 1e-9."""
    polar = Polar()
    fabric = tf.Fabric([tf.Leaf(polar, tf.Euclidean(), tf.geometry.Flat())])
    q, qd = polar_state(seed=4)
    qd = 0.2 * qd
    x0, J, _ = jacobians(polar, q, qd)
    xd0 = (J @ qd.unsqueeze(-1)).squeeze(-1)
    qs, _ = tf.rollout(fabric.geometry, q, qd, dt=0.01, steps=100)
    assert float((polar(qs[:, -1]) - (x0 + xd0)).abs().max()) < 1e-9
    assert float(x0[:, 1].abs().max() + xd0[:, 1].abs().max()) < math.pi  # theta stayed off the cut
