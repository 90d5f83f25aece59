"""Obstacle shapes (``components.shapes``) and the barriers on them (``components.obstacles``, ``barrier``,
``self_collision``): signed distances against exact references and dense surface samples, the cores' normals and
curvatures against autograd, motion, gathering and features, validation, the maps against autograd (time terms
included), the activation switch, culling that changes nothing, and fixed points against a table. float64."""

from __future__ import annotations

import math

import pytest
import torch
from torch.func import jvp

import torchfabrics as tf
from torchfabrics.checks import unchecked
from torchfabrics.components import (
    BarrierLeaf,
    BarrierPotential,
    Boxes,
    Capsules,
    Goal,
    GoalOffset,
    ObstacleAvoidance,
    ObstacleDistance,
    Planes,
    Points,
    SelfCollisionDistance,
    Spheres,
    activation_switch,
)
from torchfabrics.components import obstacles as obstacles_module
from torchfabrics.components.barrier import DistanceRows
from torchfabrics.components.obstacles import ONE_BALL
from torchfabrics.maps import Context
from torchfabrics.presets import reaching_fabric
from torchfabrics.robots import load_panda

D = torch.float64
EXACT = 1e-12  # float64 agreement of two exact formulas on O(1) numbers (m)
KINDS = ("spheres", "capsules", "boxes", "planes", "points")
CLASSES = {"spheres": Spheres, "capsules": Capsules, "boxes": Boxes, "planes": Planes, "points": Points}


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def uniform(g, *shape, low=0.0, high=1.0):
    return low + (high - low) * torch.rand(*shape, generator=g, dtype=D)


def rotation(d: int, g) -> torch.Tensor:
    """A random proper rotation (d, d), det +1 (QR of a Gaussian matrix, signs fixed)."""
    Q, R = torch.linalg.qr(torch.randn(d, d, generator=g, dtype=D))
    Q = Q * torch.sign(torch.diagonal(R))
    if torch.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


# ---------------------------------------------------------------------------------------------------------------------
# random obstacle sets: B = 2 rows, K = 3 slots, slot 2 of row 1 masked (filled with garbage that must not matter)

B, K = 2, 3
MASK = torch.tensor([[True, True, True], [True, True, False]])


def make_set(kind: str, d: int, g, moving: bool = False, mask: bool = True):
    """A random set of ``kind`` in d dimensions, obstacles about 0.2 - 0.5 m in size inside [-1, 1]^d (rotated boxes,
    Points with bare (0) and positive radii, planes with non-unit normals)."""
    centers = uniform(g, B, K, d, low=-1.0, high=1.0)
    m = MASK if mask else None
    motion = {}
    if moving:
        motion = {"velocities": uniform(g, B, K, d, low=-0.5, high=0.5),
                  "accelerations": uniform(g, B, K, d, low=-0.5, high=0.5)}
    if kind == "spheres":
        return Spheres(centers, uniform(g, B, K, low=0.2, high=0.5), m, **motion)
    if kind == "capsules":
        half = torch.nn.functional.normalize(torch.randn(B, K, d, generator=g, dtype=D), dim=-1)
        half = half * uniform(g, B, K, 1, low=0.15, high=0.4)
        return Capsules(centers - half, centers + half, uniform(g, B, K, low=0.1, high=0.3), m, **motion)
    if kind == "boxes":
        R = torch.stack([torch.stack([rotation(d, g) for _ in range(K)]) for _ in range(B)])
        return Boxes(centers, uniform(g, B, K, d, low=0.15, high=0.5), R, m, **motion)
    if kind == "planes":
        normals = torch.randn(B, K, d, generator=g, dtype=D)
        scale = uniform(g, B, K, 1, low=0.5, high=3.0)  # not unit: normalized with its offset
        return Planes(normals * scale, uniform(g, B, K, low=-0.5, high=0.5) * scale[..., 0], m, **motion)
    if kind == "points":
        radii = torch.tensor([[0.0, 0.3, 0.2], [0.25, 0.0, 0.1]], dtype=D)
        return Points(centers, radii, m, **motion)
    raise AssertionError(kind)


def slot(s, b: int, k: int) -> dict:
    """The fields of slot (b, k) of set ``s``."""
    return {name: getattr(s, name)[b, k] for name in s.per_obstacle if getattr(s, name) is not None}


# exact references (closed forms written independently of the library), rows of points y (N, d)

def ref_spheres(y, centers, radii):
    return torch.sqrt(((y - centers) ** 2).sum(-1)) - radii


def ref_points(y, points, radii=None):
    return torch.sqrt(((y - points) ** 2).sum(-1)) - (0.0 if radii is None else radii)


def ref_capsules(y, starts, ends, radii):
    """Distance to the segment's closest point (projection clamped to [0, 1]) minus the radius."""
    seg = ends - starts
    t = (((y - starts) * seg).sum(-1) / (seg * seg).sum()).clamp(0.0, 1.0)
    closest = starts + t[:, None] * seg
    return torch.sqrt(((y - closest) ** 2).sum(-1)) - radii


def ref_boxes(y, centers, half_extents, rotations=None):
    """In the box frame p = R^T (y - c): outside, the distance to the projection clamp(p, -h, h); inside, minus the
    distance to the nearest face plane, min_i (h_i - |p_i|)."""
    p = (y - centers) if rotations is None else (y - centers) @ rotations
    projection = torch.maximum(torch.minimum(p, half_extents), -half_extents)
    inside = (p.abs() < half_extents).all(-1)
    outside = torch.sqrt(torch.where(inside, 1.0, ((p - projection) ** 2).sum(-1)))  # (no 0 under the root: autograd)
    depth = (half_extents - p.abs()).amin(-1)
    return torch.where(inside, -depth, outside)


def ref_planes(y, normals, offsets):
    """Signed distance to the orthogonal projection onto the plane {n . x = offset}, positive on the free side."""
    length = torch.sqrt((normals * normals).sum())
    n, o = normals / length, offsets / length
    foot = y - (y @ n - o)[:, None] * n
    return torch.sign(y @ n - o) * torch.sqrt(((y - foot) ** 2).sum(-1))


REFERENCE = {"spheres": ref_spheres, "capsules": ref_capsules, "boxes": ref_boxes, "planes": ref_planes,
             "points": ref_points}


# dense surface samples with a covering radius eps: every surface point lies within eps of a sample, so for any query
# y, dist(y, surface) <= min_s |y - s| <= dist(y, surface) + eps (the samples lie on the surface: the lower bound is
# exact up to rounding)

def ball_samples(center, r, d: int, n: int):
    """(N, d) samples of the sphere |x - c| = r and their covering radius. 3-D: a (theta, phi) grid, dtheta = pi / n,
    dphi = pi / n (2n meridians): a surface point is within r dtheta / 2 along its meridian and r sin(theta) dphi / 2
    along its parallel of a node, eps = r (dtheta + dphi) / 2. 2-D: 4n points on the circle, eps = r (2 pi / 4n) / 2
    (the half arc bounds the chord)."""
    if d == 2:
        phi = torch.arange(4 * n, dtype=D) * (2 * math.pi / (4 * n))
        return center + r * torch.stack([phi.cos(), phi.sin()], -1), r * math.pi / (4 * n)
    theta = torch.linspace(0, math.pi, n + 1, dtype=D)
    phi = torch.arange(2 * n, dtype=D) * (math.pi / n)
    T, P = torch.meshgrid(theta, phi, indexing="ij")
    unit = torch.stack([T.sin() * P.cos(), T.sin() * P.sin(), T.cos()], -1).reshape(-1, 3)
    return center + r * unit, r * (math.pi / n + math.pi / n) / 2


def capsule_samples(a, b, r, d: int, n: int):
    """The capsule's surface: the lateral surface of the cylinder (axial step L / n, n_phi = 2n around: eps_c =
    L / (2n) + r pi / (2n)) and the two end caps' half spheres (every ball sample on the far side of its end's
    plane: eps of ``ball_samples``). In 2-D: two segments offset by +-r and two half circles."""
    axis = b - a
    L = float(torch.sqrt((axis * axis).sum()))
    e = axis / L
    t = torch.linspace(0, 1, n + 1, dtype=D)[:, None]
    if d == 2:
        normal = torch.stack([-e[1], e[0]])
        sides = [a + t * axis + s * r * normal for s in (-1.0, 1.0)]
        eps_side = L / (2 * n)
    else:
        helper = torch.tensor([1.0, 0.0, 0.0], dtype=D) if abs(float(e[0])) < 0.9 else torch.tensor([0.0, 1.0, 0.0],
                                                                                                       dtype=D)
        u = torch.nn.functional.normalize(torch.linalg.cross(e, helper), dim=0)
        w = torch.linalg.cross(e, u)
        phi = torch.arange(2 * n, dtype=D) * (math.pi / n)
        ring = r * (phi.cos()[:, None] * u + phi.sin()[:, None] * w)  # (2n, 3)
        sides = [(a + t[:, None] * axis + ring[None]).reshape(-1, 3)]
        eps_side = L / (2 * n) + r * math.pi / (2 * n)
    cap_a, eps_cap = ball_samples(a, r, d, n)
    cap_b, _ = ball_samples(b, r, d, n)
    caps = [cap_a[(cap_a - a) @ e <= 0], cap_b[(cap_b - b) @ e >= 0]]
    return torch.cat([*sides, *caps]), max(eps_side, eps_cap)


def box_samples(center, h, R, d: int, n: int):
    """Every face of the oriented box, a grid of n + 1 nodes per edge (edges included): a face point is within
    eps = sqrt(sum over the face's axes of (h_j / n)^2) of a node (half the grid step 2 h_j / n per axis)."""
    grids, eps = [], 0.0
    for i in range(d):
        others = [j for j in range(d) if j != i]
        axes = torch.meshgrid(*[torch.linspace(-float(h[j]), float(h[j]), n + 1, dtype=D) for j in others],
                              indexing="ij")
        eps = max(eps, math.sqrt(sum((float(h[j]) / n) ** 2 for j in others)))
        for sign in (-1.0, 1.0):
            face = torch.zeros(*axes[0].shape, d, dtype=D)
            face[..., i] = sign * h[i]
            for j, ax in zip(others, axes, strict=True):
                face[..., j] = ax
            grids.append(face.reshape(-1, d))
    local = torch.cat(grids)
    return center + local @ R.T, eps


def surface_samples(kind: str, fields: dict, d: int, n: int):
    if kind == "spheres":
        return ball_samples(fields["centers"], float(fields["radii"]), d, n)
    if kind == "capsules":
        return capsule_samples(fields["starts"], fields["ends"], float(fields["radii"]), d, n)
    if kind == "boxes":
        return box_samples(fields["centers"], fields["half_extents"], fields["rotations"], d, n)
    if kind == "points":
        r = float(fields["radii"])
        return (fields["points"][None], 0.0) if r == 0 else ball_samples(fields["points"], r, d, n)
    raise AssertionError(kind)


def anchor(kind: str, fields: dict) -> tuple[torch.Tensor, float, float]:
    """A point of the obstacle, a size to draw queries around it and an inner radius: every point within it of the
    anchor is inside (0 for bare points)."""
    if kind == "capsules":
        return 0.5 * (fields["starts"] + fields["ends"]), 0.5 + float(fields["radii"]), float(fields["radii"])
    if kind == "boxes":
        h = fields["half_extents"]
        return fields["centers"], float(h.max()) * 1.6, float(h.min())
    if kind == "planes":
        length = torch.sqrt((fields["normals"] ** 2).sum())
        return fields["normals"] * fields["offsets"] / length**2, 0.8, 0.8
    position = fields["centers"] if kind == "spheres" else fields["points"]
    r = float(fields["radii"])
    return position, max(0.3, 1.6 * r), r


def queries(kind: str, s, d: int, g, per_slot: int = 40) -> torch.Tensor:
    """(B, K per_slot, d): per slot, per_slot / 2 points around its obstacle (mostly outside) and per_slot / 2
    within its inner radius (inside)."""
    rows = []
    for b in range(B):
        parts = []
        for k in range(K):
            center, size, inner = anchor(kind, slot(s, b, k))
            parts.append(center + size * uniform(g, per_slot // 2, d, low=-1.0, high=1.0))
            parts.append(center + 0.99 * inner / math.sqrt(d) * uniform(g, per_slot // 2, d, low=-1.0, high=1.0))
        rows.append(torch.cat(parts))
    return torch.stack(rows)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_signed_distances_equal_exact_references_and_dense_surface_samples(kind, d):
    """Every kind, 2-D and 3-D, rotated boxes, non-unit plane normals, bare and padded points: ``signed_distance``
    (B, P, K) equals an exact closed form (projection onto the segment / box / plane) to 1e-12 m for points inside
    (negative: minus the distance to the surface) and outside (positive), and the brute-force distance to dense
    surface samples within the samplers' covering radius eps (stated in each sampler; 3-D ~5-9 mm, 2-D < 1 mm):
    0 <= min_s |y - s| - |signed distance| <= eps. Masked slots are +inf; query radii subtract."""
    g = gen(10 + 2 * KINDS.index(kind) + d)
    s = make_set(kind, d, g)
    y = queries(kind, s, d, g)  # (B, P, d)
    sd = s.signed_distance(y)  # (B, P, K)
    assert sd.shape == (B, y.shape[1], K)
    assert bool(torch.isinf(sd[1, :, 2]).all()) and bool((sd[1, :, 2] > 0).all())  # the masked slot
    n = {2: 400, 3: 120}[d]
    for b in range(B):
        for k in range(K):
            if not bool(MASK[b, k]):
                continue
            fields = slot(s, b, k)
            exact = REFERENCE[kind](y[b], **fields)
            assert float((sd[b, :, k] - exact).abs().max()) <= EXACT, (b, k)
            inside, outside = int((exact < 0).sum()), int((exact > 0).sum())
            bare = kind == "points" and float(fields["radii"]) == 0
            assert outside >= 10 and (bare or inside >= 10), (b, k, inside, outside)  # both sides are tested
            if kind == "planes":
                continue  # the exact reference is the plane's own closed form
            samples, eps = surface_samples(kind, fields, d, n)
            brute = torch.cdist(y[b], samples, compute_mode="donot_use_mm_for_euclid_dist").amin(-1)
            gap = brute - sd[b, :, k].abs()
            assert float(gap.min()) >= -EXACT, (b, k)  # never farther than an actual surface point
            assert float(gap.max()) <= eps + EXACT, (b, k, float(gap.max()), eps)
    # radii on the query points: (P,) and (B, P)
    r = uniform(g, y.shape[1], low=0.0, high=0.2)
    assert float((s.signed_distance(y, r) - (sd - r[None, :, None])).abs()[torch.isfinite(sd)].max()) <= EXACT
    rb = uniform(g, B, y.shape[1], low=0.0, high=0.2)
    assert float((s.signed_distance(y, rb) - (sd - rb[..., None])).abs()[torch.isfinite(sd)].max()) <= EXACT
    assert bool(torch.isinf(s.signed_distance(y, rb)[1, :, 2]).all())


def component_major(y: torch.Tensor) -> torch.Tensor:
    """(B, P, d) -> (d, 1, B, P), the layout ``Obstacles.core`` takes."""
    return y.permute(2, 0, 1).unsqueeze(1)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_core_normals_and_curvatures_are_the_derivatives_of_the_exact_distance(kind, d):
    """``core`` gives the core distance (surface distance + size), its unit normal n = d dist / dy and, for a
    relative velocity w, w^T H w = d^2/ds^2 dist(y + s w): equal to the gradient and the second directional
    derivative of the exact references by autograd, to 1e-9, at points inside and outside (1 cm or more from the
    core, where the distance is smooth); |n| = 1."""
    g = gen(40 + 2 * KINDS.index(kind) + d)
    s = make_set(kind, d, g)
    y = queries(kind, s, d, g)
    w = torch.randn(*y.shape, generator=g, dtype=D)
    dist, n, quad = s.core(component_major(y), component_major(w))  # (K, B, P), (d, K, B, P), (K, B, P)
    checked = 0
    for b in range(B):
        for k in range(K):
            if not bool(MASK[b, k]):
                continue
            fields = slot(s, b, k)
            size = float(fields.get("radii", 0.0)) if kind in ("spheres", "capsules", "points") else 0.0
            f = lambda p: REFERENCE[kind](p, **fields) + size  # noqa: E731, B023  core distance
            keep = f(y[b]).abs() > 1e-2  # away from the core (a point, a segment: not differentiable there)
            yb, wb = y[b][keep], w[b][keep]
            grad = torch.func.vmap(torch.func.grad(lambda p: f(p[None])[0]))(yb)  # noqa: B023
            second = jvp(lambda t: jvp(lambda u: f(yb + u * wb), (t,), (torch.ones((), dtype=D),))[1],  # noqa: B023
                         (torch.zeros((), dtype=D),), (torch.ones((), dtype=D),))[1]
            assert float((dist[k, b][keep] - f(yb)).abs().max()) <= EXACT
            assert float((n[:, k, b][:, keep].T - grad).abs().max()) <= 1e-9
            assert float((n[:, k, b][:, keep].norm(dim=0) - 1).abs().max()) <= 1e-12
            assert float((quad[k, b][keep] - second).abs().max()) <= 1e-9 * max(1.0, float(second.abs().max()))
            checked += int(keep.sum())
    assert checked >= 150  # 5 slots x 40 points, less those at a core


def shift_of(s, t: torch.Tensor) -> torch.Tensor:
    """(B, K, d): v t + a t^2 / 2 for per-row times t (B,)."""
    t = t.view(-1, 1, 1)
    return s.velocities * t + 0.5 * s.accelerations * t * t


@pytest.mark.parametrize("kind", KINDS)
def test_at_translates_every_obstacle_along_its_motion(kind):
    """``at(t)`` (a float, or one time per row): every position field moves by v t + a t^2 / 2 (a plane's offset by
    n . that, n the normalized normal), velocities become v + a t, the rest stays; so the signed distance of y to the
    moved set is that of y - shift_k to slot k of the set (translation), and at(t1).at(t2) = at(t1 + t2) (to 1e-12).
    A set without velocities and accelerations is returned as it is."""
    g = gen(60 + KINDS.index(kind))
    s = make_set(kind, 3, g, moving=True)
    y = queries(kind, s, 3, g, per_slot=10)
    for t in (torch.full((B,), 0.7, dtype=D), torch.tensor([0.3, 1.1], dtype=D)):
        moved = s.at(0.7) if bool((t == 0.7).all()) else s.at(t)
        shift = shift_of(s, t)
        for name in s.positions:
            assert float((getattr(moved, name) - (getattr(s, name) + shift)).abs().max()) <= EXACT
        if kind == "planes":
            assert float((moved.offsets - (s.offsets + (s.normals * shift).sum(-1))).abs().max()) <= EXACT
            assert torch.equal(moved.normals, s.normals)
        assert float((moved.velocities - (s.velocities + s.accelerations * t.view(-1, 1, 1))).abs().max()) <= EXACT
        assert torch.equal(moved.accelerations, s.accelerations) and torch.equal(moved.mask, s.mask)
        for name in s.per_obstacle:
            if name not in s.positions and not (kind == "planes" and name == "offsets"):
                assert torch.equal(getattr(moved, name), getattr(s, name)), name
        sd = moved.signed_distance(y)
        for k in range(K):
            back = s.signed_distance(y - shift[:, k : k + 1])[..., k]
            finite = torch.isfinite(back)
            assert float((sd[..., k] - back)[finite].abs().max()) <= 1e-11
            assert torch.equal(finite, torch.isfinite(sd[..., k]))
    twice, once = s.at(0.4).at(torch.tensor([0.3, 0.3], dtype=D)), s.at(0.7)
    for name in (*s.positions, "offsets" if kind == "planes" else s.positions[0], "velocities"):
        assert float((getattr(twice, name) - getattr(once, name)).abs().max()) <= EXACT
    still = make_set(kind, 3, g)
    assert still.at(0.5) is still and not still.moving and s.moving


@pytest.mark.parametrize("kind", KINDS)
def test_take_gathers_slots_and_empty_like_is_all_masked(kind):
    """``take(index)`` is the set of the indexed slots of each row (its signed distances are the gathered columns,
    mask and motion gathered along); ``empty_like`` gives masked slots only (every distance +inf)."""
    g = gen(70 + KINDS.index(kind))
    s = make_set(kind, 2, g, moving=True)
    y = queries(kind, s, 2, g, per_slot=6)
    index = torch.tensor([[2, 0], [1, 2]])
    taken = s.take(index)
    sd = s.signed_distance(y)
    assert taken.count == 2
    assert torch.equal(taken.signed_distance(y), torch.take_along_dim(sd, index[:, None], 2))
    assert torch.equal(taken.mask, torch.tensor([[True, True], [True, False]]))
    assert torch.equal(taken.velocities, torch.take_along_dim(s.velocities, index[..., None], 1))
    empty = s.empty_like(B, 4)
    assert empty.count == 4 and not bool(empty.active.any()) and bool(torch.isinf(empty.signed_distance(y)).all())


@pytest.mark.parametrize("kind", KINDS)
def test_features_follow_their_names(kind):
    """``features(center, half, scale, speed)`` (B, K, F) with F = len(feature_names(d)): positions as
    (p - center) / half, lengths / scale, velocities / speed, box axes (the rotation's first d - 1 columns), plane
    normals and offsets seen from ``center``, a last 1; all zeros in empty slots (to 1e-12)."""
    g = gen(80 + KINDS.index(kind))
    d = 3
    s = make_set(kind, d, g, moving=True)
    center, half = torch.tensor([0.1, -0.2, 0.3], dtype=D), torch.tensor([1.0, 2.0, 0.5], dtype=D)
    scale, speed = 0.5, 2.0
    f = s.features(center, half, scale, speed)
    names = type(s).feature_names(d)
    assert f.shape == (B, K, len(names)) and len(set(names)) == len(names)
    col = {name: f[..., i] for i, name in enumerate(names)}
    want = {f"velocity_{c}": s.velocities[..., i] / speed for i, c in enumerate("xyz")}
    want["active"] = torch.ones(B, K, dtype=D)
    xyz = list(enumerate("xyz"))
    if kind in ("spheres", "boxes"):
        want.update({f"center_{c}": (s.centers[..., i] - center[i]) / half[i] for i, c in xyz})
    if kind == "spheres":
        want["radius"] = s.radii / scale
    if kind == "points":
        want.update({f"point_{c}": (s.points[..., i] - center[i]) / half[i] for i, c in xyz})
        want["radius"] = s.radii / scale
    if kind == "capsules":
        want.update({f"start_{c}": (s.starts[..., i] - center[i]) / half[i] for i, c in xyz})
        want.update({f"end_{c}": (s.ends[..., i] - center[i]) / half[i] for i, c in xyz})
        want["radius"] = s.radii / scale
    if kind == "boxes":
        want.update({f"half_extent_{c}": s.half_extents[..., i] / scale for i, c in xyz})
        want.update({f"axis{a}_{c}": s.rotations[..., i, a] for a in range(d - 1) for i, c in xyz})
    if kind == "planes":
        want.update({f"normal_{c}": s.normals[..., i] for i, c in xyz})
        want["offset"] = (s.offsets - s.normals @ center) / scale
    assert set(want) == set(names), set(names) ^ set(want)
    for name, value in want.items():
        got = col[name]
        assert float((got[MASK] - value[MASK]).abs().max()) <= EXACT, name
        assert torch.equal(got[~MASK], torch.zeros_like(got[~MASK])), name
    bare = Points(uniform(g, B, K, d), mask=MASK)  # radii None: bare points, radius feature 0
    assert torch.equal(bare.features(center, half)[..., Points.feature_names(d).index("radius")],
                       torch.zeros(B, K, dtype=D))


def fields_of(s) -> dict:
    import dataclasses

    return {f.name: getattr(s, f.name) for f in dataclasses.fields(s)}


@pytest.mark.parametrize("kind", KINDS)
def test_every_field_is_validated_naming_it(kind):
    """NaN or inf in any field, a wrong shape, an integer dtype or a dtype unlike the first field's raise
    ValueError / TypeError naming the field (``obstacles.<field>``); so do a non-bool mask and motion of the wrong
    shape."""
    g = gen(90 + KINDS.index(kind))
    fields = fields_of(make_set(kind, 3, g, moving=True))
    cls = CLASSES[kind]
    for name, value in fields.items():
        if not isinstance(value, torch.Tensor) or not value.is_floating_point():
            continue
        for bad_value in (float("nan"), float("inf")):
            bad = value.clone()
            bad.view(-1)[0] = bad_value
            with pytest.raises(ValueError, match=rf"obstacles\.{name} must be finite"):
                cls(**{**fields, name: bad})
        with pytest.raises(ValueError, match=rf"obstacles\.{name} must have shape"):
            cls(**{**fields, name: value[0]})  # no batch dim
        with pytest.raises(TypeError, match=rf"obstacles\.{name}"):
            cls(**{**fields, name: value.to(torch.int64)})
        if name != (cls.positions[0] if cls.positions else "normals"):  # the first field sets the dtype
            with pytest.raises(TypeError, match=rf"obstacles\.{name} must have dtype torch.float64"):
                cls(**{**fields, name: value.float()})
    with pytest.raises(ValueError, match=r"obstacles\.velocities must have shape \(2, 3, 3\)"):
        cls(**{**fields, "velocities": fields["velocities"][..., :2]})
    with pytest.raises(ValueError, match=r"obstacles\.accelerations must have shape \(2, 3, 3\)"):
        cls(**{**fields, "accelerations": fields["accelerations"][:, :2]})



@pytest.mark.parametrize(
    "kind", KINDS)
def test_a_bad_mask_raises_naming_the_mask(kind):
    """A mask that is not bool, or not (B, K), raises ValueError naming ``obstacles.mask`` and the shape, for every
    kind (Points with radii too)."""
    g = gen(95)
    fields = fields_of(make_set(kind, 3, g))
    cls = CLASSES[kind]
    with pytest.raises(ValueError, match=r"obstacles\.mask must be a bool tensor of shape \(2, 3\)"):
        cls(**{**fields, "mask": MASK.double()})
    with pytest.raises(ValueError, match=r"obstacles\.mask must be a bool tensor of shape \(2, 3\)"):
        cls(**{**fields, "mask": MASK[:, :2]})


@pytest.mark.parametrize(("kind", "field"), [("spheres", "radii"), ("capsules", "radii"), ("boxes", "half_extents")])
def test_sizes_must_be_positive_where_a_slot_is_active(kind, field):
    """Zero or negative radii / half extents raise ValueError naming the field (in any active slot, any axis); in a
    masked slot they are padding and pass. Points' radii may be 0 (bare points), not negative."""
    g = gen(100)
    fields = fields_of(make_set(kind, 3, g))
    for value in (0.0, -0.1):
        for where in ((0, 0), (1, 1)):
            bad = fields[field].clone()
            bad[where] = value
            with pytest.raises(ValueError, match=rf"obstacles\.{field} must be > 0"):
                CLASSES[kind](**{**fields, field: bad})
        padding = fields[field].clone()
        padding[1, 2] = value  # the masked slot
        CLASSES[kind](**{**fields, field: padding})
    points = fields_of(make_set("points", 3, g))
    Points(**{**points, "radii": torch.zeros(B, K, dtype=D)})
    with pytest.raises(ValueError, match=r"obstacles\.radii must be >= 0"):
        Points(**{**points, "radii": -torch.ones(B, K, dtype=D) * 1e-3})


def test_rotations_must_be_rotations():
    """A reflection (det -1), a scaled or sheared matrix raise ValueError naming ``obstacles.rotations`` and the slot;
    a rotation off by less than the float64 tolerance (1e-9) passes; a masked slot may hold anything."""
    g = gen(101)
    fields = fields_of(make_set("boxes", 3, g))
    R = fields["rotations"]
    reflect = torch.diag(torch.tensor([1.0, 1.0, -1.0], dtype=D))
    shear = torch.eye(3, dtype=D)
    shear[0, 1] = 1e-6
    for bad_matrix in (R[0, 1] @ reflect, 1.01 * R[0, 1], R[0, 1] @ shear, torch.zeros(3, 3, dtype=D)):
        bad = R.clone()
        bad[0, 1] = bad_matrix
        with pytest.raises(ValueError, match=r"obstacles\.rotations must be rotations .* \[\[0, 1\]\]"):
            Boxes(**{**fields, "rotations": bad})
    near = R.clone()
    near[0, 1] = near[0, 1] * (1 + 1e-11)
    Boxes(**{**fields, "rotations": near})
    padding = R.clone()
    padding[1, 2] = R[1, 2] @ reflect  # masked
    Boxes(**{**fields, "rotations": padding})
    flat = fields_of(make_set("boxes", 2, g))
    with pytest.raises(ValueError, match=r"obstacles\.rotations must be rotations"):
        Boxes(**{**flat, "rotations": flat["rotations"] @ torch.diag(torch.tensor([1.0, -1.0], dtype=D))})


def test_plane_normals_nonzero_and_normalized_with_their_offsets():
    """A zero normal raises ValueError naming ``obstacles.normals`` (in an active slot; a masked one may be zero). A
    normal of any length c > 0 with offset c o is the half-space of the unit normal with offset o: its normals are
    stored unit and its signed distances equal the unit plane's (to 1e-12 relative) for c from 1e-3 to 1e3; the
    flipped plane (-n, -o) has the opposite signed distances."""
    g = gen(102)
    unit = torch.nn.functional.normalize(torch.randn(B, K, 3, generator=g, dtype=D), dim=-1)
    offsets = uniform(g, B, K, low=-1.0, high=1.0)
    zero = unit.clone()
    zero[0, 2] = 0.0
    with pytest.raises(ValueError, match=r"obstacles\.normals must be nonzero"):
        Planes(zero, offsets)
    masked_zero = unit.clone()
    masked_zero[1, 2] = 0.0
    Planes(masked_zero, offsets, MASK)
    y = uniform(g, B, 50, 3, low=-2.0, high=2.0)
    reference = Planes(unit, offsets).signed_distance(y)
    assert float((reference - torch.einsum("bpd,bkd->bpk", y, unit) + offsets[:, None]).abs().max()) <= EXACT
    for c in (1e-3, 0.37, 1.0, 25.0, 1e3):
        scale = c * uniform(g, B, K, 1, low=1.0, high=2.0)
        planes = Planes(unit * scale, offsets * scale[..., 0])
        assert float((planes.normals.norm(dim=-1) - 1).abs().max()) <= EXACT
        assert float((planes.signed_distance(y) - reference).abs().max()) <= EXACT * 10
    assert float((Planes(-unit, -offsets).signed_distance(y) + reference).abs().max()) <= EXACT


def test_the_distance_map_checks_its_inputs():
    """The map names what is wrong: an input that is not a set (or a tuple entry that is not: ``obstacles[1]``), a
    set of another dimension or batch, another dtype than q, radii / groups / fixed of the wrong kind or length; and
    a point inside an obstacle (x <= 0) raises naming the point, the slot and the depth."""
    q = torch.tensor([[0.0, 0.0], [2.0, 0.0]], dtype=D)
    ok = Spheres(torch.tensor([[[1.0, 0.0]], [[0.0, 0.0]]], dtype=D), torch.full((2, 1), 0.5, dtype=D))
    dist = ObstacleDistance(dim=2)
    with pytest.raises(TypeError, match="obstacles must be an obstacle set"):
        dist(q, obstacles=torch.zeros(2, 1, 2, dtype=D))
    with pytest.raises(TypeError, match=r"obstacles\[1\] must be an obstacle set"):
        dist(q, obstacles=(ok, "a sphere"))
    with pytest.raises(ValueError, match=r"obstacles\[1\]\.normals must have shape \(2, K, 2\)"):
        dist(q, obstacles=(ok, Planes(torch.ones(2, 1, 3, dtype=D), torch.zeros(2, 1, dtype=D))))
    with pytest.raises(ValueError, match=r"obstacles\.centers must have shape \(2, K, 2\)"):
        dist(q, obstacles=Spheres(ok.centers[:1], ok.radii[:1]).take(torch.zeros(1, 3, dtype=torch.long)))
    with pytest.raises(TypeError, match="obstacles must have dtype torch.float64"):
        dist(q, obstacles=Spheres(ok.centers.float(), ok.radii.float()))
    with pytest.raises(ValueError, match="radii of the points must be >= 0"):
        ObstacleDistance(dim=2, radii=[-0.1])
    with pytest.raises(ValueError, match=r"radii must hold one radius per point \(1\)"):
        ObstacleDistance(dim=2, radii=[0.1, 0.2])(q, obstacles=ok)
    with pytest.raises(ValueError, match="groups must be a 1-D array of non-negative integer group ids"):
        ObstacleDistance(dim=2, groups=[0.5])
    with pytest.raises(ValueError, match="fixed must be a 1-D bool array"):
        ObstacleDistance(dim=2, fixed=[1])
    with pytest.raises(ValueError, match="activation must be a finite number > 0"):
        ObstacleDistance(dim=2, activation=0.0)
    inside = Spheres(torch.tensor([[[1.0, 0.0]], [[2.2, 0.0]]], dtype=D), torch.full((2, 1), 0.5, dtype=D))
    with pytest.raises(ValueError, match=r"inside an obstacle at batch entries \[1\]: point 0 of batch entry 1 is "
                                         r"0\.3 m inside slot 0 of obstacles"):
        dist(q, obstacles=inside)
    with pytest.raises(ValueError, match=r"0\.3 m inside slot 0 of obstacles"):
        ObstacleDistance(dim=2, activation=0.2)(q, obstacles=inside)


# ---------------------------------------------------------------------------------------------------------------------
# the maps against autograd (check_map: x, xd, Jdot qd, J, pullbacks; with moving sets the total time derivatives)

class WavyPoints(tf.TaskMap):
    """A nonlinear points map R^3 -> 4 points in R^d (B, 4 d), within [-0.45, 0.45]^d: y = 0.45 sin(W q + b)."""

    def __init__(self, d: int, g):
        super().__init__()
        self.W = torch.randn(4 * d, 3, generator=g, dtype=D)
        self.b = torch.randn(4 * d, generator=g, dtype=D)

    def forward(self, q):
        return 0.45 * torch.sin(q @ self.W.T + self.b)

    def linearize(self, ctx):  # analytic (checked against autograd below): cheap inside check_map's autograd
        from torchfabrics.jacobian import DenseJacobian, Linearization

        z, w = ctx.q @ self.W.T + self.b, ctx.qd @ self.W.T
        J = 0.45 * torch.cos(z)[..., None] * self.W
        return Linearization(0.45 * torch.sin(z), 0.45 * torch.cos(z) * w, -0.45 * torch.sin(z) * w * w,
                             DenseJacobian(J))


def shell_set(kind: str, d: int, g, rows: int, moving: bool):
    """Obstacles of ``kind`` around the origin (in a shell 0.6 - 1.4 m out; planes 0.5 - 1 m from it, the origin on
    their free side), K = 3 slots, the last masked in odd rows; with ``moving`` random velocities and
    accelerations."""
    direction = torch.nn.functional.normalize(torch.randn(rows, K, d, generator=g, dtype=D), dim=-1)
    centers = direction * uniform(g, rows, K, 1, low=0.6, high=1.4)
    mask = torch.ones(rows, K, dtype=torch.bool)
    mask[1::2, 2] = False
    motion = {}
    if moving:
        motion = {"velocities": uniform(g, rows, K, d, low=-1.0, high=1.0),
                  "accelerations": uniform(g, rows, K, d, low=-1.0, high=1.0)}
    if kind == "spheres":
        return Spheres(centers, uniform(g, rows, K, low=0.1, high=0.35), mask, **motion)
    if kind == "capsules":
        half = torch.nn.functional.normalize(torch.randn(rows, K, d, generator=g, dtype=D), dim=-1) * 0.2
        return Capsules(centers - half, centers + half, uniform(g, rows, K, low=0.05, high=0.2), mask, **motion)
    if kind == "boxes":
        R = torch.stack([torch.stack([rotation(d, g) for _ in range(K)]) for _ in range(rows)])
        return Boxes(centers, uniform(g, rows, K, d, low=0.05, high=0.25), R, mask, **motion)
    if kind == "planes":
        length = uniform(g, rows, K, low=0.5, high=2.0)  # non-unit normals
        return Planes(-direction * length[..., None], -uniform(g, rows, K, low=0.5, high=1.0) * length, mask, **motion)
    radii = torch.where(torch.rand(rows, K, generator=g) < 0.5, 0.0, 0.1).to(D)
    return Points(centers, radii, mask, **motion)


def interior(points: tf.TaskMap, sets, q, radii, d: int, keep: int = 4):
    """The ``keep`` rows of candidates q (B, n) whose points are at least 2 cm outside every obstacle and closest to
    one, with their sets (rows taken) and the gaps (m) of every (row, point, active slot)."""
    from torchfabrics import tree

    y = points(q).view(q.shape[0], -1, d)
    sets = sets if isinstance(sets, tuple) else (sets,)
    gaps = torch.cat([s.signed_distance(y, radii) for s in sets], -1)  # (B, P, sum K)
    nearest = gaps.flatten(1).amin(-1)
    ok = torch.nonzero(nearest > 0.02).flatten()
    ok = ok[torch.argsort(nearest[ok])][:keep]  # the closest interior states
    assert len(ok) == keep, f"only {len(ok)} interior candidates"
    taken = tuple(tree.take(s, ok) for s in sets)
    return q[ok], taken if len(taken) > 1 else taken[0], gaps[ok]


ACTIVATION = 0.5
REST = BarrierPotential(a1=0.05, a2=0.0)  # a rest potential psi = 0.05 / x^2


@pytest.mark.parametrize("moving", [False, True], ids=["static", "moving"])
@pytest.mark.parametrize("activation", [None, ACTIVATION], ids=["dense", "activation"])
@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_check_map_passes_for_every_kind(kind, d, activation, moving):
    """``ObstacleDistance`` on a nonlinear points map (4 points with radii 0.05, groups of 2) and on q itself, every
    kind, with and without an activation distance, static and moving (velocities and accelerations: the time terms
    of xd and Jdot qd): ``check_map`` agrees with autograd of the map and its path in time (rtol 1e-7, atol 1e-9).
    With an activation distance the states hold rows near (< a / 2), in the blend (< a) and beyond it."""
    g = gen(200 + 8 * KINDS.index(kind) + 4 * d + 2 * (activation is None) + moving)
    points = WavyPoints(d, g)
    radii = torch.full((4,), 0.05, dtype=D)
    q, sets, gaps = interior(points, shell_set(kind, d, g, 96, moving), torch.randn(96, 3, generator=g, dtype=D),
                             radii, d)
    qd = torch.randn(*q.shape, generator=g, dtype=D)
    dist = ObstacleDistance(points, dim=d, radii=radii, activation=activation, groups=[0, 0, 1, 1])
    tf.check_map(points, q, qd)
    tf.check_map(dist, q, qd, obstacles=sets)
    if activation is not None:
        live = gaps[torch.isfinite(gaps)]
        assert int((live < activation / 2).sum()) >= 1 and int((live >= activation).sum()) >= 1
        assert int(((live >= activation / 2) & (live < activation)).sum()) >= 1
        rows = tf.linearize(dist, q, qd, obstacles=sets)
        assert bool((rows.J.dense().abs().sum(-1) > 0).any())  # some rows are evaluated (not all culled)
    alone = ObstacleDistance(dim=d, radii=[0.05], activation=activation)
    q1, sets1, _ = interior(tf.Identity(), shell_set(kind, d, g, 64, moving), 0.5 * torch.randn(64, d, generator=g,
                                                                                                  dtype=D), [0.05], d)
    tf.check_map(alone, q1, torch.randn(*q1.shape, generator=g, dtype=D), obstacles=sets1)


def test_check_map_passes_on_a_tuple_of_mixed_kinds():
    """One map over a tuple of every kind at once, static and moving sets mixed (rows: each set's slots after the
    previous set's), with and without an activation distance."""
    g = gen(300)
    points = WavyPoints(3, g)
    radii = torch.full((4,), 0.05, dtype=D)
    sets = tuple(shell_set(kind, 3, g, 160, moving=i % 2 == 0) for i, kind in enumerate(KINDS))
    q, sets, gaps = interior(points, sets, torch.randn(160, 3, generator=g, dtype=D), radii, 3)
    qd = torch.randn(*q.shape, generator=g, dtype=D)
    for activation in (None, ACTIVATION):
        dist = ObstacleDistance(points, dim=3, radii=radii, activation=activation, groups=[0, 0, 1, 1])
        tf.check_map(dist, q, qd, obstacles=sets)
    x = tf.linearize(ObstacleDistance(points, dim=3, radii=radii), q, qd, obstacles=sets).x  # (B, P 5 K)
    ell = torch.cat([s.sizes for s in sets], -1)[:, None] + 0.05  # l = size + r_p (> 0 here): x l = the gap (m)
    gap = x.view(4, 4, 5 * K) * ell
    assert float((gap - gaps)[torch.isfinite(gaps)].abs().max()) <= EXACT  # rows in (point, set, slot) order


def panda_scene(g, rows: int, moving: bool = False):
    """Obstacles of every kind around the Panda's hand at its ready pose (TCP (0.307, 0, 0.487)): ``shell_set``
    moved there (planes 0.5 - 1 m from the TCP, facing it)."""
    tcp = torch.tensor([0.307, 0.0, 0.487], dtype=D)
    sets = []
    for kind in KINDS:
        s = fields_of(shell_set(kind, 3, g, rows, moving))
        if kind == "planes":
            s["offsets"] = s["offsets"] + (s["normals"] * tcp).sum(-1)
        else:
            s.update({name: s[name] + tcp for name in CLASSES[kind].positions})
        sets.append(CLASSES[kind](**s))
    return tuple(sets)


def test_check_map_passes_through_the_pandas_collision_spheres():
    """The Panda's 32 collision spheres (radii, a link's spheres as one group, the base spheres fixed) against every
    kind near its hand, static and moving, with its activation distance 0.3 m and without; and its self-collision
    map (180 pairs) with the activation distance, at random poses near ready."""
    g = gen(301)
    robot = load_panda()
    points, radii = robot.collision_points(), robot.sphere_radii
    q = robot.ready + 0.4 * torch.randn(64, 7, generator=g, dtype=D)
    q = torch.minimum(torch.maximum(q, robot.lower + 0.05), robot.upper - 0.05)
    for moving, activation in ((False, 0.3), (True, 0.3), (True, None)):
        q1, sets, gaps = interior(points, panda_scene(g, 64, moving), q, radii, 3, keep=2)
        dist = ObstacleDistance(points, dim=3, radii=radii, activation=activation)
        tf.check_map(dist, q1, torch.randn(*q1.shape, generator=g, dtype=D), obstacles=sets)
        live = gaps[torch.isfinite(gaps)]
        assert int((live < 0.15).sum()) >= 1 and int((live >= 0.3).sum()) >= 1
    pairs = robot.self_collision_pairs
    with unchecked():  # some random poses touch
        gap = SelfCollisionDistance(points, radii, pairs)(q) * (radii[pairs[:, 0]] + radii[pairs[:, 1]])  # (B, C) m
    ok = torch.nonzero((gap > 0.02).all(-1)).flatten()[:2]
    assert int((gap[ok] < 0.3).sum()) >= 1 and int((gap[ok] >= 0.3).sum()) >= 1  # some pairs culled, some not
    selfc = SelfCollisionDistance(points, radii, pairs, activation=0.3)
    tf.check_map(selfc, q[ok], torch.randn(2, 7, generator=g, dtype=D))


class StaleGoal(GoalOffset):
    """A wrong map: the goal offset that forgets the goal's velocity and acceleration in xd and Jdot qd."""

    def linearize(self, ctx):
        lin = super().linearize(ctx)
        return type(lin)(lin.x, ctx.qd, torch.zeros_like(lin.x), lin.J)


def test_check_map_checks_the_time_terms_of_a_moving_goal():
    """``GoalOffset`` with a moving ``Goal`` (velocity and acceleration), alone and composed with a nonlinear map,
    passes ``check_map``: xd = J qd - v and Jdot qd = Jdot qd - a are the total time derivatives along q + t qd and
    goal(t). A map that forgets the time terms fails it (the check can fail), and passes with a still goal."""
    g = gen(302)
    q, qd = torch.randn(4, 3, generator=g, dtype=D), torch.randn(4, 3, generator=g, dtype=D)
    goal = Goal(torch.randn(4, 3, generator=g, dtype=D), torch.randn(4, 3, generator=g, dtype=D),
                torch.randn(4, 3, generator=g, dtype=D))
    tf.check_map(GoalOffset(), q, qd, goal=goal)
    tf.check_map(GoalOffset() @ WavyPoints(1, g), q, torch.randn(4, 3, generator=g, dtype=D),
                 goal=Goal(goal.position[:, :1].repeat(1, 4), goal.velocity[:, :1].repeat(1, 4),
                           goal.acceleration[:, :1].repeat(1, 4)))
    with pytest.raises(AssertionError, match="StaleGoal.linearize: xd differs from autograd"):
        tf.check_map(StaleGoal(), q, qd, goal=goal)
    with pytest.raises(AssertionError, match="StaleGoal.linearize: Jdqd differs from autograd"):
        tf.check_map(StaleGoal(), q, qd, goal=Goal(goal.position, acceleration=goal.acceleration))
    tf.check_map(StaleGoal(), q, qd, goal=Goal(goal.position))


# ---------------------------------------------------------------------------------------------------------------------
# the activation switch and the switched barrier


def test_activation_switch_is_one_then_a_c2_quintic_then_zero():
    """w(d) = 1 for d <= a / 2 and 0 for d >= a, exactly (and dw = 0 there); between, non-increasing, w(3a/4) = 1/2,
    dw equal to autograd and to central differences (h = 1e-6: to 1e-7). C^1 and C^2 at the knots: the second
    difference (w(k + h) - 2 w(k) + w(k - h)) / h^2 at k = a/2 and k = a is 10 h / (a/2)^3 (it tends to 0 with h,
    as for the quintic; a C^1-only cubic blend would give 6 / (a/2)^2 = 267 for a = 0.3)."""
    a = 0.3
    half = a / 2
    d = torch.linspace(-0.2, 0.6, 8001, dtype=D)
    w, dw = activation_switch(d, a)
    assert torch.equal(w[d <= half], torch.ones_like(w[d <= half]))
    assert torch.equal(w[d >= a], torch.zeros_like(w[d >= a]))
    assert torch.equal(dw[(d <= half) | (d >= a)], torch.zeros_like(dw[(d <= half) | (d >= a)]))
    assert bool((w[1:] <= w[:-1]).all()) and bool(((w >= 0) & (w <= 1)).all())
    assert abs(float(activation_switch(torch.tensor(0.75 * a, dtype=D), a)[0]) - 0.5) <= EXACT
    blend = d[(d > half + 1e-5) & (d < a - 1e-5)]
    h = 1e-6
    fd = (activation_switch(blend + h, a)[0] - activation_switch(blend - h, a)[0]) / (2 * h)
    assert float((activation_switch(blend, a)[1] - fd).abs().max()) <= 1e-7
    x = blend.clone().requires_grad_(True)
    (auto,) = torch.autograd.grad(activation_switch(x, a)[0].sum(), x)
    assert float((activation_switch(blend, a)[1] - auto).abs().max()) <= 1e-9
    for knot in (half, a):
        k = torch.tensor(knot, dtype=D)
        seconds = []
        for h in (1e-2, 1e-3, 1e-4):
            w3 = activation_switch(torch.stack([k - h, k, k + h]), a)[0]
            seconds.append(abs(float((w3[2] - 2 * w3[1] + w3[0]) / h**2)))
            assert abs(seconds[-1] - 10 * h / half**3) <= 0.3 * 10 * h / half**3, (knot, h, seconds[-1])
        dws = activation_switch(torch.stack([k - 1e-4, k + 1e-4]), a)[1]
        assert float(dws.abs().max()) <= 30 * (1e-4 / half) ** 2 / half * 1.01  # dw is continuous: O(h^2) at a knot


def switched_scene(g, rows: int = 64, moving: bool = False):
    """Points of ``WavyPoints`` (radii 0.05) among spheres and boxes (the boxes ``moving`` or not); the 4 closest
    interior states."""
    points = WavyPoints(3, g)
    radii = torch.full((4,), 0.05, dtype=D)
    sets = (shell_set("spheres", 3, g, rows, False), shell_set("boxes", 3, g, rows, moving))
    q, sets, gaps = interior(points, sets, torch.randn(rows, 3, generator=g, dtype=D), radii, 3)
    return points, radii, q, torch.randn(*q.shape, generator=g, dtype=D), sets, gaps


def test_switched_barrier_rows_are_exactly_zero_beyond_the_activation_distance():
    """``BarrierLeaf.terms`` on an activation distance a = 0.5 m: rows with d >= a contribute exactly 0 (metric,
    geometry force, energy force, energy) and so does its rest potential (gradient and potential); rows with
    d <= a / 2 are the unswitched barrier's bit for bit; in the blend the metric is w g and the forces are the
    Euler-Lagrange terms of Le = 1/2 w(x l) s(xd) g(x) xd^2 and the gradient of w psi (autograd, 1e-10); static
    spheres and boxes. Against moving boxes too, the rows beyond a are exactly 0."""
    from torchfabrics.energy import elementwise_lagrangian_terms

    g = gen(400)
    points, radii, q, qd, sets, _ = switched_scene(g)
    leaf = ObstacleAvoidance(points, dim=3, radii=radii, activation=ACTIVATION, groups=[0, 0, 1, 1], rest=REST)
    ctx = Context(q, qd, {"obstacles": sets})
    x, xd, Jdqd, _ = ctx(leaf.map)
    lengths = leaf.map.lengths(ctx)
    dist = x * lengths  # (B, m) m
    J, Me, f_h, f_e, He = leaf.terms(ctx)
    far, near = dist >= ACTIVATION, dist <= ACTIVATION / 2
    blend = ~far & ~near
    assert int(far.sum()) >= 5 and int(near.sum()) >= 5 and int(blend.sum()) >= 5
    approaching = xd < 0
    assert int((approaching & near).sum()) >= 1 and int((approaching & blend).sum()) >= 1
    for t in (Me, f_h, f_e):
        assert torch.equal(t[far], torch.zeros_like(t[far]))
    g0, fe0, _ = leaf.energy.terms(x, xd)
    h0 = leaf.geometry(x, xd)
    assert torch.equal(Me[near], g0[near]) and torch.equal(f_e[near], (fe0 + g0 * Jdqd)[near])
    assert torch.equal(f_h[near], (g0 * h0 + g0 * Jdqd)[near])
    w, _ = activation_switch(dist, ACTIVATION)
    assert float((Me - w * g0).abs().max()) <= 1e-12 * float(g0.abs().max())
    energy = leaf.energy
    def lagrangian(x_, v):  # 1/2 w(x l) s(xd) g(x) xd^2
        return 0.5 * activation_switch(x_ * lengths, ACTIVATION)[0] * (v < 0) * energy._metric(x_) * v * v

    M_ref, f_ref, H_ref = elementwise_lagrangian_terms(lagrangian, x, xd)
    assert float((Me - M_ref).abs().max()) <= 1e-10 * float(M_ref.abs().max())
    assert float((f_e - Me * Jdqd - f_ref).abs().max()) <= 1e-10 * max(1.0, float(f_ref.abs().max()))
    assert abs(float((He - H_ref).abs().max())) <= 1e-10 * max(1.0, float(H_ref.abs().max()))
    _, grad, psi = leaf.forcing(ctx, value=True)
    assert torch.equal(grad[far], torch.zeros_like(grad[far]))
    xg = x.clone().requires_grad_(True)
    switched = activation_switch(xg * lengths, ACTIVATION)[0] * 0.05 / xg**2
    (grad_ref,) = torch.autograd.grad(switched.sum(), xg)
    assert float((grad - grad_ref).abs().max()) <= 1e-10 * float(grad_ref.abs().max())
    assert float((psi - switched.detach().sum(-1)).abs().max()) <= 1e-12 * float(psi.abs().max())
    assert float((psi - torch.where(far, 0.0, w * 0.05 / x**2).sum(-1)).abs().max()) <= 1e-12 * float(psi.abs().max())
    # moving boxes (their rows may weigh more): beyond the activation distance still exactly nothing
    points, radii, q, qd, sets, _ = switched_scene(g, moving=True)
    leaf = ObstacleAvoidance(points, dim=3, radii=radii, activation=ACTIVATION, groups=[0, 0, 1, 1], rest=REST)
    ctx = Context(q, qd, {"obstacles": sets})
    x = ctx(leaf.map).x
    far = x * leaf.map.lengths(ctx) >= ACTIVATION
    J, Me, f_h, f_e, He = leaf.terms(ctx)
    _, grad, _ = leaf.forcing(ctx, value=True)
    assert int(far.sum()) >= 5 and bool((Me[~far] > 0).any())
    for t in (Me, f_h, f_e, grad):
        assert torch.equal(t[far], torch.zeros_like(t[far]))


@pytest.mark.parametrize("screen", [0, 1000])
def test_the_report_is_per_slot_exact_within_the_activation_distance_and_capped_beyond(monkeypatch, screen):
    """With an activation distance the barrier report (``FabricInfo.barriers``, what the safe step compares) is per
    slot (B, K of all sets): the smallest surface distance (m) of the points, exact (to 1e-12 against
    ``signed_distance``) for every slot within the activation distance and the activation distance for every slot
    beyond it (never more than the true distance), whether it was screened out or evaluated (``screen``: the sets are
    screened, ``SCREEN`` = 0, or all their slots evaluated, as small sets are); every slot beyond the activation
    distance has energy 0; empty slots report 1.0; the energies sum to He's barrier
    share."""
    monkeypatch.setattr(obstacles_module, "SCREEN", screen)
    g = gen(401)
    points, radii, q, qd, sets, gaps = switched_scene(g)
    leaf = ObstacleAvoidance(points, dim=3, radii=radii, activation=ACTIVATION, groups=[0, 0, 1, 1])
    fabric = tf.Fabric([tf.Leaf(tf.Identity(), tf.Euclidean()), leaf])
    _, info = fabric(q, qd, return_info=True, obstacles=sets)
    exact = gaps.amin(1)  # (B, K all) m; inf for empty slots
    active = torch.isfinite(exact)
    assert info.barriers.shape == exact.shape
    assert torch.equal(info.barriers[~active], torch.ones_like(info.barriers[~active]))
    within = active & (exact < ACTIVATION)
    assert int(within.sum()) >= 3 and int((active & ~within).sum()) >= 3
    assert float((info.barriers - exact.clamp_max(ACTIVATION))[active].abs().max()) <= EXACT
    far = active & (exact >= ACTIVATION)  # screened or evaluated: the switch is 0 on every row
    assert torch.equal(info.barrier_energies[far], torch.zeros_like(info.barrier_energies[far]))
    assert bool((info.barrier_energies[within] > 0).any())
    base = 0.5 * (qd * qd).sum(-1)
    assert float((info.barrier_energies.sum(-1) + base - info.energy).abs().max()) <= 1e-12 * float(info.energy.max())


# ---------------------------------------------------------------------------------------------------------------------
# culling changes nothing: the Panda's reaching fabric (activation 0.3 m)


class EverySlot(ObstacleDistance):
    """The dense evaluation with the switch: every active slot is taken (its screening bound is -inf), so every row
    is evaluated and the switch alone makes the far ones zero."""

    def _bound(self, s, Y, r, exclude):
        return torch.where(s.active, -torch.inf, torch.inf)


class EveryPair(SelfCollisionDistance):
    """The dense self-collision rows (all pairs) with the activation distance's switch."""

    def _rows(self, ctx):
        Z, Jy = self.layout(ctx)
        scale = self.scale.to(Z)
        lin = self.evaluate(ctx, Z, Jy, self.pairs[:, 0], self.pairs[:, 1], scale)
        return DistanceRows(lin, (1 / scale).expand_as(lin.x))


PANDA_ACTIVATION = 0.3


def panda_near_and_far(g, robot, q, far_count: int):
    """Per row: 3 spheres (r 0.05) 0.01 - 0.25 m from the arm (row 1's third one masked) and ``far_count`` spheres
    more than 0.6 m from every arm sphere (beyond the activation distance)."""
    rows = q.shape[0]
    y = robot.collision_points()(q).view(rows, -1, 3)
    r = robot.sphere_radii
    near = []
    for b in range(rows):
        picks = []
        for p, gap in ((31, 0.03), (20, 0.07), (12, 0.17)):
            while True:  # a direction in which no other arm sphere is nearer than 1 cm
                unit = torch.nn.functional.normalize(torch.randn(3, generator=g, dtype=D), dim=0)
                c = y[b, p] + unit * (r[p] + 0.05 + gap)
                if float((torch.sqrt(((y[b] - c) ** 2).sum(-1)) - r - 0.05).min()) > 0.01:
                    break
            picks.append(c)
        near.append(torch.stack(picks))
    mask = torch.ones(rows, 3, dtype=torch.bool)
    mask[1, 2] = False
    near = Spheres(torch.stack(near), torch.full((rows, 3), 0.05, dtype=D), mask)
    far = []
    while len(far) < far_count:
        c = uniform(g, 3, low=-2.5, high=2.5)
        if float((torch.cdist(c.view(1, 3), y.reshape(-1, 3)) - r.repeat(rows)).min()) > 0.6 + 0.1:
            far.append(c)
    far = Spheres(torch.stack(far).expand(rows, -1, -1).clone(), torch.full((rows, far_count), 0.1, dtype=D))
    return near, far


def concat(a: Spheres, b: Spheres) -> Spheres:
    return Spheres(torch.cat([a.centers, b.centers], 1), torch.cat([a.radii, b.radii], 1),
                   torch.cat([a.active, b.active], 1))


def dense_twin(fabric: tf.Fabric, robot) -> tf.Fabric:
    """The same fabric (same modules) with both sphere groups evaluated densely under the same switch."""
    points, radii = fabric.leaves[4].map.points, robot.sphere_radii
    obstacles = BarrierLeaf(EverySlot(points, dim=3, radii=radii, activation=PANDA_ACTIVATION), lam=0.01)
    pairs = BarrierLeaf(EveryPair(points, radii, robot.self_collision_pairs, activation=PANDA_ACTIVATION), lam=0.01)
    return tf.Fabric([*fabric.leaves[:4], obstacles, pairs], list(fabric.forcing), fabric.damping, fabric.speed)


INFO_FIELDS = ("M", "h", "force", "accel_forced", "energy", "potential", "alpha_le", "alpha_ex", "beta", "eta")


def relative(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).abs().max()) / max(1e-300, float(b.abs().max()))


@pytest.fixture(scope="module")
def panda():
    robot = load_panda()
    return robot, reaching_fabric(robot).double()


def test_culled_equals_dense_and_far_obstacles_change_nothing(panda):
    """Panda reaching fabric, 3 states near ready moving at ~0.3 rad/s, 3 spheres near the arm (1 - 25 cm) and 40
    beyond the activation distance (> 0.6 m): qdd and every FabricInfo field of the culled fabric (only the slots and
    pairs within 0.3 m evaluated) equal (1e-9 relative) those of the dense twin (every row evaluated, the switch
    zeroing the far ones; measured: qdd identical, M 5e-20, h 4e-17) and those with the near spheres alone; other far
    spheres (moved, 25 instead of 40) give the same qdd bit for bit. The barrier report agrees where a slot is within
    0.3 m, far slots have energy exactly 0. Contrast: without the activation distance (the paper's barrier) the same
    far spheres change qdd by 0.23 relative (measured)."""
    robot, fabric = panda
    g = gen(500)
    q = robot.ready + 0.2 * torch.randn(3, 7, generator=g, dtype=D)
    qd = 0.3 * torch.randn(3, 7, generator=g, dtype=D)
    goal = torch.tensor([[0.4, 0.2, 0.4]], dtype=D).expand(3, 3)
    near, far = panda_near_and_far(g, robot, q, 40)
    _, other_far = panda_near_and_far(g, robot, q, 25)
    scene = concat(near, far)
    qdd, info = fabric(q, qd, return_info=True, goal=goal, obstacles=scene)
    dense_qdd, dense = dense_twin(fabric, robot)(q, qd, return_info=True, goal=goal, obstacles=scene)
    alone_qdd, alone = fabric(q, qd, return_info=True, goal=goal, obstacles=near)
    assert relative(qdd, dense_qdd) <= 1e-9 and relative(qdd, alone_qdd) <= 1e-9
    for name in INFO_FIELDS:
        assert relative(getattr(info, name), getattr(dense, name)) <= 1e-9, name
        assert relative(getattr(info, name), getattr(alone, name)) <= 1e-9, name
    assert torch.equal(fabric(q, qd, goal=goal, obstacles=concat(near, other_far)), qdd)
    # the report: 14 limit margins, 43 obstacle slots, 180 pairs, the same layout in both
    moves = robot.collision_points().frames > 0  # the base spheres (frame 0) are fixed: not against static sets
    y, r = robot.collision_points()(q).view(3, -1, 3)[:, moves], robot.sphere_radii[moves]
    exact = torch.cat([near.signed_distance(y, r), far.signed_distance(y, r)], -1).amin(1)  # (3, 43) m
    within = exact < PANDA_ACTIVATION
    assert int(within.sum()) == 8  # the 8 active near spheres
    slots, pairs = slice(14, 57), slice(57, None)
    assert info.barriers.shape == (3, 14 + 43 + 180)
    assert float((info.barriers[:, slots] - exact)[within].abs().max()) <= EXACT
    capped = exact.clamp_max(PANDA_ACTIVATION)  # every slot beyond the activation distance reports it
    assert float((dense.barriers[:, slots] - capped)[torch.isfinite(exact)].abs().max()) <= EXACT
    assert float((info.barriers[:, slots] - capped)[torch.isfinite(exact)].abs().max()) <= EXACT
    for name in ("barriers", "barrier_rates"):
        assert relative(getattr(info, name)[:, pairs], getattr(dense, name)[:, pairs]) <= 1e-12, name
        assert relative(getattr(info, name)[:, :14], getattr(dense, name)[:, :14]) <= 1e-12, name
    assert relative(info.barrier_energies, dense.barrier_energies) <= 1e-9
    far_slots = slice(17, 57)
    assert torch.equal(info.barrier_energies[:, far_slots], torch.zeros(3, 40, dtype=D))
    assert torch.equal(dense.barrier_energies[:, far_slots], torch.zeros(3, 40, dtype=D))
    assert bool((info.barrier_energies[:, 14:17] > 0).any())  # the near ones act
    paper = reaching_fabric(robot, tf.presets.ReachingFabric(activation=None)).double()
    change = relative(paper(q, qd, goal=goal, obstacles=scene), paper(q, qd, goal=goal, obstacles=near))
    assert change >= 0.05, change


# ---------------------------------------------------------------------------------------------------------------------
# an optional input: no obstacles


def test_obstacles_may_be_left_out_and_then_there_are_none(panda):
    """A reaching fabric called without ``obstacles`` is the one given none (``()``, bit for bit), equals it with an
    empty set and the fabric built without the obstacle leaf (1e-12), and steps and rolls out; ``goal`` stays
    required (it has no default)."""
    robot, fabric = panda
    g = gen(77)
    q = robot.ready + 0.2 * torch.randn(3, 7, generator=g, dtype=D)
    qd = 0.3 * torch.randn(3, 7, generator=g, dtype=D)
    goal = torch.tensor([[0.4, 0.2, 0.4]], dtype=D).expand(3, 3)
    assert dict(fabric.defaults) == {"obstacles": ()} and fabric.inputs == ("goal", "obstacles")
    without = fabric(q, qd, goal=goal)
    assert torch.equal(without, fabric(q, qd, goal=goal, obstacles=()))
    empty = Spheres(torch.zeros(3, 0, 3, dtype=D), torch.zeros(3, 0, dtype=D))
    bare = reaching_fabric(robot, obstacles=False).double()
    for other in (fabric(q, qd, goal=goal, obstacles=empty), bare(q, qd, goal=goal)):
        assert relative(without, other) <= 1e-12
    qs, _ = tf.rollout(fabric, q, qd, 0.05, 3, goal=goal)
    torch.testing.assert_close(qs, tf.rollout(bare, q, qd, 0.05, 3, goal=goal)[0], rtol=0, atol=1e-10)
    with pytest.raises(ValueError, match=r"missing input\(s\) \['goal'\]"):
        fabric(q, qd)


# ---------------------------------------------------------------------------------------------------------------------
# fixed points: a robot mounted on a table


def test_a_panda_on_a_table_evaluates_and_its_base_spheres_count_for_nothing(panda):
    """A table top (Planes, normal +z) 1.5 - 2.4 cm above the bottoms of the Panda's 3 base spheres (frame 0: no joint
    moves them), which therefore lie partly inside it: the reaching fabric evaluates (finite qdd) at ready and at a
    moving state; the base spheres' rows are beyond the activation distance with J = 0 and Jdot qd = 0; the table's
    report is the exact clearance of the moving spheres (>= 0.11 m); qdd equals (1e-12 relative) that of a fabric
    whose obstacle leaf holds the 29 moving spheres only. Without the exclusion (``fixed`` all False) the map raises
    naming a base sphere; so does a table given a velocity (a moving set: it could hit the base)."""
    robot, fabric = panda
    g = gen(600)
    q = torch.stack([robot.ready, robot.ready + 0.2 * torch.randn(7, generator=g, dtype=D)])
    qd = torch.stack([torch.zeros(7, dtype=D), 0.3 * torch.randn(7, generator=g, dtype=D)])
    goal = torch.tensor([[0.4, 0.2, 0.4]], dtype=D).expand(2, 3)
    table = Planes(torch.tensor([[[0.0, 0.0, 1.0]]], dtype=D).expand(2, 1, 3), torch.full((2, 1), -0.03, dtype=D))
    points, radii = robot.collision_points(), robot.sphere_radii
    base = points.frames == 0
    y = points(q).view(2, -1, 3)
    bottoms = y[..., 2] - radii
    assert int(base.sum()) == 3 and bool((bottoms[:, base] < -0.045).all()) and bool((bottoms[:, ~base] > 0.08).all())
    qdd, info = fabric(q, qd, return_info=True, goal=goal, obstacles=table)
    assert bool(torch.isfinite(qdd).all())
    dist = fabric.leaves[4].map
    lin = tf.linearize(dist, q, qd, obstacles=table)  # rows (B, 32 x 1)
    ell = radii  # x = gap / r_p against a plane (size 0)
    assert bool((lin.x[:, base] * ell[base] >= PANDA_ACTIVATION).all())
    J = lin.J.dense()
    assert torch.equal(J[:, base], torch.zeros_like(J[:, base])) and torch.equal(lin.Jdqd[:, base], torch.zeros(2, 3,
                                                                                                             dtype=D))
    clearance = (bottoms[:, ~base] + 0.03).amin(-1)
    assert float((info.barriers[:, 14] - clearance).abs().max()) <= EXACT and bool((clearance > 0.11).all())
    moving = robot.points([robot.spheres.links[i] for i in range(32) if not base[i]], robot.spheres.centers[~base])
    alone = BarrierLeaf(ObstacleDistance(moving, dim=3, radii=radii[~base], activation=PANDA_ACTIVATION), lam=0.01)
    twin = tf.Fabric([*fabric.leaves[:4], alone, fabric.leaves[5]], list(fabric.forcing), fabric.damping, fabric.speed)
    assert relative(twin(q, qd, goal=goal, obstacles=table), qdd) <= 1e-12
    everyone = ObstacleDistance(points, dim=3, radii=radii, activation=PANDA_ACTIVATION, fixed=[False] * 32)
    with pytest.raises(ValueError, match=r"point [012] of batch entry \d is 0\.0[12]\d* m inside slot 0 of obstacles"):
        everyone(q, obstacles=table)
    rising = Planes(table.normals, table.offsets, velocities=torch.zeros(2, 1, 3, dtype=D))
    with pytest.raises(ValueError, match=r"point [012] of batch entry \d is .* m inside slot 0 of obstacles"):
        dist(q, obstacles=rising)


def test_a_point_cloud_is_screened_in_two_stages_and_still_equals_dense(panda):
    """More than ``ONE_BALL`` slots (a point cloud) are first bounded by one ball around the arm, then the candidates
    by the links' balls: with 8 cloud points near the arm (the near spheres' centers, radius 5 cm) among 200 far
    ones, qdd equals the dense twin's and the near points' alone (1e-9 relative), and the cloud's report gives the
    exact smallest distance of each near point."""
    robot, fabric = panda
    g = gen(501)
    q = robot.ready + 0.2 * torch.randn(3, 7, generator=g, dtype=D)
    qd = 0.3 * torch.randn(3, 7, generator=g, dtype=D)
    goal = torch.tensor([[0.4, 0.2, 0.4]], dtype=D).expand(3, 3)
    near, far = panda_near_and_far(g, robot, q, 200)
    assert far.count > ONE_BALL
    cloud = Points(torch.cat([near.centers, far.centers], 1), torch.cat([near.radii, torch.zeros_like(far.radii)], 1),
                   torch.cat([near.active, far.active], 1))
    qdd = fabric(q, qd, goal=goal, obstacles=cloud)
    assert relative(qdd, dense_twin(fabric, robot)(q, qd, goal=goal, obstacles=cloud)) <= 1e-9
    alone = Points(near.centers, near.radii, near.mask)
    assert relative(qdd, fabric(q, qd, goal=goal, obstacles=alone)) <= 1e-9
    _, info = fabric(q, qd, return_info=True, goal=goal, obstacles=cloud)
    moves = robot.collision_points().frames > 0
    y, r = robot.collision_points()(q).view(3, -1, 3)[:, moves], robot.sphere_radii[moves]
    exact = cloud.signed_distance(y, r).amin(1)  # (3, 203)
    within = exact < PANDA_ACTIVATION
    assert int(within.sum()) == 8
    slots = info.barriers[:, 14 : 14 + cloud.count]
    assert float((slots - exact)[within].abs().max()) <= EXACT
    assert bool((slots[~within & torch.isfinite(exact)] == PANDA_ACTIVATION).all())  # capped: beyond it
