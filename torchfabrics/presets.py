"""The library's ready-made fabrics, each in one place: its constants in a frozen dataclass and one builder.

    point_mass_fabric()                      # Sec. 10.3: a point in [-4, 4]^2 among circles; inputs goal, obstacles
    planar_arm_fabric(PlanarArm(...))        # PlanarArm-v0's: links vs circles, a floor, posture; goal, obstacles
    panda_fabric(load_panda())               # the Panda reaching fabric: link spheres vs spheres; goal, obstacles

``goal`` is the attractor's target (B, d) and ``obstacles`` a ``components.Spheres`` (centers (B, K, d)). The envs
build their fabrics here from their configs' same-named fields; examples, benchmarks and tests call these too.
"""

from __future__ import annotations

from dataclasses import dataclass

from .checks import check_int, check_numbers, check_positive
from .components import (
    BarrierLeaf,
    BarrierPotential,
    BaseInertia,
    FloorAvoidance,
    GoalOffset,
    JointLimits,
    RedundancyResolution,
    SegmentObstacles,
    SelfCollision,
    SphereObstacles,
    attractor,
)
from .fabric import Damping, Fabric, Forcing, SpeedControl
from .maps import TaskMap
from .robots import PlanarArm, Robot


def _check(config, names: tuple[str, ...], allow_zero: bool = False) -> None:
    """Each named field of ``config`` a finite number > 0 (>= 0 with ``allow_zero``); errors name the field."""
    for name in names:
        check_positive(getattr(config, name), name, allow_zero=allow_zero)


@dataclass(frozen=True)
class PointMassFabric:
    """The Sec. 10.3 point-mass fabric's constants (m, s); defaults: the paper's (Sec. 10.3.1-10.3.4)."""

    limit: float = 4.0  # coordinate limits [-limit, limit]^2
    attractor_gain: float = 5.0  # k of eq. 124
    attractor_far_weight: float = 0.3  # m_lo of eq. 125
    barrier_gain: float = 0.25  # limit/obstacle geometry gain (eq. 132, 140)
    barrier_lam: float = 0.25  # limit/obstacle energy metric (eq. 134)
    damping_minimum: float = 0.01  # eq. 118's B_underbar
    damping_gain: float = 6.5  # eq. 118's damping gain
    damping_rate: float = 0.5  # the damping switch on the goal distance (eq. 126)
    damping_radius: float = 1.5
    speed: float | None = 2.0  # speed control target (m/s); None: no speed control
    rest_barrier: float = 0.0  # a1 of the fixed repulsive potential on limits and obstacles (``rest_barriers``)

    def __post_init__(self) -> None:
        _check(self, ("limit", "attractor_gain", "barrier_gain", "barrier_lam", "damping_minimum", "damping_rate"))
        _check(self, ("attractor_far_weight", "damping_gain", "damping_radius", "rest_barrier"), allow_zero=True)
        if self.speed is not None:
            check_positive(self.speed, "speed")


@dataclass(frozen=True)
class PlanarArmFabric:
    """The PlanarArm-v0 fabric's constants (m, s, rad)."""

    ready: tuple[float, ...] = (1.5708, -1.0, -1.0)  # the posture term's default configuration (one angle per joint)
    posture_weight: float = 0.3  # lam of eq. 163
    points_per_link: int = 3  # floor-barrier points per link (its tip, the next joint, included)
    attractor_gain: float = 10.0  # k of eq. 124 (paper 5): a faster arm
    damping_minimum: float = 1.0
    damping_gain: float = 6.5
    damping_rate: float = 2.0
    damping_radius: float = 1.0
    speed: float = 2.0  # joint-space speed control (rad/s)
    rest_barrier: float = 0.02  # larger than the point mass's: link points near the base feel amplified forces

    def __post_init__(self) -> None:
        check_numbers(self.ready, "ready")
        _check(self, ("posture_weight", "attractor_gain", "damping_minimum", "damping_rate", "speed"))
        _check(self, ("damping_gain", "damping_radius", "rest_barrier"), allow_zero=True)
        check_int(self.points_per_link, "points_per_link", 1)


@dataclass(frozen=True)
class PandaFabric:
    """The Panda reaching fabric's constants (m, s, rad).

    ``barrier_lam`` weighs the sphere and self-collision distances, x in units of the summed radii (~0.13 m): the
    paper's lam = 0.25 (obstacles of radius 1) would be ~1 / 0.13^2 = 60x heavier here in metres.
    """

    base_inertia: float = 0.1
    posture_weight: float = 0.2  # lam of eq. 163, toward the robot's ready pose
    attractor_gain: float = 5.0  # k of eq. 124
    barrier_lam: float = 0.01
    damping_minimum: float = 0.01  # eq. 118's B_underbar
    damping_gain: float = 6.5
    damping_rate: float = 5.0
    damping_radius: float = 0.15
    speed: float = 1.5  # joint-space speed control (rad/s)
    rest_barrier: float = 0.0  # a1 of ``rest_barriers`` on limits, obstacles and self-collision pairs

    def __post_init__(self) -> None:
        positive = ("base_inertia", "posture_weight", "attractor_gain", "barrier_lam", "damping_minimum")
        _check(self, (*positive, "damping_rate", "speed"))
        _check(self, ("damping_gain", "damping_radius", "rest_barrier"), allow_zero=True)


def point_mass_fabric(config: PointMassFabric = PointMassFabric(), gain_input: str | None = None) -> Fabric:
    """Base inertia, barriers on the 4 coordinate limits and on the input circles, an attractor on q - goal,
    damping switched by the goal distance and speed control (n = 2). ``gain_input``: the name of a per-call input
    g (B,) that scales the attractor's potential (``Forcing``)."""
    c = config
    goal = GoalOffset()
    leaf, forcing = attractor(goal, k=c.attractor_gain, m_lo=c.attractor_far_weight)
    if gain_input is not None:
        forcing = Forcing(forcing.map, forcing.potential, gain_input=gain_input)
    barrier = {"gain": c.barrier_gain, "lam": c.barrier_lam}
    limits = JointLimits([-c.limit] * 2, [c.limit] * 2, **barrier)
    obstacles = SphereObstacles(dim=2, **barrier)
    forcing = [forcing, *rest_barriers([limits, obstacles], c.rest_barrier)]
    speed = None if c.speed is None else SpeedControl(speed=c.speed)
    return Fabric([BaseInertia(), limits, obstacles, leaf], forcing, _damping(c, goal), speed)


def planar_arm_fabric(
    arm: PlanarArm,
    config: PlanarArmFabric = PlanarArmFabric(),
    end_effector: TaskMap | None = None,
    joints: TaskMap | None = None,
    floor_points: TaskMap | None = None,
) -> Fabric:
    """Base inertia, joint-limit barriers, barriers between the links (segments between the joints) and the input
    circles, a floor barrier (y = 0) on ``points_per_link`` points per link, the posture term toward ``ready``
    (eq. 161-163), an attractor on the end effector, damping and speed control.

    The maps default to ``arm.end_effector()``, ``arm.joint_points()`` and ``arm.link_points(points_per_link)``;
    pass them to share them with a caller that measures the same points.
    """
    c = config
    if len(c.ready) != arm.n:
        raise ValueError(f"config.ready must hold {arm.n} angles (one per joint of arm); got {len(c.ready)}")
    goal = GoalOffset() @ (arm.end_effector() if end_effector is None else end_effector)
    leaf, forcing = attractor(goal, k=c.attractor_gain)
    # obstacles: the true links (segments between the joints), not points on them (a link passes between points
    # 0.4 m apart through a circle of radius 0.15); the floor: points that include every joint and the tip, a
    # straight link's lowest points, so the floor barrier keeps the whole link above the floor
    limits = JointLimits(arm.lower, arm.upper)
    obstacles = SegmentObstacles(arm.joint_points() if joints is None else joints, dim=2)
    floor = FloorAvoidance(arm.link_points(c.points_per_link) if floor_points is None else floor_points, dim=2)
    leaves = [BaseInertia(), limits, obstacles, floor, RedundancyResolution(c.ready, c.posture_weight), leaf]
    forcing = [forcing, *rest_barriers([limits, obstacles, floor], c.rest_barrier)]
    return Fabric(leaves, forcing, _damping(c, goal), SpeedControl(speed=c.speed))


def panda_fabric(
    robot: Robot,
    config: PandaFabric = PandaFabric(),
    obstacles: bool = True,
    self_collision: bool = True,
    points: TaskMap | None = None,
    end_effector: TaskMap | None = None,
) -> Fabric:
    """Base inertia, the 14 joint-limit margins as one barrier group, the posture term toward ``robot.ready``
    (eq. 161-163), an attractor on the TCP (eq. 123-125), the link spheres against the input spheres as one barrier
    group, a self-collision barrier on the robot's sphere pairs, damping switched by the goal distance and speed
    control. ``obstacles=False`` / ``self_collision=False`` leave that group out (and the ``obstacles`` input).

    The maps default to ``robot.collision_points()`` (shared by both sphere groups) and ``robot.end_effector()``;
    pass them to share them with a caller that measures the same points.
    """
    c = config
    points = robot.collision_points() if points is None else points
    goal = GoalOffset() @ (robot.end_effector() if end_effector is None else end_effector)
    leaf, forcing = attractor(goal, k=c.attractor_gain)
    limits = JointLimits(robot.lower, robot.upper)
    posture = RedundancyResolution(robot.ready, lam=c.posture_weight)
    barriers = [limits]
    if obstacles:
        barriers.append(SphereObstacles(points, dim=3, radii=robot.sphere_radii, lam=c.barrier_lam))
    if self_collision:
        pairs = robot.self_collision_pairs
        barriers.append(SelfCollision(points, robot.sphere_radii, pairs, lam=c.barrier_lam))
    leaves = [BaseInertia(scale=c.base_inertia), limits, posture, leaf, *barriers[1:]]
    forcing = [forcing, *rest_barriers(barriers, c.rest_barrier)]
    return Fabric(leaves, forcing, _damping(c, goal), SpeedControl(speed=c.speed))


def rest_barriers(leaves: list[BarrierLeaf], a1: float) -> list[Forcing]:
    """Fixed repulsive forcing psi = a1 / x^2 (eq. 133's first term) on the distance spaces of barrier ``leaves``.

    The barrier geometries and energies (eq. 132-135) only act on motion: a potential that presses into a
    boundary makes the fabric creep ever closer to it (the clearance never settles), and a fixed-step
    integrator eventually steps into the stiff region (measured: raises after a few seconds in a trap).
    With this term a held action comes to rest where |d psi_attractor| = 2 a1 / x^3, i.e. at
    x >= (2 a1 / F)^(1/3) for a force bound F (in x's units). It shares the leaves' maps, so it costs one
    gradient per group. ``a1 = 0`` adds nothing.
    """
    if check_positive(a1, "rest_barrier", allow_zero=True) == 0:
        return []
    return [Forcing(leaf.map, BarrierPotential(a1=a1, a2=0.0)) for leaf in leaves]


def _damping(config, goal: TaskMap) -> Damping:
    """Damping switched by the distance to the goal (eq. 118, 126) from a preset's damping fields."""
    c = config
    return Damping(c.damping_minimum, c.damping_gain, map=goal, rate=c.damping_rate, radius=c.damping_radius)
