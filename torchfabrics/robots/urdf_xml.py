"""URDF files as found in the wild, read into plain records: links with their collision and visual geometry, joints
with origins, axes, limits and mimic tags.

Read with the standard library's XML parser from bytes, so any encoding declaration is honoured. Elements that do
not describe kinematics or geometry (``transmission``, ``gazebo``, ``ros2_control``, ``material``, ``inertial``,
``dynamics``, ...) are ignored. Mesh file names (``package://pkg/...``, ``file://...``, absolute, or relative to the
URDF's folder) are resolved when the file is read; a mesh that is not found, or any malformed geometry, is recorded
on its ``Geometry`` and raised only when that geometry is used. Every error names the file and the element.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
SHAPES = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",), "capsule": ("radius", "length")}
XACRO = tuple(f"{{http://{host}/xacro}}" for host in ("www.ros.org/wiki", "ros.org/wiki", "wiki.ros.org"))


@dataclass(frozen=True)
class Geometry:
    """One ``<collision>`` or ``<visual>`` shape: ``kind`` (box, cylinder, sphere, capsule or mesh), ``size``
    (box: x, y, z; cylinder and capsule: radius, length along z; sphere: radius; mesh: the x, y, z scale),
    ``origin`` (4, 4) float64 in its link's frame, the resolved ``mesh`` file, ``where`` it was declared (for
    errors) and the ``problem`` that makes it unusable (None when it is usable)."""

    kind: str
    size: tuple[float, ...]
    origin: np.ndarray
    where: str
    mesh: Path | None = None
    problem: str | None = None


@dataclass(frozen=True)
class Link:
    name: str
    collisions: tuple[Geometry, ...]
    visuals: tuple[Geometry, ...]

    @property
    def geometry(self) -> tuple[Geometry, ...]:
        """The collision geometry, else the visual geometry."""
        return self.collisions or self.visuals


@dataclass(frozen=True)
class Joint:
    """A joint: ``xyz``/``rpy`` of its origin, unit ``axis`` (3,) (URDF default: x), limits (+-inf where the URDF
    has no ``<limit>``, which a loaded chain refuses for revolute and prismatic joints, or the joint is continuous)
    and ``mimic``: (joint name, multiplier, offset) or None."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    mimic: tuple[str, float, float] | None
    where: str

    @property
    def origin(self) -> np.ndarray:
        return origin_matrix(self.xyz, self.rpy)


@dataclass(frozen=True)
class Description:
    """A parsed URDF: its ``name``, ``links`` and ``joints`` by name (in file order) and the ``source`` file."""

    name: str
    links: dict[str, Link]
    joints: dict[str, Joint]
    source: str


def origin_matrix(xyz, rpy) -> np.ndarray:
    """(4, 4) float64 transform of a URDF ``<origin xyz rpy>`` (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    (cr, cp, cy), (sr, sp, sy) = ([f(v) for v in rpy] for f in (math.cos, math.sin))
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = xyz
    return T


def read_urdf(path, package_dirs: Mapping[str, os.PathLike | str] | None = None) -> Description:
    """The URDF file ``path`` (str, PathLike or an ``importlib.resources`` file); ``package_dirs``: package name
    -> its folder, for ``package://`` mesh names (default: a folder of that name above the URDF, or beside one)."""
    if isinstance(path, str | os.PathLike):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"path: no URDF file at {str(path)!r}")
    folder = path.parent if isinstance(path, Path) else None
    return parse_urdf(path.read_bytes(), str(path), folder, package_dirs)


def parse_urdf(
    text: str | bytes,
    source: str = "<string>",
    folder: Path | None = None,
    package_dirs: Mapping[str, os.PathLike | str] | None = None,
) -> Description:
    """URDF ``text`` (a str's byte-order mark and encoding declaration are dropped: it is already decoded);
    ``source`` names it in errors; relative mesh names resolve against ``folder``."""
    if isinstance(text, str):
        text = text.lstrip("\ufeff \t\r\n")  # a byte-order mark, then the declaration, if any
        text = text.split("?>", 1)[1] if text.startswith("<?xml") else text
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ValueError(f"malformed URDF {source}: {err}") from err
    if root.tag != "robot":
        raise ValueError(f"malformed URDF {source}: the root element is <{root.tag}>, not <robot>")
    for element in root.iter():
        if isinstance(element.tag, str) and element.tag.startswith(XACRO):
            name = element.tag.split("}")[1]
            raise ValueError(f"{source}: <xacro:{name}>: this is a xacro file; expand it first (`xacro {source}`)")
    dirs = {name: _package_dir(name, value) for name, value in (package_dirs or {}).items()}
    links = {}
    for k, element in enumerate(root.findall("link")):
        link = _link(element, source, k, folder, dirs)
        if link.name in links:
            raise ValueError(f"malformed URDF {source}: two <link name={link.name!r}>")
        links[link.name] = link
    if not links:
        raise ValueError(f"malformed URDF {source}: it declares no <link>")
    joints, children = {}, set()
    for k, element in enumerate(root.findall("joint")):
        joint = _joint(element, source, k)
        for role in ("parent", "child"):
            if getattr(joint, role) not in links:
                raise ValueError(f"malformed URDF {joint.where}: undeclared {role} link {getattr(joint, role)!r}")
        if joint.name in joints or joint.child in children:
            raise ValueError(f"malformed URDF {joint.where}: a second joint of that name or to that child link")
        joints[joint.name] = joint
        children.add(joint.child)
    return Description(root.get("name", "robot"), links, joints, source)


def _package_dir(name: str, value) -> Path:
    folder = Path(value)
    if not folder.is_dir():
        raise FileNotFoundError(f"package_dirs[{name!r}]: no folder at {str(folder)!r}")
    return folder


def _named(element: ET.Element, where: str) -> str:
    name = element.get("name")
    if not name:
        raise ValueError(f"malformed URDF {where}: no name attribute")
    return name


def _numbers(element: ET.Element | None, attribute: str, count: int, where: str, default=None) -> tuple:
    text = None if element is None else element.get(attribute)
    if text is None:
        if default is None:
            raise ValueError(f"malformed URDF {where}: no {attribute} attribute")
        return default
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"malformed URDF {where}: {attribute}={text!r} is not {count} finite number(s)")
    return values


def _pose(element: ET.Element, where: str) -> tuple[tuple, tuple]:
    origin = element.find("origin")
    where = f"{where} <origin>"
    return _numbers(origin, "xyz", 3, where, (0.0, 0.0, 0.0)), _numbers(origin, "rpy", 3, where, (0.0, 0.0, 0.0))


def _link(element: ET.Element, source: str, k: int, folder: Path | None, dirs: dict[str, Path]) -> Link:
    name = _named(element, f"{source}: <link> #{k + 1}")
    where = f"{source}: <link name={name!r}>"
    shapes = {
        role: tuple(
            _geometry(e, f"{where} <{role}> #{i + 1}", folder, dirs) for i, e in enumerate(element.findall(role))
        )
        for role in ("collision", "visual")
    }
    return Link(name, shapes["collision"], shapes["visual"])


def _geometry(element: ET.Element, where: str, folder: Path | None, dirs: dict[str, Path]) -> Geometry:
    """The shape of a <collision>/<visual>; what is wrong with it is kept in ``problem``, raised on use."""
    try:
        origin = origin_matrix(*_pose(element, where))
    except ValueError as err:
        return Geometry("unknown", (), np.eye(4), where, problem=str(err))
    geometry = element.find("geometry")
    shapes = [] if geometry is None else list(geometry)
    if len(shapes) != 1:
        return Geometry("unknown", (), origin, where, problem=f"{where} <geometry> needs exactly one shape element")
    shape = shapes[0]
    where = f"{where} <{shape.tag}>"
    try:
        if shape.tag == "mesh":
            scale = _numbers(shape, "scale", 3, where, (1.0, 1.0, 1.0))
            mesh, problem = resolve_mesh(shape.get("filename") or "", folder, dirs)
            return Geometry("mesh", scale, origin, where, mesh, problem and f"{where}: {problem}")
        if shape.tag not in SHAPES:
            raise ValueError(f"{where}: unsupported shape; supported: {', '.join([*SHAPES, 'mesh'])}")
        size = sum((_numbers(shape, a, 3 if a == "size" else 1, where) for a in SHAPES[shape.tag]), ())
        if not all(v > 0 for v in size):
            raise ValueError(f"{where}: sizes must be > 0; got {size}")
        return Geometry(shape.tag, size, origin, where)
    except ValueError as err:
        return Geometry(shape.tag, (), origin, where, problem=str(err))


def resolve_mesh(name: str, folder: Path | None, dirs: Mapping[str, Path]) -> tuple[Path | None, str | None]:
    """The file of a mesh ``filename`` and None, or None and why it is not found."""
    if not name:
        return None, "no filename attribute"
    if name.startswith("package://"):
        package, _, rest = name[len("package://") :].partition("/")
        roots = [dirs[package]] if package in dirs else _package_guesses(package, folder)
        found = [root / rest for root in roots if (root / rest).is_file()]
        if found:
            return found[0], None
        if package in dirs:
            return None, f"mesh {name!r}: no file {rest!r} in package_dirs[{package!r}] ({str(dirs[package])!r})"
        return None, (f"mesh {name!r}: no folder named {package!r} above or beside the URDF holds {rest!r}; pass "
                      f"package_dirs={{{package!r}: <its folder>}}")  # fmt: skip
    path = Path(name[len("file://") :] if name.startswith("file://") else name)
    if not path.is_absolute() and folder is not None:
        path = folder / path
    return (path, None) if path.is_file() else (None, f"mesh {name!r}: no file at {str(path)!r}")


def _package_guesses(package: str, folder: Path | None) -> list[Path]:
    """Folders named ``package`` among the URDF folder's ancestors and their children (a ROS workspace)."""
    if folder is None:
        return []
    above = [folder.resolve(), *folder.resolve().parents]
    return [p for p in above if p.name == package] + [p / package for p in above if (p / package).is_dir()]


def _joint(element: ET.Element, source: str, k: int) -> Joint:
    name = _named(element, f"{source}: <joint> #{k + 1}")
    where = f"{source}: <joint name={name!r}>"
    kind = element.get("type")
    if kind not in JOINT_TYPES:
        raise ValueError(f"malformed URDF {where}: type {kind!r} is not one of {', '.join(JOINT_TYPES)}")
    ends = {}
    for role in ("parent", "child"):
        tag = element.find(role)
        if tag is None or not tag.get("link"):
            raise ValueError(f"malformed URDF {where}: no <{role} link=...>")
        ends[role] = tag.get("link")
    xyz, rpy = _pose(element, where)
    axis = _numbers(element.find("axis"), "xyz", 3, f"{where} <axis>", (1.0, 0.0, 0.0))
    limit, lower, upper = element.find("limit"), -math.inf, math.inf
    if limit is not None and kind in ("revolute", "prismatic"):  # URDF: lower and upper default to 0
        (lower,) = _numbers(limit, "lower", 1, f"{where} <limit>", (0.0,))
        (upper,) = _numbers(limit, "upper", 1, f"{where} <limit>", (0.0,))
        if lower > upper:
            raise ValueError(f"malformed URDF {where} <limit>: lower {lower} > upper {upper}")
    mimic = element.find("mimic")
    if mimic is not None:
        (multiplier,) = _numbers(mimic, "multiplier", 1, f"{where} <mimic>", (1.0,))
        (offset,) = _numbers(mimic, "offset", 1, f"{where} <mimic>", (0.0,))
        if not mimic.get("joint"):
            raise ValueError(f"malformed URDF {where} <mimic>: no joint attribute")
        mimic = (mimic.get("joint"), multiplier, offset)
    return Joint(name, kind, ends["parent"], ends["child"], xyz, rpy, axis, lower, upper, mimic, where)


def kinematic_xml(name: str, joints: list[Joint]) -> bytes:
    """A clean URDF of only ``joints`` and their links (for pytorch-kinematics): no geometry, explicit axes."""
    robot = ET.Element("robot", name=name)
    for link in dict.fromkeys([joints[0].parent, *(j.child for j in joints)]):
        ET.SubElement(robot, "link", name=link)
    for joint in joints:
        element = ET.SubElement(robot, "joint", name=joint.name, type=joint.type)
        ET.SubElement(element, "parent", link=joint.parent)
        ET.SubElement(element, "child", link=joint.child)
        ET.SubElement(element, "origin", xyz=" ".join(map(repr, joint.xyz)), rpy=" ".join(map(repr, joint.rpy)))
        ET.SubElement(element, "axis", xyz=" ".join(map(repr, joint.axis)))
        if math.isfinite(joint.lower) and math.isfinite(joint.upper):
            ET.SubElement(element, "limit", lower=repr(joint.lower), upper=repr(joint.upper), effort="0", velocity="0")
    return ET.tostring(robot)
