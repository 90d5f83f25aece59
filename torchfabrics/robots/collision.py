"""Collision spheres for any URDF robot, fitted to its own link geometry, and the self-collision pairs for them.

``fit_collision_spheres(robot)`` samples the surface of the geometry moving with each chain frame
(``robot.geometry``: the links' collision, else visual, shapes; see ``link_geometry``), covers the samples with
few spheres (``spheres.fit_link_spheres``), grows the radii over ``CHECK`` times as many fresh samples
(``spheres.grow_to_cover``: the surface between the fitted samples), adds ``pad`` and picks the self-collision
pairs (``spheres.self_collision_pairs``: links two or more joints apart that come close somewhere in the joint
space but do not touch at the ready pose). ``spheres_text`` writes them as the YAML that ``load_spheres`` reads;
``coverage`` measures them on freshly sampled surface points.

``python -m torchfabrics.robots.urdf_spheres ROBOT.urdf --end-link LINK --out spheres.yaml`` does it from a shell.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from . import spheres as fit
from .chain import KinematicChain
from .robot import CollisionSpheres, Robot, load_spheres
from .shapes import sample_union
from .urdf import load_urdf

MARGIN = 0.03  # m: how far a sphere may reach past its link (before the growth)
SAMPLES = 2000  # per chain frame, for the fit (its cost grows with the square)
MANY_SHAPES = 64  # a link carrying more shapes is warned about before the fit
CHECK, GROWTH_SPACING = 4, 0.003  # the radii are grown over 4 x as many fresh samples, at least one per 3 mm x 3 mm


def surface_samples(
    robot: Robot, count: int = SAMPLES, seed: int = 0, spacing: float = math.inf
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Chain link name -> ``count`` area-uniform samples (points (count, 3), outward unit normals (count, 3)) on
    the surface of the union of the geometry moving with it, in that link's frame (float64); more on a link where
    that leaves fewer than one per ``spacing`` squared of surface (see ``shapes.sample_union``)."""
    if not robot.geometry:
        raise ValueError(f"robot {robot.name!r} has no link geometry (its URDF has no <collision> or <visual> shape)")
    return {
        link: sample_union(shapes, count, 1_000_003 * seed + 1000 * k, spacing)
        for k, (link, shapes) in enumerate(robot.geometry.items())
    }


def fit_collision_spheres(
    robot: Robot | str | Path,
    end_link: str | None = None,
    package_dirs: Mapping | None = None,
    *,
    margin: float | Mapping[str, float] = MARGIN,
    pad: float = 0.002,
    samples: int = SAMPLES,
    clearance: float = 0.5,
    reach: float = 0.02,
    seed: int = 0,
    progress: bool = True,
) -> CollisionSpheres:
    """Collision spheres covering the link geometry of ``robot`` (a ``Robot`` from ``load_urdf``, or a URDF path
    loaded with ``end_link`` and ``package_dirs``), with their self-collision pairs. ``progress``: a bar over the
    links on a terminal (tqdm); a link that carries more than ``MANY_SHAPES`` shapes (off-chain links swept over
    their joints) is warned about first, saying what to do.

    ``margin`` (m): how far a sphere may reach past its link before the growth (larger: fewer, fatter spheres;
    one for all, or link name -> margin, ``MARGIN`` for the links it does not name: large flat links such as a
    mobile base need more to stay at a few spheres); ``pad`` (m): added to the grown radii; ``samples``: per
    chain frame; ``clearance``, ``reach``: the pair selection's (``spheres.self_collision_pairs``; the ready pose
    is ``robot.ready``). Every fitted and growth sample lies inside a sphere of its link, and fresh ones do too up
    to ``pad`` (``coverage``; measured on the test robots: all inside). Takes a few seconds (about 0.4 s per
    chain frame at the default ``samples``).
    """
    if not isinstance(robot, Robot):
        robot = load_urdf(robot, end_link, package_dirs=package_dirs)
    elif end_link is not None or package_dirs is not None:
        raise ValueError("end_link and package_dirs are for a URDF path; pass them to load_urdf for a Robot")
    for link, shapes in robot.geometry.items():
        if len(shapes) > MANY_SHAPES:
            warnings.warn(
                f"fit_collision_spheres: link {link!r} carries {len(shapes)} shapes (links off the chain swept over "
                "their joints' ranges): the fit may take minutes; hold those joints at a value "
                "(load_urdf(..., hold={...})) or leave the links out (leave_out=[...])",
                stacklevel=2,
            )
    fitted = surface_samples(robot, samples, seed)
    fresh = surface_samples(robot, CHECK * samples, seed + 1, GROWTH_SPACING)
    options = {"margin": margin, "pad": pad, "clearance": clearance, "reach": reach, "seed": seed}
    return spheres_from_samples(robot.chain, robot.ready, fitted, fresh, **options, progress=progress)


def spheres_from_samples(
    chain: KinematicChain,
    ready,
    samples: Mapping,
    fresh: Mapping,
    *,
    margin: float | Mapping[str, float] = MARGIN,
    pad: float = 0.002,
    clearance: float = 0.5,
    reach: float = 0.02,
    seed: int = 0,
    progress: bool = False,
) -> CollisionSpheres:
    """The collision spheres of per-link surface ``samples`` (link name -> (points (N, 3), outward normals
    (N, 3)), in the link frames): fitted (``margin``: one, or link name -> margin, default ``MARGIN``), grown over
    the ``fresh`` samples of the same links (link name -> (points, normals)), padded by ``pad`` and paired at the
    ``ready`` pose (n,) (see ``fit_collision_spheres``)."""
    if isinstance(margin, Mapping) and (unknown := sorted(set(margin) - set(samples))):
        raise ValueError(f"margin names links that carry no spheres: {unknown}; those that do: {list(samples)}")
    margins = {link: margin.get(link, MARGIN) for link in samples} if isinstance(margin, Mapping) else margin
    fitted = fit.fit_link_spheres(samples, margins, progress=progress)
    grown = {link: (c, fit.grow_to_cover(c, r, fresh[link][0]) + pad) for link, (c, r) in fitted.items()}
    pairs = fit.self_collision_pairs(chain, grown, ready, clearance=clearance, reach=reach, seed=seed)
    rows = {link: torch.cat([c, r[:, None]], -1).tolist() for link, (c, r) in grown.items()}
    return load_spheres({"spheres": rows, "self_collision": [list(pair) for pair in pairs]}, chain)


def link_spheres(collision: CollisionSpheres) -> tuple[dict, list]:
    """``collision`` as link name -> (centers (S_l, 3), radii (S_l,)) and the link pairs of its sphere pairs."""
    groups = {}
    for k, link in enumerate(collision.links):
        groups.setdefault(link, []).append(k)
    per_link = {link: (collision.centers[index], collision.radii[index]) for link, index in groups.items()}
    pairs = dict.fromkeys((collision.links[i], collision.links[j]) for i, j in collision.pairs.tolist())
    return per_link, list(pairs)


def spheres_text(collision: CollisionSpheres, header: str = "", robot: Robot | None = None) -> str:
    """The ``load_spheres`` YAML of ``collision`` (``header``: comment lines on top; centers rounded, radii rounded
    up, so the written spheres contain these); with the ``robot`` they were fitted on, its chain's joints are
    recorded and the YAML is refused on another chain."""
    joints = None if robot is None else robot.joint_names
    return fit.spheres_yaml(*link_spheres(collision), header, joints=joints)


def coverage(
    robot: Robot, collision: CollisionSpheres, count: int = 10_000, seed: int = 7, configurations: int = 8
) -> tuple[float, float]:
    """(fraction of fresh surface samples outside every sphere, the largest distance (m) of one outside them;
    negative: all inside): ``count`` samples per chain frame (``seed``: not one the fit used, which are its seed
    and seed + 1), moved by the kinematics to the ready pose and ``configurations`` random ones within the limits
    (continuous joints: within +-pi)."""
    samples = surface_samples(robot, count, seed)
    names = [link for link, (points, _) in samples.items() for _ in range(len(points))]
    points = np.concatenate([points for points, _ in samples.values()])
    lower = torch.where(torch.isfinite(robot.lower), robot.lower, -torch.pi)
    upper = torch.where(torch.isfinite(robot.upper), robot.upper, torch.pi)
    g = torch.Generator().manual_seed(seed)
    q = lower + (upper - lower) * torch.rand(configurations, robot.n, generator=g, dtype=torch.float64)
    q = torch.cat([robot.ready[None], q])
    world = robot.points(names, points)(q).view(len(q), -1, 3)
    centers = robot.points(collision.links, collision.centers)(q).view(len(q), -1, 3)
    outside = (torch.cdist(world, centers) - collision.radii).amin(-1)  # (B, P): > 0 outside every sphere
    return float((outside > 0).double().mean()), float(outside.max())
