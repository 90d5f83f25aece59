"""URDF serial chains as ``KinematicChain``s and ``Robot``s.

The URDF is read by ``urdf_xml`` (as found in the wild: encoding declarations, ``transmission``/``gazebo``/
``ros2_control`` elements, ``package://`` meshes). Joint origins and axes are kept in float64; a pytorch-kinematics
``SerialChain`` of the same joints is kept on the robot. The chain's joints must be revolute, continuous,
prismatic or fixed and not mimic another joint; joints off the chain may be anything (their links' geometry is
placed by ``link_geometry``).
"""

from __future__ import annotations

import math
import sys
from contextlib import contextmanager

import pytorch_kinematics as pk
import torch

from .chain import KinematicChain
from .link_geometry import link_geometry
from .robot import CollisionSpheres, Robot, load_spheres
from .urdf_xml import Description, Joint, kinematic_xml, parse_urdf, read_urdf

_MOVABLE = {"revolute": True, "continuous": True, "prismatic": False}  # movable joint type -> is revolute


def chain_path(urdf: Description, end_link: str | None, root_link: str | None) -> list[Joint]:
    """The joints from ``root_link`` down to ``end_link`` (defaults: the URDF root, its unique leaf link)."""
    names, parent_joint = list(urdf.links), {joint.child: joint for joint in urdf.joints.values()}
    if root_link is None:
        roots = [name for name in names if name not in parent_joint]
        if len(roots) != 1:
            raise ValueError(f"malformed URDF {urdf.source}: it needs exactly one root link; found {roots}")
        root_link = roots[0]
    if end_link is None:
        leaves = [name for name in names if name not in {joint.parent for joint in urdf.joints.values()}]
        if len(leaves) != 1:
            raise ValueError(f"{urdf.source}: the URDF has several leaf links {leaves}; pass end_link=<one of them>")
        end_link = leaves[0]
    for arg, name in (("end_link", end_link), ("root_link", root_link)):
        if name not in names:
            raise ValueError(f"unknown {arg} {name!r} in {urdf.source}; valid links: {names}")
    path, link = [], end_link
    while link != root_link:
        if link not in parent_joint or len(path) > len(urdf.joints):
            raise ValueError(f"end_link {end_link!r} is not below root_link {root_link!r} in {urdf.source}")
        path.append(parent_joint[link])
        link = parent_joint[link].parent
    for joint in path:
        if joint.type not in (*_MOVABLE, "fixed"):
            raise ValueError(
                f"{joint.where}: unsupported type {joint.type!r} between root_link and end_link; supported: "
                "revolute, continuous, prismatic, fixed"
            )
        if joint.mimic is not None and joint.type != "fixed":
            raise ValueError(
                f"{joint.where}: it mimics joint {joint.mimic[0]!r}; mimic joints between root_link and end_link are "
                "not supported (choose an end_link before it)"
            )
        if joint.type in ("revolute", "prismatic") and math.isinf(joint.lower):
            raise ValueError(
                f"malformed URDF {joint.where}: a {joint.type} joint needs a <limit> (the URDF spec; an "
                "unlimited revolute joint is type continuous)"
            )
        if joint.type in ("revolute", "prismatic") and not joint.lower < joint.upper:
            raise ValueError(
                f"{joint.where} <limit>: lower {joint.lower} == upper: the joint cannot move (make it type fixed)"
            )
    if len(path) > MAX_CHAIN:
        raise ValueError(
            f"{urdf.source}: the chain from {root_link!r} to {end_link!r} has {len(path)} joints; at most "
            f"{MAX_CHAIN} are supported"
        )
    if not any(joint.type in _MOVABLE for joint in path):
        raise ValueError(f"{urdf.source}: the chain from {root_link!r} to {end_link!r} has no movable joint")
    return path[::-1]


def chain_of(joints: list[Joint]) -> KinematicChain:
    """The ``KinematicChain`` of a joint path (``chain_path``). Fixed joints are folded into the next movable
    joint's origin (or into the link transforms after the last one). Limits: +-inf for continuous joints."""
    fixed, frame = torch.eye(4, dtype=torch.float64), 0
    links = {joints[0].parent: (0, fixed)}
    origins, axes, revolute, lower, upper, names = [], [], [], [], [], []
    for joint in joints:
        T = fixed @ torch.from_numpy(joint.origin)
        if joint.type == "fixed":
            fixed = T
        else:
            axis = torch.tensor(joint.axis, dtype=torch.float64)
            if not bool(axis.norm() > 0):
                raise ValueError(f"{joint.where}: zero axis")
            origins.append(T)
            axes.append(axis / axis.norm())
            revolute.append(_MOVABLE[joint.type])
            lower.append(joint.lower)
            upper.append(joint.upper)
            names.append(joint.name)
            fixed, frame = torch.eye(4, dtype=torch.float64), frame + 1
        links[joint.child] = (frame, fixed)
    return KinematicChain(torch.stack(origins), torch.stack(axes), revolute, lower, upper, names, links)


def chain_from_urdf(text: str, end_link: str | None = None, root_link: str | None = None) -> KinematicChain:
    """The ``KinematicChain`` from ``root_link`` (default: the URDF root) to ``end_link`` (default: the only leaf)
    of URDF ``text``. Raises ``ValueError`` on malformed URDF text or unknown links."""
    if not isinstance(text, str):
        raise TypeError(f"urdf text must be a str; got {type(text).__name__}")
    return chain_of(chain_path(parse_urdf(text), end_link, root_link))


MAX_CHAIN = 1000  # joints on a loaded chain: deeper ones are refused (pytorch-kinematics recurses per frame)


@contextmanager
def _recursion_for(joints: int):
    """Python's recursion limit raised for the duration, enough for a chain of ``joints`` joints."""
    before = sys.getrecursionlimit()
    sys.setrecursionlimit(max(before, 40 * joints + 1000))
    try:
        yield
    finally:
        sys.setrecursionlimit(before)


def load_urdf(
    path,
    end_link: str | None = None,
    root_link: str | None = None,
    spheres=None,
    ready=None,
    name: str | None = None,
    package_dirs=None,
    hold=None,
    leave_out=(),
) -> Robot:
    """A ``Robot`` from a URDF file (``path``: str, PathLike or an ``importlib.resources`` file), with its links'
    collision (else visual) geometry in ``robot.geometry`` (see ``link_geometry``; ``hold``: joints off the chain
    held at a value instead of swept over their range, e.g. ``{"head_pan_joint": 0.0}``; ``leave_out``: links whose
    geometry is left out, with what hangs off the chain below them).

    ``spheres``: a collision-sphere YAML file (see ``load_spheres``) or ``CollisionSpheres`` (e.g. from
    ``fit_collision_spheres``); ``ready``: the default configuration (n,) (default: the middle of the limits, 0
    where they are infinite); ``package_dirs``: package name -> folder, for ``package://`` mesh file names.
    """
    urdf = read_urdf(path, package_dirs)
    joints = chain_path(urdf, end_link, root_link)
    chain = chain_of(joints)
    end_link = chain.link_names[-1]
    with _recursion_for(len(joints)):  # pytorch-kinematics deep-copies the chain's frames recursively
        serial = pk.build_serial_chain_from_urdf(kinematic_xml(urdf.name, joints), end_link, chain.link_names[0])
    if spheres is not None and not isinstance(spheres, CollisionSpheres):
        spheres = load_spheres(spheres, chain)
    geometry = link_geometry(urdf, chain, joints, hold, leave_out)
    return Robot(chain, end_link, ready, spheres, name or urdf.name, pk_chain=serial, geometry=geometry)
