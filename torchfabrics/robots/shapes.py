"""Surface samples of URDF geometry: boxes, cylinders, spheres, capsules and meshes, and unions of them.

Each shape, in its own frame (cylinders and capsules along z, centered), has an ``area`` and a ``reach`` (the
largest distance of a point of it from its origin), draws ``sample(count, seed)``: area-uniform surface points
(count, 3) with outward unit normals (count, 3), and tells interior points (``inside``). Meshes are read with
trimesh (``pip install 'torchfabrics[mesh]'``: STL, OBJ, DAE, ...; its normals made consistent and outward), or
without it OBJ files only (``spheres.read_obj``). All float64 numpy.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from . import spheres
from .urdf_xml import Geometry


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


class Box:
    """The box of edge lengths ``size`` (x, y, z), centered."""

    def __init__(self, size):
        self.half = np.asarray(size, dtype=np.float64) / 2
        x, y, z = self.half
        self.faces = np.array([y * z, x * z, x * y])
        self.area, self.reach = float(8 * self.faces.sum()), float(np.linalg.norm(self.half))

    def sample(self, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        axis = rng.choice(3, size=count, p=self.faces / self.faces.sum())
        sign = rng.choice([-1.0, 1.0], size=count)
        points = rng.uniform(-self.half, self.half, (count, 3))
        points[np.arange(count), axis] = sign * self.half[axis]
        normals = np.zeros((count, 3))
        normals[np.arange(count), axis] = sign
        return points, normals

    def inside(self, points: np.ndarray) -> np.ndarray:
        return (np.abs(points) < self.half).all(-1)


class Capsule:
    """A capsule of ``radius`` around the z segment of ``length`` (a sphere at length 0); with ``caps=False`` a
    cylinder (flat caps)."""

    def __init__(self, radius: float, length: float, caps: bool = True):
        self.radius, self.length, self.caps = radius, length, caps
        self.side = 2 * math.pi * radius * length
        self.area = self.side + (4 if caps else 2) * math.pi * radius**2
        self.reach = length / 2 + radius if caps else math.hypot(length / 2, radius)

    def sample(self, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        h, r, angle = self.length / 2, self.radius, 2 * math.pi * rng.random(count)
        radial = np.stack([np.cos(angle), np.sin(angle), np.zeros(count)], -1)
        side = radial * r + np.array([0.0, 0.0, 1.0]) * rng.uniform(-h, h, (count, 1))
        if self.caps:  # the two hemispheres make one sphere: uniform directions, moved to the nearer end
            cap_normals = _unit(rng.normal(size=(count, 3)))
            caps = cap_normals * r + np.array([0.0, 0.0, h]) * np.sign(cap_normals[:, 2:])
        else:  # two flat disks, area-uniform at distance sqrt(u) r from the axis
            sign = rng.choice([-1.0, 1.0], size=(count, 1))
            cap_normals = np.array([0.0, 0.0, 1.0]) * sign
            caps = radial * r * np.sqrt(rng.random((count, 1))) + h * cap_normals
        on_cap = (rng.random(count) >= self.side / self.area)[:, None]
        return np.where(on_cap, caps, side), np.where(on_cap, cap_normals, radial)

    def inside(self, points: np.ndarray) -> np.ndarray:
        h = self.length / 2
        if not self.caps:
            return (np.linalg.norm(points[:, :2], axis=-1) < self.radius) & (np.abs(points[:, 2]) < h)
        axis = np.stack([0 * points[:, 0], 0 * points[:, 1], np.clip(points[:, 2], -h, h)], -1)
        return np.linalg.norm(points - axis, axis=-1) < self.radius


class Mesh:
    """A triangle mesh: ``vertices`` (V, 3), counter-clockwise ``faces`` (F, 3) seen from outside. ``inside``: by
    the face planes if the mesh is convex (as collision meshes often are), else by winding numbers."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices, self.faces = vertices, faces
        self.area = spheres.mesh_area(vertices, faces)
        self.low, self.high = vertices.min(0), vertices.max(0)
        self.reach = float(np.linalg.norm(vertices, axis=-1).max())
        tri = vertices[faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        keep = np.linalg.norm(normals, axis=-1) > 1e-12 * self.reach**2
        self.planes = _unit(normals[keep]), (_unit(normals[keep]) * tri[keep, 0]).sum(-1)  # n.x <= offset inside
        self.convex = bool((vertices @ self.planes[0].T - self.planes[1] <= 1e-5 * self.reach).all())

    def sample(self, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        return spheres.sample_surface(self.vertices, self.faces, count, seed)

    def inside(self, points: np.ndarray) -> np.ndarray:
        out = ((points > self.low) & (points < self.high)).all(-1)
        if self.convex:
            out[out] = (points[out] @ self.planes[0].T < self.planes[1]).all(-1)
        elif out.any():  # winding numbers only in the bounding box, about 2e6 point-triangle pairs at a time
            chunk = max(1, 2_000_000 // len(self.faces))
            out[out] = spheres.winding_number(self.vertices, self.faces, points[out], chunk) > 0.5
        return out


@functools.lru_cache(maxsize=64)
def read_mesh(path: Path, scale=(1.0, 1.0, 1.0), where: str = "") -> Mesh:
    """The mesh file ``path`` scaled by ``scale`` (x, y, z); ``where``: the element it is named by, for errors.
    Cached: the same arguments give the same (unmodified) ``Mesh``."""
    try:
        import trimesh
    except ImportError:
        if path.suffix.lower() != ".obj":
            raise ImportError(f"{where}: reading {path.name} needs trimesh: pip install 'torchfabrics[mesh]'") from None
        vertices, faces = spheres.read_obj(path)
    else:
        try:  # unprocessed first: processing would drop non-finite vertices silently
            mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as err:  # trimesh raises many types, and a missing dependency of a format among them
            raise ValueError(f"{where}: trimesh cannot read {path}: {type(err).__name__}: {err}") from err
        _check_mesh_data(np.asarray(mesh.vertices), np.asarray(mesh.faces), scale, f"{where}: the mesh {path}")
        mesh.process()
        mesh.fix_normals()
        vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    return checked_mesh(vertices, faces, scale, f"{where}: the mesh {path}")


def _check_mesh_data(vertices: np.ndarray, faces: np.ndarray, scale, name: str) -> np.ndarray:
    """``scale`` as a float64 array, after ValueErrors naming ``name`` for a non-finite or zero scale, non-finite
    vertices (V, 3) or face indices (F, 3) out of range."""
    scale = np.asarray(scale, dtype=np.float64)
    if not np.isfinite(scale).all() or (scale == 0).any():
        raise ValueError(f"{name}: scale must be finite and non-zero; got {scale.tolist()}")
    bad = np.flatnonzero(~np.isfinite(vertices).all(-1))
    if len(bad):
        raise ValueError(f"{name}: vertex {bad[0]} is not finite ({vertices[bad[0]].tolist()}; {len(bad)} such)")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"{name}: face indices must lie in [0, {len(vertices)}); got [{faces.min()}, {faces.max()}]")
    return scale


def checked_mesh(vertices: np.ndarray, faces: np.ndarray, scale, name: str) -> Mesh:
    """A ``Mesh`` of ``vertices`` (V, 3) and ``faces`` (F, 3) scaled by ``scale``: ValueError naming ``name`` for
    non-finite vertices or scale, a zero scale, face indices out of range, or no triangle of positive area
    (degenerate triangles are dropped)."""
    scale = _check_mesh_data(vertices, faces, scale, name)
    vertices = vertices * scale
    tri = vertices[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=-1)
    faces = faces[area > 0]  # degenerate triangles carry no surface
    if len(faces) == 0:
        raise ValueError(f"{name} has no triangle of positive area")
    return Mesh(vertices, faces if np.prod(scale) > 0 else faces[:, ::-1])


def shape_of(geometry: Geometry):
    """The ``Box``, ``Capsule`` (cylinders, spheres and capsules) or ``Mesh`` of a URDF ``Geometry``; raises its
    ``problem`` if it has one."""
    if geometry.problem is not None:
        raise ValueError(geometry.problem)
    if geometry.kind == "mesh":
        return read_mesh(geometry.mesh, geometry.size, geometry.where)
    if geometry.kind == "box":
        return Box(geometry.size)
    if geometry.kind == "sphere":
        return Capsule(geometry.size[0], 0.0)
    return Capsule(*geometry.size, caps=geometry.kind == "capsule")


def sample_union(geometries, count: int, seed: int = 0, spacing: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """``count`` area-uniform samples (points (count, 3), outward normals (count, 3)) on the surface of the union
    of ``geometries`` (``Geometry`` records, placed by their origins), or more where that leaves fewer than one
    per ``spacing`` squared (m^2) of surface: samples of one shape inside another are dropped (three times as
    many are drawn where there are several shapes)."""
    placed = [(shape_of(geometry), geometry.origin) for geometry in geometries]
    total, spare = sum(shape.area for shape, _ in placed), 1 if len(placed) == 1 else 3  # spare: for the dropped
    count = max(count, math.ceil(total / spacing**2))
    points, normals = [], []
    for k, (shape, T) in enumerate(placed):
        p, n = shape.sample(int(spare * count * shape.area / total) + 1, seed=seed + k)
        p, n = p @ T[:3, :3].T + T[:3, 3], n @ T[:3, :3].T
        keep = np.ones(len(p), dtype=bool)
        for j, (other, U) in enumerate(placed):
            if j != k:  # only points within the other shape's reach can be inside it
                near = np.flatnonzero(np.linalg.norm(p - U[:3, 3], axis=-1) < other.reach)
                keep[near] &= ~other.inside((p[near] - U[:3, 3]) @ U[:3, :3])
        points.append(p[keep])
        normals.append(n[keep])
    points, normals = np.concatenate(points), np.concatenate(normals)
    pick = np.random.default_rng(seed).choice(len(points), size=min(count, len(points)), replace=False)
    return points[pick], normals[pick]
