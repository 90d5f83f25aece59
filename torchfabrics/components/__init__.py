"""Ready-made fabric terms from the paper (Sec. 9-10), each with the paper's constants as defaults."""

from .attractor import (
    AttractorGeometry,
    AttractorPotential,
    AxesOffset,
    GoalOffset,
    RBFWeight,
    SwitchWeight,
    attractor,
)
from .barrier import BarrierEnergy, BarrierLeaf, BarrierPotential
from .floor import FloorAvoidance, FloorLifting, FloorWeight, LiftGeometry, PlaneDistance
from .goal_shaping import GoalShaping, HorizontalGate
from .inertia import BaseInertia
from .limits import JointLimits, LimitMargins
from .obstacle_geometries import ChompGeometry, CircleBarrier, FinslerRepulsionGeometry, RepulsionGeometry
from .obstacles import SphereDistance, SphereObstacles, Spheres, sphere_gap
from .polar import Polar
from .redundancy import QuadraticPotential, RedundancyResolution
from .segments import SegmentDistance, SegmentObstacles, closest_on_segments, segment_gaps
from .self_collision import SelfCollision, SelfCollisionDistance
from .vortex import VortexGeometry, VortexSwitch, VortexWeight, Vortices

__all__ = [
    "AttractorGeometry",
    "AttractorPotential",
    "AxesOffset",
    "BarrierEnergy",
    "BarrierLeaf",
    "BarrierPotential",
    "BaseInertia",
    "ChompGeometry",
    "CircleBarrier",
    "FinslerRepulsionGeometry",
    "FloorAvoidance",
    "FloorLifting",
    "FloorWeight",
    "GoalOffset",
    "GoalShaping",
    "HorizontalGate",
    "JointLimits",
    "LiftGeometry",
    "LimitMargins",
    "PlaneDistance",
    "Polar",
    "QuadraticPotential",
    "RBFWeight",
    "RedundancyResolution",
    "RepulsionGeometry",
    "SegmentDistance",
    "SegmentObstacles",
    "SelfCollision",
    "SelfCollisionDistance",
    "SphereDistance",
    "SphereObstacles",
    "Spheres",
    "SwitchWeight",
    "VortexGeometry",
    "VortexSwitch",
    "VortexWeight",
    "Vortices",
    "attractor",
    "closest_on_segments",
    "segment_gaps",
    "sphere_gap",
]
