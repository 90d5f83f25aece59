"""Robots with collision spheres by name or URDF path: the shipped ones (``SHIPPED``: the Panda and a UR5-like arm)
load their assets; any other URDF gets its spheres from a YAML file or fitted to its geometry, once per process."""

from __future__ import annotations

import functools
import hashlib
import math
from importlib.resources import files
from pathlib import Path

from .collision import fit_collision_spheres
from .panda import load_panda
from .robot import CollisionSpheres, Robot
from .urdf import load_urdf

UR5_LIKE_READY = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)  # rad: elbow up, tool down


def load_ur5_like() -> Robot:
    """A UR5-like 6-dof arm (``assets/ur5_like.urdf``, written from the published UR5 DH parameters, with a
    gripper) and its 24 collision spheres and 11 self-collision link pairs (``assets/ur5_like_spheres.yaml``,
    fitted by ``python -m torchfabrics.robots.urdf_spheres`` to its collision primitives, at ``UR5_LIKE_READY``).

    End link ``tcp`` (0.13 m past the flange, between the fingers); its wrist 3 joint is continuous. At
    ``ready`` = ``UR5_LIKE_READY`` the TCP sits at (-0.487, -0.109, 0.302) m, pointing down; reach 0.716 m.
    """
    assets = files("torchfabrics.robots") / "assets"
    spheres = assets / "ur5_like_spheres.yaml"
    return load_urdf(assets / "ur5_like.urdf", end_link="tcp", spheres=spheres, ready=UR5_LIKE_READY, name="ur5_like")


SHIPPED = {"panda": load_panda, "ur5_like": load_ur5_like}


def load_robot(
    urdf: str | Path,
    end_link=None,
    root_link=None,
    spheres=None,
    ready=None,
    package_dirs=None,
    hold=None,
    leave_out=(),
) -> Robot:
    """A ``Robot`` with collision spheres: ``urdf`` a name in ``SHIPPED`` (with its own end link and spheres;
    ``ready`` may replace its ready pose) or a URDF file, loaded by ``load_urdf`` with ``end_link``, ``root_link``,
    ``ready``, ``package_dirs``, ``hold`` and ``leave_out``. ``spheres``: a spheres YAML file; None:
    ``fit_collision_spheres`` with its defaults (a few seconds), cached per process by the URDF's text and these
    arguments."""
    if str(urdf) in SHIPPED:
        given = {"end_link": end_link, "root_link": root_link, "spheres": spheres, "package_dirs": package_dirs}
        given |= {"hold": hold, "leave_out": leave_out}
        if named := [name for name, value in given.items() if value]:
            raise ValueError(f"{named} are for a URDF file; the shipped robot {str(urdf)!r} brings its own")
        robot = SHIPPED[str(urdf)]()
        if ready is None:
            return robot
        return Robot(robot.chain, robot.end_link, ready, robot.spheres, robot.name, robot.pk_chain, robot.geometry)
    path = Path(urdf)
    if not path.is_file():
        raise FileNotFoundError(f"urdf must be one of {sorted(SHIPPED)} or a URDF file; no file at {str(path)!r}")
    dirs, held, out = dict(package_dirs or {}), dict(hold or {}), tuple(leave_out)
    robot = load_urdf(path, end_link, root_link, spheres, ready, package_dirs=dirs, hold=held, leave_out=out)
    if spheres is not None:
        return robot
    key = (hashlib.sha256(path.read_bytes()).hexdigest(), str(path.resolve()), robot.end_link, root_link)
    shape = (tuple(sorted(dirs.items())), tuple(sorted(held.items())), out)
    return robot.with_spheres(_fitted(*key, tuple(robot.ready.tolist()), *shape))


@functools.lru_cache(maxsize=16)
def _fitted(
    digest: str, path: str, end_link: str, root_link, ready: tuple, dirs: tuple, hold: tuple, leave_out: tuple
) -> CollisionSpheres:
    """The fitted spheres of a URDF file (``digest``: its text's, so an edited file is fitted again)."""
    robot = load_urdf(path, end_link, root_link, ready=ready, package_dirs=dict(dirs), hold=dict(hold),
                      leave_out=leave_out)  # fmt: skip
    return fit_collision_spheres(robot)
