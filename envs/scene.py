"""Scene geometry for the tasks and their samplers: slot groups of obstacle sets, clearances through the obstacle
protocol (``torchfabrics.components.shapes``), motion, padding, features, a depth camera's point cloud and the
samplers' helpers (fitting random circles).

A task's scenes hold a fixed ``layout``: a tuple of ``Slots`` groups, each one obstacle set of one kind with a fixed
slot count (padded and masked: how many are active changes no shape). Each group has a ``role``: ``"both"`` (a
physical obstacle the robot perceives exactly: measured, given to the fabric, observed), ``"true"`` (physical but
not perceived: measured only, the exact shapes behind a point cloud) or ``"sensed"`` (what a sensor gives: given to
the fabric and observed, never measured: a depth camera's points).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from torchfabrics import tree
from torchfabrics.components import Boxes, Capsules, Obstacles, Planes, Points, Spheres, sphere_gap

ROLES = ("both", "true", "sensed")
KINDS = {kind.__name__: kind for kind in (Spheres, Capsules, Boxes, Planes, Points)}
COVER = 1.1  # the rays' covering radius over their spacing (measured on the spiral: <= 0.77 inside, <= 1.05 at its rim)


@dataclass(frozen=True)
class Slots:
    """One group of a task's obstacle slots: ``count`` obstacles of ``kind`` (padded, masked), ``moving`` (the set
    carries velocities (B, K, d): observed and advanced every step), its ``role`` (module docstring) and the lengths
    its observation features are scaled by (``Obstacles.features``: lengths / ``scale`` m, velocities / ``speed``
    m/s). Bounced moving sets stay in the box ``lo``..``hi`` (``bounce``)."""

    name: str
    kind: type[Obstacles]
    count: int
    moving: bool = False
    role: str = "both"
    scale: float = 1.0
    speed: float = 1.0
    lo: tuple[float, ...] | None = None  # moving sets: the box their positions stay in
    hi: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"Slots.role must be one of {list(ROLES)}; got {self.role!r}")
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 0:
            raise ValueError(f"Slots.count must be a non-negative integer; got {self.count!r}")

    @property
    def measured(self) -> bool:
        """Physical: the clearance is measured against it."""
        return self.role != "sensed"

    @property
    def perceived(self) -> bool:
        """Given to the fabric and observed."""
        return self.role != "true"

    def feature_names(self, dim: int) -> tuple[str, ...]:
        """The observed features of one slot: the kind's ``feature_names`` without the velocities of a static group
        (they are 0)."""
        names = self.kind.feature_names(dim)
        return names if self.moving else tuple(n for n in names if not n.startswith("velocity"))

    def width(self, dim: int) -> int:
        return len(self.feature_names(dim))


def features(s: Obstacles, slots: Slots, center: Tensor, half: Tensor) -> Tensor:
    """The observed features (B, K F) of the set ``s`` in the group ``slots`` (``Slots.feature_names``): positions
    in the workspace box (``center``, ``half`` (d,)), lengths / scale, velocities / speed, 1; zeros in empty slots."""
    f = s.features(center, half, slots.scale, slots.speed)  # (B, K, F)
    if not slots.moving:
        names = slots.kind.feature_names(s.dim)
        keep = [i for i, n in enumerate(names) if not n.startswith("velocity")]
        f = f[..., keep]
    return f.flatten(1)


def span(u: Tensor, lo, hi) -> Tensor:
    """Uniform numbers u in [0, 1) mapped to [lo, hi) (elementwise; lo and hi broadcast)."""
    return lo + (hi - lo) * u


def centered(k: int, spacing: float, like: Tensor) -> Tensor:
    """k offsets (k,) ``spacing`` apart, centered on 0."""
    return spacing * (torch.arange(k, dtype=like.dtype, device=like.device) - 0.5 * (k - 1))


def sphere_gaps(points: Tensor, centers: Tensor, radii: Tensor, mask: Tensor, extra=None) -> Tensor:
    """``sphere_gap`` of every point (B, P, d) to every sphere (B, K, d), radii (B, K): (B, P, K), +inf where
    ``mask`` (B, K) is False; ``extra`` (P,): the points' own radii (spheres against spheres)."""
    gap = sphere_gap(points[:, :, None], centers[:, None], radii[:, None], mask[:, None])
    return gap if extra is None else gap - extra[:, None]


def gaps(sets, points: Tensor, radii=None, fixed: Tensor | None = None) -> Tensor:
    """Signed surface distances (B, P, K) (m) of points (B, P, d) with ``radii`` (P,) (None: 0) to every slot of the
    obstacle ``sets`` (their slots one after another; +inf for empty slots); ``fixed`` (P,) bool: points that no
    joint moves, +inf against static sets (as ``ObstacleDistance``'s ``fixed``: a robot's base on its table)."""
    parts = []
    for s in sets:
        g = s.signed_distance(points, radii)  # (B, P, K)
        if fixed is not None and not s.moving:
            g = torch.where(fixed[None, :, None], torch.inf, g)
        parts.append(g)
    if not parts:
        return points.new_full((*points.shape[:2], 0), torch.inf)
    return torch.cat(parts, -1)


def smallest(g: Tensor) -> Tensor:
    """The smallest entry (B,) of gaps (B, ...) (+inf with none)."""
    if g.numel() == 0:
        return torch.full(g.shape[:1], torch.inf, dtype=g.dtype, device=g.device)
    return g.flatten(1).amin(-1)


def smallest_per_point(g: Tensor) -> Tensor:
    """The smallest entry (B, P) over the slots of gaps (B, P, K) (+inf with none)."""
    return g.amin(-1) if g.shape[-1] else g.new_full(g.shape[:-1], torch.inf)


def advance(sets: tuple, dt) -> tuple:
    """The sets ``dt`` (s) later on straight lines (``Obstacles.at``); static sets as they are."""
    return tree.advance(tuple(sets), dt)


def bounce(s: Obstacles, lo: Tensor, hi: Tensor, horizon: float) -> Obstacles:
    """The moving set ``s`` with each velocity component that would carry a position out of the box ``lo``..``hi``
    (d,) within ``horizon`` (s) turned inward (v_i = -|v_i| at the upper wall, +|v_i| at the lower): positions stay
    continuous (no jumps), and within a step every obstacle moves on the straight line the fabric predicts."""
    if s.velocities is None:
        return s
    p = getattr(s, s.positions[0])
    v = s.velocities
    ahead = p + horizon * v
    v = torch.where(ahead > hi, -v.abs(), torch.where(ahead < lo, v.abs(), v))
    return tree.rebuild(s, velocities=v)


def empty(slots: Slots, batch: int, dim: int, dtype, device) -> Obstacles:
    """An empty (all masked) set of the group ``slots``, with its structure (velocities if moving; boxes rotated)."""
    B, K, d, kw = batch, slots.count, dim, {"dtype": dtype, "device": device}
    mask = torch.zeros(B, K, dtype=torch.bool, device=device)
    v = torch.zeros(B, K, d, **kw) if slots.moving else None
    zeros, ones = torch.zeros(B, K, d, **kw), torch.ones(B, K, **kw)
    if slots.kind is Spheres:
        return Spheres(zeros, ones, mask, v)
    if slots.kind is Capsules:
        return Capsules(zeros, zeros.clone(), ones, mask, v)
    if slots.kind is Boxes:
        eye = torch.eye(d, **kw).expand(B, K, d, d).contiguous()
        return Boxes(zeros, torch.ones(B, K, d, **kw), eye, mask, v)
    if slots.kind is Planes:
        normals = torch.zeros(B, K, d, **kw)
        normals[..., -1] = 1.0
        return Planes(normals, torch.zeros(B, K, **kw), mask, v)
    if slots.kind is Points:
        return Points(zeros, torch.zeros(B, K, **kw), mask, v)
    raise TypeError(f"unknown obstacle kind {slots.kind!r}")


def fill(slots: Slots, given: Obstacles, batch: int, dim: int, dtype, device, name: str) -> Obstacles:
    """The set ``given`` (batch 1 or ``batch``, at most ``slots.count`` slots) padded to the group ``slots``: its
    structure (velocities, rotations), dtype and device; masked slots after it. Errors name ``name``."""
    if not isinstance(given, slots.kind):
        raise TypeError(
            f"{name} must be a {slots.kind.__name__} set for the slot group {slots.name!r}; got {type(given).__name__}"
        )
    if given.dim != dim or given.batch not in (1, batch):
        raise ValueError(
            f"{name} must have batch 1 or {batch} and dimension {dim}; got batch {given.batch}, dimension {given.dim}"
        )
    if given.count > slots.count:
        raise ValueError(f"{name} holds {given.count} obstacles; the slot group {slots.name!r} has {slots.count}")
    if given.accelerations is not None:
        raise ValueError(f"{name}: env scenes take velocities, not accelerations (set accelerations=None)")
    if given.velocities is not None and not slots.moving:
        raise ValueError(f"{name} has velocities; the slot group {slots.name!r} is static (a moving group takes them)")
    given = tree.map_tensors(lambda t: t.to(device=device, dtype=t.dtype if t.dtype == torch.bool else dtype), given)
    given = tree.broadcast(given, batch)
    base = empty(slots, batch, dim, dtype, device)
    k = given.count
    fields = {}
    for field in (*slots.kind.per_obstacle, "velocities"):
        old = getattr(base, field)
        if old is None:
            continue
        new = getattr(given, field)
        if new is None:  # a static set in a moving group (velocities 0), an axis-aligned box in a rotated group
            new = old[:, :k]
        fields[field] = torch.cat([new, old[:, k:]], 1)
    fields["mask"] = torch.cat([given.active, base.mask[:, k:]], 1)
    return tree.rebuild(base, **fields)


def yaw_rotations(yaw: Tensor) -> Tensor:
    """Rotations (..., 3, 3) about z by ``yaw`` (...)."""
    c, s = yaw.cos(), yaw.sin()
    zero, one = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], -1).view(*yaw.shape, 3, 3)


def capture(
    sets,
    camera: Tensor,
    target: Tensor,
    count: int,
    fov: float,
    far: float,
    iterations: int = 64,
    tolerance: float = 1e-3,
    body_radius: float = 0.0,
) -> Points:
    """A depth camera's point cloud of the obstacle ``sets``: ``count`` rays from ``camera`` (d,) within a cone of
    half-angle ``fov`` (rad) about the direction to ``target`` (d,) (a Vogel spiral: evenly spread), each traced to
    the first surface by sphere tracing on the exact signed distances (the protocol's: 1-Lipschitz, so a step of the
    distance never crosses a surface), ``iterations`` steps; a ray that hits nothing within ``far`` (m) is an empty
    slot. Returns ``Points`` (B, count, 3) with radii and, where a set moves, the velocity of the obstacle hit (None if
    no set moves). The radii inflate the cloud for a body of spheres of radius >= ``body_radius`` (m; 0: a point):
    every point of the seen surface lies within h = ``COVER`` s of a sample, s the rays' spacing where they hit over
    the cosine of the incidence (at most 3x), so a sphere of radius rho whose center keeps rho + b from every sample
    with b = sqrt(rho^2 + h^2) - rho keeps its center rho from the (locally flat) surface between them: with its
    center d < rho over a surface point within h of a sample p, |c - p|^2 <= d^2 + h^2 < (rho + b)^2. Each point gets
    that radius b (it shrinks as rho grows: the smallest sphere sets it), as the usual inflation of a depth image
    does. The robot is not in the cloud (filtered out of the depth image, as usual), and neither is what no ray sees
    (behind or under a seen surface, outside the cone)."""
    sets = tuple(sets)
    first = sets[0]
    B, dtype, device = first.batch, first._first.dtype, first._first.device
    forward = torch.nn.functional.normalize(target - camera, dim=0)
    helper = torch.tensor([0.0, 0.0, 1.0], dtype=dtype, device=device)
    if abs(float(forward @ helper)) > 0.99:
        helper = torch.tensor([0.0, 1.0, 0.0], dtype=dtype, device=device)
    right = torch.nn.functional.normalize(torch.linalg.cross(forward, helper), dim=0)
    up = torch.linalg.cross(right, forward)
    i = torch.arange(count, dtype=dtype, device=device)
    radius = math.tan(fov) * torch.sqrt((i + 0.5) / count)
    angle = i * math.pi * (3 - math.sqrt(5))
    rays = forward + radius[:, None] * (angle.cos()[:, None] * right + angle.sin()[:, None] * up)
    rays = torch.nn.functional.normalize(rays, dim=-1).expand(B, count, 3)  # (B, N, 3)
    t = trace(sets, camera, rays, far, iterations)
    p = camera + t[..., None] * rays
    g = gaps(sets, p)  # (B, N, K)
    hit = (g.amin(-1) < tolerance) & (t < far)
    # the spacing of the rays at range t (a Vogel spiral of ``count`` rays over a disc of radius tan(fov)), over the
    # cosine of the incidence (the surface normal by central differences of the signed distance)
    spacing = t * math.tan(fov) * math.sqrt(math.pi / count)
    step = 1e-4
    normal = torch.stack([smallest_over_slots(sets, p + step * e) - smallest_over_slots(sets, p - step * e)
                          for e in torch.eye(3, dtype=dtype, device=device)], -1)
    incidence = (torch.nn.functional.normalize(normal, dim=-1) * rays).sum(-1).abs().clamp_min(1 / 3)
    half = (COVER * spacing / incidence) ** 2  # h^2
    inflation = torch.sqrt(body_radius**2 + half) - body_radius
    radii = torch.where(hit, inflation, torch.zeros_like(t))
    p = torch.where(hit[..., None], p, torch.zeros_like(p))
    velocities = None
    if any(s.moving for s in sets):
        v = torch.cat(
            [
                s.velocities if s.velocities is not None else torch.zeros(B, s.count, 3, dtype=dtype, device=device)
                for s in sets
            ],
            1,
        )
        owner = g.argmin(-1)  # (B, N): the slot hit
        velocities = torch.take_along_dim(v, owner[..., None], 1) * hit[..., None]
    return tree.rebuild(Points(p, radii, hit), velocities=velocities)


def trace(sets, origin: Tensor, rays: Tensor, far: float, iterations: int) -> Tensor:
    """How far (B, N) each unit ray (B, N, d) from ``origin`` (d,) goes before it meets a surface of the ``sets``:
    ``iterations`` steps of sphere tracing on the exact signed distances (1-Lipschitz: a step never crosses a
    surface), stopping at ``far``."""
    t = rays.new_zeros(rays.shape[:-1])
    for _ in range(iterations):
        d = smallest_over_slots(sets, origin + t[..., None] * rays)
        t = torch.where(t < far, t + d.clamp_min(0.0), t)
    return t


def visible(sets, camera: Tensor, target: Tensor, fov: float, points: Tensor, iterations: int = 64,
            tolerance: float = 1e-3) -> Tensor:
    """(B, P) bool: whether a camera at ``camera`` (d,) looking at ``target`` (d,) with a cone of half-angle ``fov``
    sees the surface points (B, P, d) of the ``sets``: within the cone and the first surface its ray meets (within
    ``tolerance`` m). What a depth camera there could give as points (``capture``); a non-finite point is not seen."""
    offset = points - camera
    distance = torch.linalg.vector_norm(offset, dim=-1)
    finite = torch.isfinite(distance)
    rays = offset / distance[..., None]
    forward = torch.nn.functional.normalize(target - camera, dim=0)
    inside = finite & ((rays @ forward) >= math.cos(fov))
    far = float(distance[finite].max()) + tolerance if bool(finite.any()) else 0.0
    reach = trace(sets, camera, torch.where(finite[..., None], rays, 0.0), far, iterations)
    return inside & (reach >= distance - tolerance)


def smallest_over_slots(sets, points: Tensor) -> Tensor:
    """The smallest signed distance (B, P) of points (B, P, d) to any slot of the ``sets`` (+inf with none)."""
    out = None
    for s in sets:
        g = s.signed_distance(points).amin(-1) if s.count else None
        if g is not None:
            out = g if out is None else torch.minimum(out, g)
    return torch.full(points.shape[:2], torch.inf, dtype=points.dtype, device=points.device) if out is None else out


def fit_circles(
    centers: Tensor, radii: Tensor, mask: Tensor, first: int, free: Tensor, bound: Tensor, config
) -> tuple[Tensor, Tensor]:
    """Shrink circles ``first``.. K-1 in turn so each keeps ``config.free_margin`` to the ``free`` points
    (B, F, d), ``config.gap`` to the active circles before it and stays within ``bound`` (B, K) (the room
    walls or floor leave); drop those below ``config.extra_radius[0]``. Returns new radii (B, K), mask (B, K).
    No narrow passages or sharp wedges between random circles (traps are the scenes' purpose, not dead ends)."""
    radii, mask = radii.clone(), mask.clone()
    for k in range(first, centers.shape[1]):
        ck = centers[:, k : k + 1]  # (B, 1, d)
        others = torch.linalg.vector_norm(centers[:, :k] - ck, dim=-1) - radii[:, :k] - config.gap  # (B, k)
        others = torch.where(mask[:, :k], others, torch.full_like(others, float("inf"))).amin(-1)
        clear = torch.linalg.vector_norm(free - ck, dim=-1).amin(-1) - config.free_margin  # (B,)
        r = torch.minimum(torch.minimum(radii[:, k], bound[:, k]), torch.minimum(others, clear))
        keep = mask[:, k] & (r >= config.extra_radius[0])
        radii[:, k], mask[:, k] = torch.where(keep, r, radii[:, k]), keep
    return radii, mask
