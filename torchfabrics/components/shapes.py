"""Obstacles as per-call data: one protocol for every shape, shared by the fabric's barrier and the envs.

An obstacle set is a frozen dataclass of padded batch-first tensors, (B, K, ...) for K slots, with a ``mask`` (B, K)
(True: the slot holds an obstacle; None: all do), and optional ``velocities`` and ``accelerations`` (B, K, d): each
obstacle translates, x_k(t) = x_k + v_k t + a_k t^2 / 2 (rotations stay fixed). The kinds:

    Spheres(centers, radii)                 balls (B, K, d), (B, K)
    Capsules(starts, ends, radii)           segments with radii: rods, cables, a person's limbs
    Boxes(centers, half_extents, rotations) oriented boxes: tables, shelves, bins (rotations body -> world)
    Planes(normals, offsets)                half-spaces {x : n . x >= offset} are free: floors, walls, table tops
    Points(points, radii=None)              a point cloud (e.g. a depth camera's), radii 0 by default

Each kind is a *core* (a point, a segment, a solid box, a plane) and a ``size`` (B, K) around it (the radius; 0 for
boxes and planes): the signed surface distance of a point y is s(y) = dist(y, core) - size, exact for each shape and
negative inside (``signed_distance``; a box's inside distance is minus the distance to its nearest face). For the
barrier the kinds give the core distance, its unit normal n = d dist / dy and the curvature w^T H w of a relative
velocity w (H = d^2 dist / dy^2): (I - n n^T) / rho for a point, minus the axis term inside a segment, the clamped
axes for a box, 0 for a plane and inside a box. Signed distances are 1-Lipschitz, which the fabric's screening uses.

Checks (when values are checked, see ``torchfabrics.checks``): shapes, dtypes and devices of every field, finite
values, sizes > 0 (radii, half extents; >= 0 for points) in active slots, rotations orthonormal with det +1, normals
nonzero. A normal that is not a unit vector is normalized together with its offset (the same half-space).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import Tensor

from ..checks import check_tensor, data_checks
from ..tree import broadcast, rebuild

__all__ = ["Boxes", "Capsules", "Obstacles", "Planes", "Points", "Spheres", "as_obstacle_sets", "sphere_gap"]


def sphere_gap(points: Tensor, centers: Tensor, radii, mask: Tensor | None = None) -> Tensor:
    """Surface distances |p - c| - r (...) of points (..., d) to spheres with centers (..., d) and radii (...), all
    broadcast; +inf where ``mask`` (...) is False. Summed over d one coordinate at a time (a reduction over a last
    dim of 2 or 3 is several times slower)."""
    comp = [(points[..., i] - centers[..., i]) ** 2 for i in range(points.shape[-1])]
    gap = torch.sqrt(sum(comp[1:], comp[0])) - radii
    return gap if mask is None else torch.where(mask, gap, float("inf"))


def _dot(a: Tensor, b: Tensor) -> Tensor:
    """Sum over the leading (component) dim of component-major tensors, one coordinate at a time."""
    out = a[0] * b[0]
    for i in range(1, a.shape[0]):
        out = out + a[i] * b[i]
    return out


def _major(t: Tensor) -> Tensor:
    """(B, K, d) -> (d, K, B, 1): component-major, broadcast over a trailing points dim."""
    return t.permute(2, 1, 0).unsqueeze(-1)


def _safe_div(a: Tensor, b: Tensor) -> Tensor:
    return a / torch.where(b > 0, b, torch.ones_like(b))


class Obstacles:
    """The protocol of an obstacle set (a frozen dataclass with the fields ``mask``, ``velocities``,
    ``accelerations`` and its own; see the module docstring). Subclasses set ``positions`` (the fields that
    translate with the obstacles) and implement ``sizes``, ``core`` and ``features``."""

    positions: tuple[str, ...] = ()
    per_obstacle: tuple[str, ...] = ()  # the (B, K, ...) fields gathered by ``take``, besides the three common ones

    # construction ------------------------------------------------------------------------------------------------
    def _check_common(self, first: Tensor, name: str) -> None:
        """Check mask, velocities and accelerations against the set's first field ``first`` (B, K, d)."""
        B, K, d = first.shape
        if self.mask is not None:
            m = self.mask
            if not isinstance(m, Tensor) or m.dtype != torch.bool or tuple(m.shape) != (B, K):
                got = f"{m.dtype} {tuple(m.shape)}" if isinstance(m, Tensor) else type(m).__name__
                raise ValueError(f"{name}.mask must be a bool tensor of shape ({B}, {K}); got {got}")
        for field in ("velocities", "accelerations"):
            v = getattr(self, field)
            if v is not None:
                check_tensor(v, f"{name}.{field}", (B, K, d), like=first)

    def _check_positive(self, values: Tensor, name: str, allow_zero: bool = False) -> None:
        if not data_checks():
            return
        active = self.active
        while active.ndim < values.ndim:
            active = active.unsqueeze(-1)
        ok = values >= 0 if allow_zero else values > 0
        if not bool((ok | ~active).all()):
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name} must be {bound} for every active (unmasked) obstacle")

    # shape --------------------------------------------------------------------------------------------------------
    @property
    def _first(self) -> Tensor:
        return getattr(self, self.positions[0]) if self.positions else self.normals

    @property
    def batch(self) -> int:
        return self._first.shape[0]

    @property
    def count(self) -> int:
        """K, the slots."""
        return self._first.shape[1]

    @property
    def dim(self) -> int:
        return self._first.shape[2]

    @property
    def active(self) -> Tensor:
        """(B, K) bool: the slots that hold an obstacle."""
        if self.mask is not None:
            return self.mask
        return torch.ones(self._first.shape[:2], dtype=torch.bool, device=self._first.device)

    @property
    def moving(self) -> bool:
        """Whether the set carries velocities or accelerations."""
        return self.velocities is not None or self.accelerations is not None

    # motion -------------------------------------------------------------------------------------------------------
    def at(self, dt) -> Obstacles:
        """The set ``dt`` (s; a float or a (B,) tensor, one time per row) later: positions + v dt + a dt^2 / 2,
        velocities + a dt."""
        if not self.moving:
            return self
        first = self._first
        t = torch.as_tensor(dt, dtype=first.dtype, device=first.device)
        t = t.view(-1, 1, 1) if t.ndim else t
        v, a = self.velocities, self.accelerations
        shift = 0.0 if v is None else v * t
        if a is not None:
            shift = shift + 0.5 * a * t * t
        fields = self._translated(shift)
        if a is not None:
            fields["velocities"] = (torch.zeros_like(a) if v is None else v) + a * t
        return rebuild(self, **fields)

    def _translated(self, shift: Tensor) -> dict:
        """The position fields moved by ``shift`` (B, K, d)."""
        return {name: getattr(self, name) + shift for name in self.positions}

    def take(self, index: Tensor) -> Obstacles:
        """Obstacles ``index`` (B, C) of each row, as a set of C slots."""
        B, C = index.shape
        fields = {}
        for name in (*self.per_obstacle, "mask", "velocities", "accelerations"):
            t = getattr(self, name)
            if t is not None:
                fields[name] = t.gather(1, index.view(B, C, *(1,) * (t.ndim - 2)).expand(B, C, *t.shape[2:]))
        return rebuild(self, **fields)

    def empty_like(self, batch: int, slots: int) -> Obstacles:
        """A set of this kind and structure (motion, rotations) with ``slots`` empty (masked) slots for ``batch`` rows
        (this set's batch, or any from a batch-1 set): padding for a fixed slot count."""
        if batch != self.batch and self.batch != 1:
            raise ValueError(f"batch must be {self.batch} (or the set's batch must be 1); got {batch}")
        if not self.count:
            raise ValueError("empty_like needs a set with at least one slot (its values fill the empty slots)")
        index = torch.zeros(self.batch, slots, dtype=torch.long, device=self._first.device)
        taken = broadcast(self.take(index), batch)
        mask = torch.zeros(batch, slots, dtype=torch.bool, device=self._first.device)
        return rebuild(taken, mask=mask)

    # geometry -----------------------------------------------------------------------------------------------------
    @property
    def sizes(self) -> Tensor:
        """(B, K) m: the offset of the surface from the core (the radius; 0 for boxes and planes)."""
        raise NotImplementedError

    def core(self, y: Tensor, w: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor | None]:
        """The core distance dist (K, B, P), its unit normal n (d, K, B, P) and, given relative velocities w
        (d, K, B, P) (or broadcastable), the curvature w^T H w (K, B, P), for points y (d, 1, B, P) (component-major).
        Masked slots give finite values (the callers mask them)."""
        raise NotImplementedError

    def distance(self, points: Tensor) -> Tensor:
        """The core distances (B, P, K) of points (B, P, d) (the obstacles' slots last and contiguous: the layout for
        many obstacles); masked slots give finite values (the callers mask them)."""
        raise NotImplementedError

    def signed_distance(self, points: Tensor, radii=None) -> Tensor:
        """Signed surface distances (B, P, K) (m) of points (B, P, d) with optional ``radii`` (P,) or (B, P) to the
        obstacles: dist(y, core) - size - radius; negative inside, +inf for empty slots."""
        B, P, d = points.shape
        if d != self.dim or (B != self.batch and self.batch != 1):
            raise ValueError(f"points must have shape ({self.batch}, P, {self.dim}); got {tuple(points.shape)}")
        gap = self.distance(points) - self.sizes.to(points)[:, None]  # (B, P, K)
        if radii is not None:
            r = torch.as_tensor(radii, dtype=points.dtype, device=points.device)
            gap = gap - (r[None, :, None] if r.ndim == 1 else r[..., None])
        return torch.where(self.active[:, None], gap, float("inf"))

    def features(self, center: Tensor, half: Tensor, scale: float = 1.0, speed: float = 1.0) -> Tensor:
        """Observation features (B, K, F) (``feature_names``): positions as (p - center) / half (``center``,
        ``half`` (d,): a workspace box), lengths / ``scale`` (m), velocities / ``speed`` (m/s), and a last 1; zeros
        in empty slots."""
        raise NotImplementedError

    @classmethod
    def feature_names(cls, dim: int) -> tuple[str, ...]:
        """The names of the F features of one obstacle in ``dim`` dimensions."""
        raise NotImplementedError

    def _finish(self, parts: list[Tensor], speed: float) -> Tensor:
        d = self.dim
        v = self.velocities if self.velocities is not None else torch.zeros_like(self._first[..., :d])
        f = torch.cat([*parts, v / speed, torch.ones_like(v[..., :1])], -1)
        return f * self.active[..., None].to(f.dtype)


def _pairs(points: Tensor, centers: Tensor) -> list[Tensor]:
    """The components of y_p - c_k, (B, P, K) each, for points (B, P, d) and centers (B, K, d)."""
    return [points[..., i, None] - centers[:, None, :, i] for i in range(points.shape[-1])]


def _length(parts: list[Tensor]) -> Tensor:
    return torch.sqrt(sum(v * v for v in parts[1:]) + parts[0] * parts[0]) if len(parts) > 1 else parts[0].abs()


def _point_core(c: Tensor, y: Tensor, w: Tensor | None):
    """The core quantities of points c (d, K, B, 1) (see ``Obstacles.core``)."""
    diff = y - c  # (d, K, B, P)
    rho = torch.sqrt(_dot(diff, diff))
    n = diff / torch.where(rho > 0, rho, torch.ones_like(rho))
    if w is None:
        return rho, n, None
    wn = _dot(w, n)
    return rho, n, _safe_div(_dot(w, w) - wn * wn, rho)


def _check_first(t, name: str) -> Tensor:
    return check_tensor(t, name, ("B", "K", "d"))


@dataclass(frozen=True)
class Spheres(Obstacles):
    """K balls per batch entry: ``centers`` (B, K, d), ``radii`` (B, K) > 0 where ``mask`` (B, K) is True; optional
    ``velocities`` and ``accelerations`` (B, K, d)."""

    centers: Tensor
    radii: Tensor
    mask: Tensor | None = None
    velocities: Tensor | None = None
    accelerations: Tensor | None = None

    positions = ("centers",)
    per_obstacle = ("centers", "radii")

    def __post_init__(self) -> None:
        c = _check_first(self.centers, "obstacles.centers")
        check_tensor(self.radii, "obstacles.radii", (c.shape[0], c.shape[1]), like=c)
        self._check_common(c, "obstacles")
        self._check_positive(self.radii, "obstacles.radii")

    @property
    def sizes(self) -> Tensor:
        return self.radii

    def core(self, y, w=None):
        return _point_core(_major(self.centers), y, w)

    def distance(self, points):
        return _length(_pairs(points, self.centers))

    def features(self, center, half, scale=1.0, speed=1.0):
        return self._finish([(self.centers - center) / half, self.radii[..., None] / scale], speed)

    @classmethod
    def feature_names(cls, dim):
        return (*_axes("center", dim), "radius", *_axes("velocity", dim), "active")


@dataclass(frozen=True)
class Points(Obstacles):
    """A point cloud: ``points`` (B, K, d) with optional ``radii`` (B, K) >= 0 (None: 0, bare points), ``mask``
    (B, K), ``velocities`` and ``accelerations`` (B, K, d)."""

    points: Tensor
    radii: Tensor | None = None
    mask: Tensor | None = None
    velocities: Tensor | None = None
    accelerations: Tensor | None = None

    positions = ("points",)
    per_obstacle = ("points", "radii")

    def __post_init__(self) -> None:
        p = _check_first(self.points, "obstacles.points")
        self._check_common(p, "obstacles")
        if self.radii is not None:
            check_tensor(self.radii, "obstacles.radii", (p.shape[0], p.shape[1]), like=p)
            self._check_positive(self.radii, "obstacles.radii", allow_zero=True)

    @property
    def sizes(self) -> Tensor:
        return torch.zeros_like(self.points[..., 0]) if self.radii is None else self.radii

    def core(self, y, w=None):
        return _point_core(_major(self.points), y, w)

    def distance(self, points):
        return _length(_pairs(points, self.points))

    def features(self, center, half, scale=1.0, speed=1.0):
        return self._finish([(self.points - center) / half, self.sizes[..., None] / scale], speed)

    @classmethod
    def feature_names(cls, dim):
        return (*_axes("point", dim), "radius", *_axes("velocity", dim), "active")


@dataclass(frozen=True)
class Capsules(Obstacles):
    """K segments with radii: ``starts``, ``ends`` (B, K, d), ``radii`` (B, K) > 0 (the surface: points within r of
    the segment); ``mask`` (B, K), ``velocities`` and ``accelerations`` (B, K, d) (both ends move together). A
    segment of length 0 is a sphere."""

    starts: Tensor
    ends: Tensor
    radii: Tensor
    mask: Tensor | None = None
    velocities: Tensor | None = None
    accelerations: Tensor | None = None

    positions = ("starts", "ends")
    per_obstacle = ("starts", "ends", "radii")

    def __post_init__(self) -> None:
        a = _check_first(self.starts, "obstacles.starts")
        check_tensor(self.ends, "obstacles.ends", tuple(a.shape), like=a)
        check_tensor(self.radii, "obstacles.radii", (a.shape[0], a.shape[1]), like=a)
        self._check_common(a, "obstacles")
        self._check_positive(self.radii, "obstacles.radii")

    @property
    def sizes(self) -> Tensor:
        return self.radii

    def core(self, y, w=None):
        a, seg = _major(self.starts), _major(self.ends - self.starts)  # (d, K, B, 1)
        length2 = _dot(seg, seg)
        raw = _safe_div(_dot(y - a, seg), length2)  # (K, B, P)
        t = raw.clamp(0.0, 1.0)
        rho, n, quad = _point_core(a + t * seg, y, w)
        if w is not None:  # inside the segment the axis direction does not bend the distance
            axis = _safe_div(_dot(w, seg), torch.sqrt(length2))
            inner = (raw > 0) & (raw < 1)
            quad = quad - torch.where(inner, _safe_div(axis * axis, rho), torch.zeros_like(quad))
        return rho, n, quad

    def distance(self, points):
        rel, seg = _pairs(points, self.starts), (self.ends - self.starts)[:, None]  # (B, P, K) each; (B, 1, K, d)
        parts = [seg[..., i] for i in range(len(rel))]
        length2 = sum(v * v for v in parts)
        t = _safe_div(sum(r * v for r, v in zip(rel, parts, strict=True)), length2).clamp(0.0, 1.0)
        return _length([r - t * v for r, v in zip(rel, parts, strict=True)])

    def features(self, center, half, scale=1.0, speed=1.0):
        ends = [(self.starts - center) / half, (self.ends - center) / half]
        return self._finish([*ends, self.radii[..., None] / scale], speed)

    @classmethod
    def feature_names(cls, dim):
        return (*_axes("start", dim), *_axes("end", dim), "radius", *_axes("velocity", dim), "active")


ROTATION_TOLERANCE = {torch.float32: 1e-4, torch.float64: 1e-9}  # max |R^T R - I| of a rotation


@dataclass(frozen=True)
class Boxes(Obstacles):
    """K oriented boxes: ``centers`` (B, K, d), ``half_extents`` (B, K, d) > 0, ``rotations`` (B, K, d, d) body to
    world (None: axis aligned); ``mask`` (B, K), ``velocities`` and ``accelerations`` (B, K, d) (translation only).
    Signed distance in the box frame, p = R^T (y - c): |max(|p| - h, 0)| + min(max_i (|p_i| - h_i), 0)."""

    centers: Tensor
    half_extents: Tensor
    rotations: Tensor | None = None
    mask: Tensor | None = None
    velocities: Tensor | None = None
    accelerations: Tensor | None = None

    positions = ("centers",)
    per_obstacle = ("centers", "half_extents", "rotations")

    def __post_init__(self) -> None:
        c = _check_first(self.centers, "obstacles.centers")
        B, K, d = c.shape
        check_tensor(self.half_extents, "obstacles.half_extents", (B, K, d), like=c)
        self._check_common(c, "obstacles")
        self._check_positive(self.half_extents, "obstacles.half_extents")
        if self.rotations is not None:
            R = check_tensor(self.rotations, "obstacles.rotations", (B, K, d, d), like=c)
            if data_checks():
                eye = torch.eye(d, dtype=R.dtype, device=R.device)
                error = (R.mT @ R - eye).abs().amax((-2, -1))
                det = torch.linalg.det(R) if B * K else error
                ok = (error <= ROTATION_TOLERANCE[R.dtype]) & (det > 0)
                if not bool((ok | ~self.active).all()):
                    bad = torch.nonzero(~ok & self.active)[:4].tolist()
                    raise ValueError(
                        f"obstacles.rotations must be rotations (orthonormal, det +1) for every active box; not at "
                        f"[batch, slot] {bad} (max |R^T R - I| {float(error.max()):.3g})"
                    )

    @property
    def sizes(self) -> Tensor:
        return torch.zeros_like(self.centers[..., 0])

    def _local(self, v: Tensor) -> Tensor:
        """World vectors (d, K, B, P) in the box frames: R^T v."""
        if self.rotations is None:
            return v
        R = self.rotations.permute(2, 3, 1, 0).unsqueeze(-1)  # (d, d, K, B, 1): R[j, i]
        return torch.stack([_dot(R[:, i], v) for i in range(v.shape[0])])

    def _world(self, v: Tensor) -> Tensor:
        if self.rotations is None:
            return v
        R = self.rotations.permute(2, 3, 1, 0).unsqueeze(-1)
        return torch.stack([_dot(R[j], v) for j in range(v.shape[0])])

    def core(self, y, w=None):
        p = self._local(y - _major(self.centers))  # (d, K, B, P)
        h = _major(self.half_extents)
        excess = p.abs() - h
        clamped = excess.clamp_min(0.0)
        outside = torch.sqrt(_dot(clamped, clamped))  # (K, B, P)
        deepest = excess.amax(0)
        dist = outside + deepest.clamp_max(0.0)
        face = torch.nn.functional.one_hot(excess.argmax(0), p.shape[0]).movedim(-1, 0).to(p.dtype)
        out = outside > 0
        n_local = torch.where(out, p.sign() * _safe_div(clamped, outside), p.sign() * face)
        n = self._world(n_local)
        if w is None:
            return dist, n, None
        wl = self._local(w)
        cw = wl * (excess > 0)  # the clamped axes (outside)
        wn = _dot(wl, n_local)
        quad = torch.where(out, _safe_div(_dot(cw, cw) - wn * wn, outside), torch.zeros_like(dist))
        return dist, n, quad

    def distance(self, points):
        rel = _pairs(points, self.centers)  # (B, P, K) each
        if self.rotations is not None:  # p_i = sum_j R_ji (y_j - c_j)
            R = self.rotations[:, None]  # (B, 1, K, d, d)
            rel = [sum(R[..., j, i] * rel[j] for j in range(len(rel))) for i in range(len(rel))]
        excess = [r.abs() - self.half_extents[:, None, :, i] for i, r in enumerate(rel)]
        outside = _length([e.clamp_min(0.0) for e in excess])
        deepest = excess[0]
        for e in excess[1:]:
            deepest = torch.maximum(deepest, e)
        return outside + deepest.clamp_max(0.0)

    def features(self, center, half, scale=1.0, speed=1.0):
        d = self.dim
        R = self.rotations
        if R is None:
            R = torch.eye(d, dtype=self.centers.dtype, device=self.centers.device).expand(*self.centers.shape[:2], d, d)
        axes = R[..., :, : d - 1].mT.flatten(-2)  # the first d - 1 body axes in world (the last follows)
        return self._finish([(self.centers - center) / half, self.half_extents / scale, axes], speed)

    @classmethod
    def feature_names(cls, dim):
        axes = [f"axis{i}_{c}" for i in range(dim - 1) for c in _axes("", dim)]
        return (*_axes("center", dim), *_axes("half_extent", dim), *axes, *_axes("velocity", dim), "active")


@dataclass(frozen=True)
class Planes(Obstacles):
    """K half-spaces: the free side of plane k is {x : n_k . x >= offset_k}, ``normals`` (B, K, d) (nonzero; a
    non-unit normal is normalized with its offset, the same half-space) and ``offsets`` (B, K) (m); ``mask``
    (B, K), ``velocities`` and ``accelerations`` (B, K, d) (the plane translates; only the normal part matters)."""

    normals: Tensor
    offsets: Tensor
    mask: Tensor | None = None
    velocities: Tensor | None = None
    accelerations: Tensor | None = None

    per_obstacle = ("normals", "offsets")

    def __post_init__(self) -> None:
        n = _check_first(self.normals, "obstacles.normals")
        check_tensor(self.offsets, "obstacles.offsets", (n.shape[0], n.shape[1]), like=n)
        self._check_common(n, "obstacles")
        length = torch.sqrt((n * n).sum(-1))
        if data_checks() and not bool(((length > 0) | ~self.active).all()):
            raise ValueError("obstacles.normals must be nonzero for every active plane")
        length = torch.where(length > 0, length, torch.ones_like(length))
        object.__setattr__(self, "normals", n / length[..., None])
        object.__setattr__(self, "offsets", self.offsets / length)

    @property
    def sizes(self) -> Tensor:
        return torch.zeros_like(self.offsets)

    def _translated(self, shift: Tensor) -> dict:
        return {"offsets": self.offsets + (self.normals * shift).sum(-1)}

    def core(self, y, w=None):
        n = _major(self.normals)  # (d, K, B, 1)
        dist = _dot(n, y) - self.offsets.T.unsqueeze(-1)  # (K, B, P)
        n = n.expand(-1, -1, -1, y.shape[-1])
        return dist, n, None if w is None else torch.zeros_like(dist)

    def distance(self, points):
        dist = sum(points[..., i, None] * self.normals[:, None, :, i] for i in range(points.shape[-1]))
        return dist - self.offsets[:, None]

    def features(self, center, half, scale=1.0, speed=1.0):
        height = (self.offsets - (self.normals * center).sum(-1)) / scale  # the offset seen from the box's center
        return self._finish([self.normals, height[..., None]], speed)

    @classmethod
    def feature_names(cls, dim):
        return (*_axes("normal", dim), "offset", *_axes("velocity", dim), "active")


def _axes(name: str, dim: int) -> tuple[str, ...]:
    return tuple(f"{name}{'_' if name else ''}{c}" for c in "xyzw"[:dim])


KINDS = (Spheres, Capsules, Boxes, Planes, Points)


def as_obstacle_sets(value, name: str = "obstacles") -> tuple[Obstacles, ...]:
    """An ``obstacles`` input (one set, or a tuple or list of sets of any kinds) as a tuple of sets."""
    sets = tuple(value) if isinstance(value, tuple | list) else (value,)
    for i, s in enumerate(sets):
        if not isinstance(s, Obstacles) or not dataclasses.is_dataclass(s):
            where = name if len(sets) == 1 and not isinstance(value, tuple | list) else f"{name}[{i}]"
            kinds = ", ".join(k.__name__ for k in KINDS)
            raise TypeError(f"{where} must be an obstacle set ({kinds} from torchfabrics.components); got "
                            f"{type(s).__name__}")
    return sets
