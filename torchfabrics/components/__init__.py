"""Ready-made fabric terms from the paper (Sec. 9-10), each with the paper's constants as defaults."""

from .attractor import (
    AttractorGeometry,
    AttractorPotential,
    AxesOffset,
    Goal,
    GoalOffset,
    RBFWeight,
    SwitchWeight,
    attractor,
)
from .barrier import BarrierEnergy, BarrierLeaf, BarrierPotential, DistanceMap, RestPotential, activation_switch
from .floor import FloorAvoidance, FloorLifting, FloorWeight, LiftGeometry, PlaneDistance
from .goal_shaping import GoalShaping, HorizontalGate
from .inertia import BaseInertia
from .limits import JointLimits, LimitMargins
from .obstacle_geometries import ChompGeometry, CircleBarrier, FinslerRepulsionGeometry, RepulsionGeometry
from .obstacles import ObstacleAvoidance, ObstacleDistance, SphereDistance, SphereObstacles
from .polar import Polar
from .redundancy import QuadraticPotential, RedundancyResolution
from .segments import SegmentDistance, SegmentObstacles, closest_on_segments, segment_gaps
from .self_collision import SelfCollision, SelfCollisionDistance
from .shapes import Boxes, Capsules, Obstacles, Planes, Points, Spheres, as_obstacle_sets, sphere_gap
from .vortex import VortexGeometry, VortexSwitch, VortexWeight, Vortices

__all__ = [
    "AttractorGeometry",
    "AttractorPotential",
    "AxesOffset",
    "BarrierEnergy",
    "BarrierLeaf",
    "BarrierPotential",
    "BaseInertia",
    "Boxes",
    "Capsules",
    "ChompGeometry",
    "CircleBarrier",
    "DistanceMap",
    "FinslerRepulsionGeometry",
    "FloorAvoidance",
    "FloorLifting",
    "FloorWeight",
    "Goal",
    "GoalOffset",
    "GoalShaping",
    "HorizontalGate",
    "JointLimits",
    "LiftGeometry",
    "LimitMargins",
    "ObstacleAvoidance",
    "ObstacleDistance",
    "Obstacles",
    "PlaneDistance",
    "Planes",
    "Points",
    "Polar",
    "QuadraticPotential",
    "RBFWeight",
    "RedundancyResolution",
    "RepulsionGeometry",
    "RestPotential",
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
    "activation_switch",
    "as_obstacle_sets",
    "attractor",
    "closest_on_segments",
    "segment_gaps",
    "sphere_gap",
]
