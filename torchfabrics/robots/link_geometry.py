"""The geometry that moves with each frame of a chain, gathered from every link of a URDF.

A link on the chain carries its own collision (else visual) shapes. A link off the chain hangs from a chain link
through joints that are not on the chain: fixed joints place it once; movable ones (a gripper's fingers) place it
at poses across the joint's limits (every ``STEP_RAD`` or ``STEP_M``, at most ``MOST_VALUES`` per joint; a
continuous joint over a full turn), a mimic joint following the joint it mimics, so that the gathered shapes
hold the link at poses at most a step apart across its range, unless ``hold`` holds the joint at one value (a head,
wheels); ``leave_out`` leaves links out. Links above the chain's root are left out. What
cannot be placed (a link behind a floating or planar joint, more than ``MOST_POSES`` poses) and carries geometry
is recorded as a ``Geometry`` with a ``problem``, raised only when the geometry is used.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from collections.abc import Mapping, Sequence

import numpy as np

from .chain import KinematicChain
from .urdf_xml import Description, Geometry, Joint

STEP_RAD, STEP_M, MOST_VALUES, MOST_POSES = 0.1, 0.01, 16, 256


def joint_motion(joint: Joint, value: float) -> np.ndarray:
    """(4, 4) float64 transform of a revolute / continuous / prismatic joint at ``value`` (rad or m)."""
    axis = np.asarray(joint.axis, dtype=np.float64) / np.linalg.norm(joint.axis)
    T = np.eye(4)
    if joint.type == "prismatic":
        T[:3, 3] = value * axis
        return T
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    T[:3, :3] += math.sin(value) * K + (1 - math.cos(value)) * K @ K
    return T


def _values(urdf: Description, joint: Joint, assigned: dict, hold: dict) -> list[tuple[float, dict]] | str:
    """The joint values to place a link at, each with the updated source-joint values; or why there are none.
    ``hold``: joint name -> the one value it is held at."""
    source, multiplier, offset = joint.mimic or (joint.name, 1.0, 0.0)
    if source in assigned:
        return [(multiplier * assigned[source] + offset, assigned)]
    if source in hold:
        return [(multiplier * hold[source] + offset, {**assigned, source: hold[source]})]
    driver = urdf.joints.get(source, joint)
    lower, upper = driver.lower, driver.upper
    if not math.isfinite(lower + upper):
        if driver.type == "prismatic":
            return f"{driver.where}: a prismatic joint without limits moves links off the chain without bound"
        lower, upper = -math.pi, math.pi
    step = STEP_M if driver.type == "prismatic" else STEP_RAD
    count = 1 if upper == lower else min(MOST_VALUES, max(2, math.ceil((upper - lower) / step) + 1))
    return [(multiplier * v + offset, {**assigned, source: v}) for v in np.linspace(lower, upper, count)]


def link_geometry(
    urdf: Description,
    chain: KinematicChain,
    joints: list[Joint],
    hold: Mapping[str, float] | None = None,
    leave_out: Sequence[str] = (),
) -> dict[str, tuple[Geometry, ...]]:
    """Chain link name (one per joint frame that carries geometry: its first link with shapes of its own) -> the
    geometry moving with that frame, origins (4, 4) in that link's frame. ``joints``: the chain's joints
    (``urdf.chain_path``); ``hold``: off-chain joint name -> the value it is held at (not swept: a head, wheels);
    ``leave_out``: links whose geometry is left out, with everything hanging off the chain below them."""
    hold, leave_out = _check_hold(urdf, joints, hold), set(leave_out)
    if unknown := sorted(leave_out - set(urdf.links)):
        raise ValueError(f"leave_out names links the URDF does not have: {unknown}")
    first = {}  # frame -> its first chain link with geometry of its own, else its first chain link
    for name in sorted(chain.link_names, key=lambda name: not urdf.links[name].geometry):
        first.setdefault(chain.locate(name)[0], name)
    to_first = {frame: np.linalg.inv(chain.locate(name)[1].numpy()) for frame, name in first.items()}
    children = defaultdict(list)
    for joint in urdf.joints.values():
        children[joint.parent].append(joint)
    on_chain = {joint.name for joint in joints}
    out = defaultdict(list)
    stack = [(joints[0].parent, 0, [(chain.locate(joints[0].parent)[1].numpy(), {})])]
    while stack:
        link, frame, poses = stack.pop()  # poses: (frame -> link (4, 4), source-joint values)
        for geometry in () if link in leave_out else urdf.links[link].geometry:
            for T, _ in poses:
                out[frame].append(dataclasses.replace(geometry, origin=to_first[frame] @ T @ geometry.origin))
        for joint in children[link]:
            if joint.name in on_chain:
                child_frame, T = chain.locate(joint.child)
                stack.append((joint.child, child_frame, [(T.numpy(), {})]))
                continue
            if joint.child in leave_out or link in leave_out:  # off the chain below a left-out link: left out
                continue
            placed = _placed(urdf, joint, poses, hold)
            if isinstance(placed, str):
                if _carries_geometry(urdf, children, joint.child):
                    out[frame].append(Geometry("unknown", (), np.eye(4), joint.where, problem=placed))
            else:
                stack.append((joint.child, frame, placed))
    return {first[frame]: tuple(out[frame]) for frame in sorted(out)}


def _carries_geometry(urdf: Description, children: dict, link: str) -> bool:
    return bool(urdf.links[link].geometry) or any(_carries_geometry(urdf, children, j.child) for j in children[link])


def _check_hold(urdf: Description, joints: list[Joint], hold: Mapping[str, float] | None) -> dict[str, float]:
    """``hold`` checked: movable joints of the URDF off the chain, each with a finite value (within its limits)."""
    out, on_chain = {}, {joint.name for joint in joints}
    for name, value in (hold or {}).items():
        joint = urdf.joints.get(name)
        if joint is None or joint.type not in ("revolute", "continuous", "prismatic"):
            movable = sorted(j.name for j in urdf.joints.values() if j.type in ("revolute", "continuous", "prismatic"))
            raise ValueError(f"hold: {name!r} is not a movable joint of the URDF; its movable joints: {movable}")
        if name in on_chain:
            raise ValueError(f"hold: {name!r} is a joint of the chain; choose root_link / end_link to leave it off")
        if not isinstance(value, int | float) or not math.isfinite(value) or not joint.lower <= value <= joint.upper:
            raise ValueError(f"hold[{name!r}] must be a number within [{joint.lower}, {joint.upper}]; got {value!r}")
        out[name] = float(value)
    return out


def _placed(urdf: Description, joint: Joint, poses: list, hold: dict) -> list | str:
    """The poses of an off-chain joint's child link, from its parent's ``poses``; or why it cannot be placed."""
    if joint.type == "fixed":
        return [(T @ joint.origin, assigned) for T, assigned in poses]
    if joint.type not in ("revolute", "continuous", "prismatic"):
        return f"{joint.where}: the links behind a {joint.type} joint cannot be placed on the chain"
    placed = []
    for T, assigned in poses:
        values = _values(urdf, joint, assigned, hold)
        if isinstance(values, str):
            return values
        placed += [(T @ joint.origin @ joint_motion(joint, v), a) for v, a in values]
    if len(placed) > MOST_POSES:
        return (
            f"{joint.where}: its child link would be placed at {len(placed)} poses (> {MOST_POSES}) to sweep the "
            f"joints above it; hold them at a value (load_urdf(..., hold={{{joint.name!r}: 0.0, ...}})) or leave "
            f"the link out (leave_out=[{joint.child!r}])"
        )
    return placed
