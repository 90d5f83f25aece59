"""Robot models: point mass (the identity map), planar n-link arms, URDF chains."""

from .planar import PlanarArm, PlanarPoints

__all__ = ["PlanarArm", "PlanarPoints"]
