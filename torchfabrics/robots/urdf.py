"""URDF serial chains, read through pytorch-kinematics' URDF parser, as ``KinematicChain``s and ``Robot``s.

Joint origins and axes are taken in float64 from the parsed URDF (pytorch-kinematics' own chain rounds the
origin angles to float32); the pytorch-kinematics ``SerialChain`` of the same links is kept on the robot.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytorch_kinematics as pk
import torch
from pytorch_kinematics.urdf_parser_py.urdf import URDF

from .chain import KinematicChain
from .robot import Robot, load_spheres

_MOVABLE = {"revolute": True, "continuous": True, "prismatic": False}  # movable joint type -> is revolute


def _origin(origin) -> torch.Tensor:
    """(4, 4) float64 transform of a URDF <origin xyz rpy> (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    T = torch.eye(4, dtype=torch.float64)
    if origin is None:
        return T
    (cr, cp, cy), (sr, sp, sy) = ([f(v) for v in origin.rpy] for f in (math.cos, math.sin))
    T[:3, :3] = torch.tensor(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ],
        dtype=torch.float64,
    )
    T[:3, 3] = torch.tensor(origin.xyz, dtype=torch.float64)
    return T


def _parse(text: str) -> URDF:
    if not isinstance(text, str):
        raise TypeError(f"urdf text must be a str; got {type(text).__name__}")
    try:
        robot = URDF.from_xml_string(text)
    except Exception as err:  # lxml and the parser raise many types
        raise ValueError(f"malformed URDF: {type(err).__name__}: {err}") from err
    links = {link.name for link in robot.links}
    if not links:
        raise ValueError("malformed URDF: it declares no <link>")
    for joint in robot.joints:
        for role in ("parent", "child"):
            if getattr(joint, role) not in links:
                raise ValueError(
                    f"malformed URDF: joint {joint.name!r} names an undeclared {role} link {getattr(joint, role)!r}"
                )
        if joint.type not in (*_MOVABLE, "fixed"):
            raise ValueError(
                f"joint {joint.name!r} has unsupported type {joint.type!r}; supported: revolute, "
                "continuous, prismatic, fixed"
            )
    return robot


def _path(robot: URDF, end_link: str | None, root_link: str | None) -> list:
    """The joints from ``root_link`` down to ``end_link`` (defaults: the URDF root, its unique leaf link)."""
    names = [link.name for link in robot.links]
    parent_joint = {joint.child: joint for joint in robot.joints}
    if root_link is None:
        roots = [name for name in names if name not in parent_joint]
        if len(roots) != 1:
            raise ValueError(f"malformed URDF: it needs exactly one root link; found {roots}")
        root_link = roots[0]
    if end_link is None:
        leaves = [name for name in names if name not in {joint.parent for joint in robot.joints}]
        if len(leaves) != 1:
            raise ValueError(f"the URDF has several leaf links {leaves}; pass end_link=<one of them>")
        end_link = leaves[0]
    for arg, name in (("end_link", end_link), ("root_link", root_link)):
        if name not in names:
            raise ValueError(f"unknown {arg} {name!r}; valid links: {names}")
    path, link = [], end_link
    while link != root_link:
        if link not in parent_joint:
            raise ValueError(f"end_link {end_link!r} is not below root_link {root_link!r}")
        path.append(parent_joint[link])
        link = parent_joint[link].parent
        if len(path) > len(robot.joints):
            raise ValueError("malformed URDF: its joints form a cycle")
    return path[::-1]


def chain_from_urdf(text: str, end_link: str | None = None, root_link: str | None = None) -> KinematicChain:
    """The ``KinematicChain`` from ``root_link`` (default: the URDF root) to ``end_link`` (default: the only leaf).

    Fixed joints are folded into the next movable joint's origin (or into the link transforms after the last one).
    Joint limits: the URDF's, +-inf for continuous joints. Raises ``ValueError`` on malformed URDF text or unknown
    links.
    """
    return _chain(_parse(text), end_link, root_link)


def _chain(robot: URDF, end_link: str | None, root_link: str | None) -> KinematicChain:
    joints = _path(robot, end_link, root_link)
    if not any(joint.type in _MOVABLE for joint in joints):
        raise ValueError("the chain from root_link to end_link has no movable joint")
    fixed, frame = torch.eye(4, dtype=torch.float64), 0
    links = {joints[0].parent: (0, fixed)}
    origins, axes, revolute, lower, upper, names = [], [], [], [], [], []
    for joint in joints:
        T = fixed @ _origin(joint.origin)
        if joint.type == "fixed":
            fixed = T
        else:
            axis = torch.tensor((0.0, 0.0, 1.0) if joint.axis is None else joint.axis, dtype=torch.float64)
            if not bool(axis.norm() > 0):
                raise ValueError(f"joint {joint.name!r} has a zero axis")
            limit = joint.limit if joint.type != "continuous" else None
            lo, hi = (None, None) if limit is None else (limit.lower, limit.upper)
            origins.append(T)
            axes.append(axis / axis.norm())
            revolute.append(_MOVABLE[joint.type])
            lower.append(-math.inf if lo is None else float(lo))
            upper.append(math.inf if hi is None else float(hi))
            names.append(joint.name)
            fixed, frame = torch.eye(4, dtype=torch.float64), frame + 1
        links[joint.child] = (frame, fixed)
    return KinematicChain(torch.stack(origins), torch.stack(axes), revolute, lower, upper, names, links)


def load_urdf(
    path,
    end_link: str | None = None,
    root_link: str | None = None,
    spheres=None,
    ready=None,
    name: str | None = None,
) -> Robot:
    """A ``Robot`` from a URDF file (``path``: str, PathLike or an ``importlib.resources`` file).

    ``spheres``: optional collision-sphere YAML file (see ``torchfabrics.robots.load_spheres``); ``ready``: the
    default configuration (n,) (default: the middle of the limits, 0 where they are infinite).
    """
    if isinstance(path, str | os.PathLike):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"path: no URDF file at {str(path)!r}")
    text = path.read_text()
    urdf = _parse(text)
    chain = _chain(urdf, end_link, root_link)
    end_link = chain.link_names[-1]
    serial = pk.build_serial_chain_from_urdf(text, end_link, chain.link_names[0])
    collision = None if spheres is None else load_spheres(spheres, chain)
    return Robot(chain, end_link, ready=ready, spheres=collision, name=name or urdf.name, pk_chain=serial)
