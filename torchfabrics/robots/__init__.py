"""Robot models: point mass (the identity map), planar n-link arms, URDF chains and their collision spheres."""

from .catalog import SHIPPED, UR5_LIKE_READY, load_robot, load_ur5_like
from .chain import KinematicChain, LinkPoints
from .collision import fit_collision_spheres, spheres_text
from .panda import PANDA_READY, load_panda
from .planar import PlanarArm, PlanarPoints
from .robot import CollisionSpheres, Robot, load_spheres
from .urdf import chain_from_urdf, load_urdf

__all__ = [
    "PANDA_READY",
    "SHIPPED",
    "UR5_LIKE_READY",
    "CollisionSpheres",
    "KinematicChain",
    "LinkPoints",
    "PlanarArm",
    "PlanarPoints",
    "Robot",
    "chain_from_urdf",
    "fit_collision_spheres",
    "load_panda",
    "load_robot",
    "load_spheres",
    "load_ur5_like",
    "load_urdf",
    "spheres_text",
]
