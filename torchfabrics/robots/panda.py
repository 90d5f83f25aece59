"""The Franka Emika Panda: the shipped kinematics-only URDF and collision spheres, loaded as a ``Robot``."""

from __future__ import annotations

import math
from importlib.resources import files

from .robot import Robot
from .urdf import load_urdf

PANDA_READY = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)  # rad, the "ready" pose


def load_panda() -> Robot:
    """The 7-dof Panda (``assets/panda.urdf``, from the manufacturer's DH parameters and limits) with its
    32 collision spheres and 180 self-collision sphere pairs (``assets/panda_spheres.yaml``: fitted by
    ``torchfabrics.robots.panda_assets`` to ``assets/panda_surface.npz``, samples of the real links' collision
    meshes, every one of which they contain).

    End link ``panda_hand_tcp`` (0.1034 m past the hand, between the fingertips); ``ready`` = ``PANDA_READY``,
    where the TCP sits at (0.307, 0, 0.487) m.
    """
    assets = files("torchfabrics.robots") / "assets"
    return load_urdf(
        assets / "panda.urdf",
        end_link="panda_hand_tcp",
        spheres=assets / "panda_spheres.yaml",
        ready=PANDA_READY,
        name="panda",
    )
