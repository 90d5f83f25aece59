"""Robot models: point mass (the identity map), planar n-link arms, URDF chains."""

from .chain import KinematicChain, LinkPoints
from .panda import PANDA_READY, load_panda
from .planar import PlanarArm, PlanarPoints
from .robot import CollisionSpheres, Robot, load_spheres
from .urdf import chain_from_urdf, load_urdf

__all__ = [
    "PANDA_READY",
    "CollisionSpheres",
    "KinematicChain",
    "LinkPoints",
    "PlanarArm",
    "PlanarPoints",
    "Robot",
    "chain_from_urdf",
    "load_panda",
    "load_spheres",
    "load_urdf",
]
