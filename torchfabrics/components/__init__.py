"""Ready-made fabric terms from the paper (Sec. 9-10), each with the paper's constants as defaults."""

from .attractor import (
    AttractorGeometry,
    AttractorPotential,
    GoalOffset,
    RBFWeight,
    SwitchWeight,
    attractor,
)
from .barrier import BarrierEnergy, BarrierLeaf, BarrierPotential
from .inertia import BaseInertia
from .limits import JointLimits, LimitMargins
from .obstacles import SphereDistance, SphereObstacles, Spheres

__all__ = [
    "AttractorGeometry",
    "AttractorPotential",
    "BarrierEnergy",
    "BarrierLeaf",
    "BarrierPotential",
    "BaseInertia",
    "GoalOffset",
    "JointLimits",
    "LimitMargins",
    "RBFWeight",
    "SphereDistance",
    "SphereObstacles",
    "Spheres",
    "SwitchWeight",
    "attractor",
]
