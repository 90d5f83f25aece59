"""A serial-chain robot (kinematics, joint limits, a ready configuration, collision spheres) and the
collision-sphere YAML loader."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
import yaml
from torch import Tensor

from .chain import KinematicChain, LinkPoints


@dataclass(frozen=True)
class CollisionSpheres:
    """S spheres on links: ``links`` (S names), ``centers`` (S, 3) in the link frames, ``radii`` (S,) and the
    self-collision ``pairs`` (C, 2) of sphere indices (spheres on non-adjacent links)."""

    links: tuple[str, ...]
    centers: Tensor
    radii: Tensor
    pairs: Tensor


def load_spheres(source, chain: KinematicChain) -> CollisionSpheres:
    """Collision spheres from a YAML file (str, PathLike or ``importlib.resources`` file) or an already loaded dict:

    chain_joints: [joint_1, ...]   # optional: the chain's movable joints they were fitted on (else refused)
    spheres:            # link name: list of [x, y, z, radius] (m, in the link frame)
      link_a: [[0.0, 0.0, 0.1, 0.08], ...]
    self_collision:     # link pairs whose spheres must stay apart (links two or more joints apart)
      - [link_a, link_c]
    """
    if isinstance(source, str | os.PathLike):
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"spheres: no YAML file at {str(path)!r}")
        source = path
    data = source if isinstance(source, dict) else yaml.safe_load(source.read_text())
    if not isinstance(data, dict) or not isinstance(data.get("spheres"), dict):
        raise ValueError("spheres YAML must be a mapping with a 'spheres' mapping of link name -> [[x, y, z, r], ...]")
    fitted = data.get("chain_joints")
    if fitted is not None and (not isinstance(fitted, list) or [str(j) for j in fitted] != list(chain.joint_names)):
        raise ValueError(
            f"spheres: fitted on the chain of joints {fitted}, but this robot's chain has {list(chain.joint_names)}; "
            "load the URDF with the root_link and end_link they were fitted with, or fit them again"
        )
    links, rows = [], []
    for link, items in data["spheres"].items():
        chain.locate(link)  # raises on unknown link names
        if not isinstance(items, list) or not items:
            raise ValueError(f"spheres[{link!r}] must be a non-empty list of [x, y, z, radius]")
        for item in items:
            numbers = isinstance(item, list) and all(isinstance(v, int | float) for v in item)
            if not numbers or len(item) != 4 or not math.isfinite(sum(item)) or not item[3] > 0:
                raise ValueError(f"spheres[{link!r}] entries must be finite [x, y, z, radius > 0]; got {item!r}")
            links.append(link)
            rows.append([float(v) for v in item])
    spheres = torch.tensor(rows, dtype=torch.float64)  # (S, 4)
    pairs = []
    for pair in data.get("self_collision") or []:
        if not isinstance(pair, list) or len(pair) != 2 or any(name not in links for name in pair):
            raise ValueError(f"self_collision entries must be [link, link] of links with spheres; got {pair!r}")
        (fa, _), (fb, _) = chain.locate(pair[0]), chain.locate(pair[1])
        if abs(fa - fb) < 2:
            raise ValueError(
                f"self_collision pair {pair} is on the same or adjacent joint frames; they cannot separate"
            )
        ia = [i for i, name in enumerate(links) if name == pair[0]]
        ib = [i for i, name in enumerate(links) if name == pair[1]]
        pairs += [(i, j) for i in ia for j in ib]
    pairs_t = torch.tensor(pairs, dtype=torch.long).reshape(-1, 2)
    return CollisionSpheres(tuple(links), spheres[:, :3], spheres[:, 3], pairs_t)


class Robot:
    """A serial-chain robot: ``chain`` kinematics, joint limits ``lower``/``upper`` (n,), a ``ready``
    configuration (n,) (default: mid-limits, 0 where a limit is infinite), the ``end_link`` and optional
    ``spheres``. Build one with ``load_urdf`` (or ``load_panda``); ``pk_chain`` is pytorch-kinematics' chain;
    ``geometry``: chain link name -> the URDF shapes moving with it (``link_geometry``; for ``fit_collision_spheres``).
    """

    def __init__(
        self,
        chain: KinematicChain,
        end_link: str,
        ready=None,
        spheres: CollisionSpheres | None = None,
        name: str = "robot",
        pk_chain=None,
        geometry: Mapping[str, tuple] | None = None,
    ):
        if not isinstance(chain, KinematicChain):
            raise TypeError(f"chain must be a KinematicChain; got {type(chain).__name__}")
        for arg, value in (("end_link", end_link), ("name", name)):
            if not isinstance(value, str):
                raise TypeError(f"{arg} must be a str; got {value!r}")
        if spheres is not None and not isinstance(spheres, CollisionSpheres):
            raise TypeError(f"spheres must be a CollisionSpheres or None; got {type(spheres).__name__}")
        chain.locate(end_link)
        self.chain, self.end_link, self.spheres, self.name, self.pk_chain = chain, end_link, spheres, name, pk_chain
        self.geometry = dict(geometry or {})
        mid = torch.where(torch.isfinite(chain.lower + chain.upper), (chain.lower + chain.upper) / 2, 0.0)
        try:
            self.ready = mid if ready is None else torch.as_tensor(ready, dtype=torch.float64).flatten()
        except (TypeError, ValueError, RuntimeError):
            raise TypeError(f"ready must be {chain.n} joint values (rad or m); got {ready!r}") from None
        if self.ready.shape != (chain.n,):
            names = ", ".join(chain.joint_names)
            raise ValueError(
                f"ready must hold {chain.n} values, one per joint ({names}); got {self.ready.numel()}: "
                f"{[round(v, 6) for v in self.ready.tolist()]}"
            )
        outside = ~((self.ready > chain.lower) & (self.ready < chain.upper))
        if bool(outside.any()):
            j = int(torch.nonzero(outside)[0])
            raise ValueError(
                f"ready must lie strictly inside the joint limits: joint {chain.joint_names[j]!r} is "
                f"{float(self.ready[j]):.6g}, its limits [{float(chain.lower[j]):.6g}, {float(chain.upper[j]):.6g}]"
            )

    def with_spheres(self, spheres: CollisionSpheres) -> Robot:
        """This robot with the collision ``spheres`` (e.g. from ``fit_collision_spheres``)."""
        return Robot(self.chain, self.end_link, self.ready, spheres, self.name, self.pk_chain, self.geometry)

    @property
    def n(self) -> int:
        return self.chain.n

    @property
    def lower(self) -> Tensor:
        return self.chain.lower

    @property
    def upper(self) -> Tensor:
        return self.chain.upper

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.chain.joint_names

    @property
    def reach(self) -> float:
        """The robot's size (m): the largest distance from the base of its joint origins and its end link at the
        ``ready`` pose (the Panda's: 0.762)."""
        q = self.ready[None]
        points = torch.cat([self.chain.frames(q)[0, :, :3, 3], self.end_effector()(q).view(1, 3)])
        return float(points.norm(dim=-1).max())

    def points(self, links: Sequence[str], offsets) -> LinkPoints:
        """Points at ``offsets`` (P, 3) in the frames of ``links``: x (B, 3P)."""
        return self.chain.points(links, offsets)

    def end_effector(self, offset=(0.0, 0.0, 0.0)) -> LinkPoints:
        """The point ``offset`` in the end link's frame: x (B, 3)."""
        return self.chain.points([self.end_link], [list(offset)])

    def _require_spheres(self) -> CollisionSpheres:
        if self.spheres is None:
            raise ValueError(f"robot {self.name!r} has no collision spheres; load it with spheres=<yaml file>")
        return self.spheres

    def collision_points(self) -> LinkPoints:
        """The collision-sphere centers: x (B, 3S); their radii are ``sphere_radii``."""
        s = self._require_spheres()
        return self.chain.points(s.links, s.centers)

    @property
    def sphere_radii(self) -> Tensor:
        """(S,) float64."""
        return self._require_spheres().radii

    @property
    def self_collision_pairs(self) -> Tensor:
        """(C, 2) long: sphere index pairs that must not touch."""
        return self._require_spheres().pairs

    def __repr__(self) -> str:
        spheres = 0 if self.spheres is None else len(self.spheres.links)
        return f"Robot({self.name!r}, n={self.n}, end_link={self.end_link!r}, spheres={spheres})"
