"""Robot models: point mass (the identity map), planar n-link arms, URDF chains and their collision spheres."""

from .chain import KinematicChain, LinkPoints
from .collision import fit_collision_spheres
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
    "fit_collision_spheres",
    "load_panda",
    "load_spheres",
    "load_urdf",
]
