"""The library's ready-made fabrics, each in one place: its constants in a frozen dataclass and one builder.

    point_mass_fabric()                      # Sec. 10.3: a point in [-4, 4]^2 among circles; inputs goal, obstacles
    planar_arm_fabric(PlanarArm(...))        # PlanarArm-v0's: links vs circles, a floor, posture; goal, obstacles
    reaching_fabric(robot)                   # any robot with spheres: link spheres vs spheres; goal, obstacles
    panda_fabric(load_panda())               # reaching_fabric with the Panda's constants (scale 1)

``goal`` is the attractor's target (B, d) and ``obstacles`` a ``components.Spheres`` (centers (B, K, d)). The envs
build their fabrics here from their configs' same-named fields; examples, benchmarks and tests call these too.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from .checks import check_int, check_numbers, check_positive
from .components import (
    AxesOffset,
    BarrierPotential,
    BaseInertia,
    FloorAvoidance,
    GoalOffset,
    JointLimits,
    ObstacleAvoidance,
    RedundancyResolution,
    RestPotential,
    SegmentObstacles,
    SelfCollision,
    attractor,
)
from .fabric import Damping, Fabric, Forcing, Leaf, SpeedControl, Weighted
from .maps import TaskMap, linearize
from .potential import Potential
from .robots import PlanarArm, Robot


def _check(config, names: tuple[str, ...], allow_zero: bool = False) -> None:
    """Each named field of ``config`` a finite number > 0 (>= 0 with ``allow_zero``; ``rest_barrier`` may also be
    None); errors name the field."""
    for name in names:
        if not (name == "rest_barrier" and getattr(config, name) is None):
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
    rest_barrier: float | None = 0.0  # a1 of an a1 / x^2 rest potential on the barriers; 0: the default (``rest``)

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
    rest_barrier: float | None = 0.02  # (``rest``) larger than the point mass's: points near the base feel more

    def __post_init__(self) -> None:
        check_numbers(self.ready, "ready")
        _check(self, ("posture_weight", "attractor_gain", "damping_minimum", "damping_rate", "speed"))
        _check(self, ("damping_gain", "damping_radius", "rest_barrier"), allow_zero=True)
        check_int(self.points_per_link, "points_per_link", 1)


REFERENCE_REACH = 0.762  # m: the Panda's reach (``Robot.reach``), the size ``ReachingFabric``'s lengths are for


@dataclass(frozen=True)
class ReachingFabric:
    """The reaching fabric's constants (m, s, rad) for a robot of the Panda's size (``REFERENCE_REACH``);
    ``reaching_fabric`` scales the lengths to the robot (``scale``). Defaults: the Panda's.

    ``barrier_lam`` weighs the sphere and self-collision distances, x in units of the summed radii (~0.13 m): the
    paper's lam = 0.25 (obstacles of radius 1) would be ~1 / 0.13^2 = 60x heavier here in metres.
    """

    base_inertia: float = 0.1
    posture_weight: float = 0.2  # lam of eq. 163, toward the robot's ready pose
    attractor_gain: float = 5.0  # k of eq. 124 (m/s^2)
    attractor_sharpness: float = 10.0  # a of eq. 124 (1/m)
    attractor_near_weight: float = 2.0  # m_hi of eq. 125 (at the goal)
    attractor_far_weight: float = 0.3  # m_lo of eq. 125 (far from it)
    attractor_weight_rate: float = 0.75  # a_m of eq. 125 (1/m)
    goal_weight_radius: float = 0.05  # m: the width of ``goal_weight``'s extra weight about the goal
    orientation_gain: float = 10.0  # k of the orientation attractor (m/s^2), with ``orientation=True``
    orientation_length: float = 0.1  # m: its points' distance from the TCP along the TCP's x and y axes
    barrier_lam: float = 0.01
    damping_minimum: float = 0.01  # eq. 118's B_underbar
    damping_gain: float = 6.5
    damping_rate: float = 5.0  # 1/m
    damping_radius: float = 0.15  # m
    speed: float = 1.5  # joint-space speed control (rad/s)
    rest_barrier: float | None = 0.0  # a1 of ``rest`` on limits, obstacles and self-collision pairs; 0: the default
    activation: float | None = 0.3  # m: obstacle and self-collision barriers are exactly zero beyond it (None: never)
    capacity: int | None = None  # compiled: obstacle slots per set and state (None: every slot); needs an activation

    def __post_init__(self) -> None:
        if self.activation is not None:
            check_positive(self.activation, "activation")
        if self.capacity is not None:
            check_int(self.capacity, "capacity", 1)
            if self.activation is None:
                raise ValueError("capacity needs an activation distance (the slots beyond it are the ones left out)")
        positive = ("base_inertia", "posture_weight", "attractor_gain", "attractor_sharpness", "attractor_near_weight")
        positive += ("attractor_weight_rate", "goal_weight_radius", "orientation_gain", "orientation_length")
        positive += ("barrier_lam",)
        _check(self, (*positive, "damping_minimum", "damping_rate", "speed"))
        _check(self, ("attractor_far_weight", "damping_gain", "damping_radius", "rest_barrier"), allow_zero=True)

    def scaled(self, scale: float) -> ReachingFabric:
        """The constants for a robot ``scale`` times the reference size: lengths x scale, rates / scale, the
        attractor's gains x scale and task-space weights / scale^2, so that the geometrically similar robot in the
        scaled scene moves exactly as the reference one (the same joint trajectories; the same safe dt)."""
        s = check_positive(scale, "scale")
        return dataclasses.replace(
            self,
            attractor_gain=self.attractor_gain * s,
            attractor_sharpness=self.attractor_sharpness / s,
            attractor_near_weight=self.attractor_near_weight / s**2,
            attractor_far_weight=self.attractor_far_weight / s**2,
            attractor_weight_rate=self.attractor_weight_rate / s,
            goal_weight_radius=self.goal_weight_radius * s,
            orientation_gain=self.orientation_gain * s,
            orientation_length=self.orientation_length * s,
            damping_rate=self.damping_rate / s,
            damping_radius=self.damping_radius * s,
            activation=None if self.activation is None else self.activation * s,
        )


PandaFabric = ReachingFabric  # the Panda's constants: ReachingFabric's defaults (at scale 1)


def point_mass_fabric(config: PointMassFabric = PointMassFabric(), gain_input: str | None = None) -> Fabric:
    """Base inertia, barriers on the 4 coordinate limits and on the input circles, an attractor on q - goal,
    damping switched by the goal distance and speed control (n = 2). ``gain_input``: the name of a per-call input
    g (B,) that scales the attractor's potential (``gained``)."""
    c = config
    goal = GoalOffset()
    leaf, forcing = attractor(goal, k=c.attractor_gain, m_lo=c.attractor_far_weight)
    barrier = {"gain": c.barrier_gain, "lam": c.barrier_lam, "rest": rest(c.rest_barrier)}
    limits = JointLimits([-c.limit] * 2, [c.limit] * 2, **barrier)
    obstacles = ObstacleAvoidance(dim=2, **barrier)
    speed = None if c.speed is None else SpeedControl(speed=c.speed)
    fabric = Fabric([BaseInertia(), limits, obstacles, leaf], [forcing], _damping(c, goal), speed)
    return fabric if gain_input is None else gained(fabric, gain_input)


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
    resting = rest(c.rest_barrier)
    limits = JointLimits(arm.lower, arm.upper, rest=resting)
    obstacles = SegmentObstacles(arm.joint_points() if joints is None else joints, dim=2, rest=resting)
    floor = FloorAvoidance(arm.link_points(c.points_per_link) if floor_points is None else floor_points, dim=2,
                           rest=resting)  # fmt: skip
    leaves = [BaseInertia(), limits, obstacles, floor, RedundancyResolution(c.ready, c.posture_weight), leaf]
    return Fabric(leaves, [forcing], _damping(c, goal), SpeedControl(speed=c.speed))


SAFE_DT = 0.05  # s: a reaching fabric's step, at any size (see reaching_fabric)


def size_scale(robot: Robot) -> float:
    """``robot.reach / REFERENCE_REACH`` rounded to 0.01 (the Panda's: 1.0)."""
    return round(robot.reach / REFERENCE_REACH, 2)


REFERENCE_LEVER = 0.2038  # the Panda's ``lever_arm`` (0.20388), rounded down: its goal weight is exactly 1
MAX_GOAL_WEIGHT = 1000.0


def lever_arm(robot: Robot, orientation: float | None = None, poses: int = 256, quantile: float = 0.05) -> float:
    """How far the attractor's task moves per radian in its weakest direction near the ready pose, per unit of
    size: the ``quantile`` over ``poses`` configurations (ready + U(-0.5, 0.5) rad per joint, within the limits;
    seed 0) of the smallest singular value of the task's Jacobian (m/rad; values below 1e-9 of the largest left out:
    directions no joint moves), over ``size_scale(robot)``. The task: the TCP's position (3 rows); with
    ``orientation`` (m, for the Panda's size: ``orientation_length``) also the two points that far along the TCP's x
    and y axes, relative to the TCP (6 rows more: the rotation times the length). The Panda's: 0.204 (position),
    0.056 (with orientation 0.1); a 7-dof arm whose ready pose stands straight up (singular): 0.008."""
    g = torch.Generator().manual_seed(0)
    ready, s = robot.ready, size_scale(robot)
    q = ready + 0.5 * (2 * torch.rand(poses, robot.n, generator=g, dtype=ready.dtype) - 1)
    q = torch.minimum(torch.maximum(q, robot.lower), robot.upper)  # continuous joints: infinite limits
    if orientation is None:
        task = robot.end_effector()
    else:
        length = orientation * s
        task = robot.points([robot.end_link] * 3, [[0.0, 0.0, 0.0], [length, 0.0, 0.0], [0.0, length, 0.0]])
    J = linearize(task, q, torch.zeros_like(q)).J.dense()  # (poses, 3 or 9, n)
    if orientation is not None:
        J = torch.cat([J[:, :3], J[:, 3:] - J[:, :3].repeat(1, 2, 1)], 1)  # the axis points relative to the TCP
    sv = torch.linalg.svdvals(J)  # (poses, min(rows, n)), largest first
    weakest = torch.where(sv > 1e-9 * sv[:, :1], sv, torch.inf).amin(-1)
    return float(weakest.quantile(quantile)) / s


def goal_weight(robot: Robot, orientation: float | None = None) -> float:
    """The factor on the attractors' weight at the goal that ``reaching_fabric`` gives ``robot``:
    (``REFERENCE_LEVER`` / ``lever_arm(robot, orientation)``)^2 in [1, ``MAX_GOAL_WEIGHT``], the reference being the
    Panda's position lever arm (the Panda's and the UR5-like arm's position factor: 1; the Panda's with orientation:
    13.4). The extra weight is a Gaussian bump of width ``goal_weight_radius`` (5 cm x size) about the goal: below
    1 % of itself beyond 2.2 widths.

    Why: near the goal the damping (beta ~ 6.5) makes the motion overdamped, and along the task's weakest direction,
    of lever arm sigma (m/rad), it closes the error at a rate ~ sigma^2 k a / (beta m_q), m_q the joint-space mass
    (base inertia, posture, limit barriers) that the task metric does not scale: an arm that is often near a
    singular pose (sigma tens of times smaller than the Panda's) creeps a few mm per second for tens of seconds, and
    so does a pose target's rotation. A task metric f times larger makes the task's share of that mass f times
    larger, so the weakest direction closes about f times faster (the attractor's potential is weighted by its
    metric, Sec. 9.3: its acceleration stays the same); (lever ratio)^2 brings the weakest twentieth of the poses
    near ready to the rate of the Panda's position. Any factor keeps the fabric a fabric (another radial weight of
    the attractor's leaf and potential), so the guarantees are unchanged; away from the goal the weight is eq. 125's
    (the approach as before: the harness's clearances stay, bench/bench_reaching.py and the README's "Your
    robot")."""
    return min(MAX_GOAL_WEIGHT, max(1.0, (REFERENCE_LEVER / lever_arm(robot, orientation)) ** 2))


def reaching_fabric(
    robot: Robot,
    config: ReachingFabric = ReachingFabric(),
    *,
    scale: float | None = None,
    weight: float | None = None,
    obstacles: bool = True,
    self_collision: bool = True,
    orientation: bool = False,
    points: TaskMap | None = None,
    end_effector: TaskMap | None = None,
) -> Fabric:
    """A reaching fabric for any ``Robot`` with collision spheres: base inertia, barriers on its finite joint-limit
    margins (continuous joints have none), the posture term toward ``robot.ready`` (eq. 161-163), an attractor on
    the TCP (eq. 123-125), its link spheres against the input spheres as one barrier group, a self-collision
    barrier on its sphere pairs, damping switched by the goal distance and joint-space speed control.

    Inputs: ``goal`` (B, 3), the TCP's target (m, in the base frame); ``obstacles``, a ``components.Spheres``
    (centers (B, K, 3), radii (B, K), optional mask); with ``orientation=True`` also ``orientation`` (B, 3, 3), the
    TCP's target rotation (an attractor on points ``orientation_length`` along its x and y axes, ``AxesOffset``).
    ``obstacles=False`` / ``self_collision=False`` leave that group out (and the ``obstacles`` input).

    ``config``'s lengths are for a robot of the Panda's size; ``scale`` (default ``size_scale(robot)``, 1.0 for the
    Panda) sizes them to this one (``ReachingFabric.scaled``), so one ``SAFE_DT`` serves every robot: any dt keeps
    the guarantee (the safe steps split where they must), and at dt = ``SAFE_DT`` they split few (measured under the
    guarantee harness's actions: 1.005 and 1.002 integration steps per step on the Panda and the UR5-like arm with
    semi-implicit Euler, 1.000 with rk4; explicit Euler 1.4-1.5). ``weight`` (default ``goal_weight(robot)``, with
    ``orientation`` its rotation too: 1.0 for the Panda's and the UR5-like arm's position) multiplies the attractors'
    weight at the goal (m_hi; a Gaussian bump of width ``goal_weight_radius``: ``RBFWeight``'s m_goal = (weight - 1)
    m_hi; >= 1), so that a task with short lever arms near the ready pose still converges in seconds while the approach,
    and what the barriers weigh against it there, stay as they are. The maps default to ``robot.collision_points()``
    (shared by both sphere groups) and ``robot.end_effector()``; pass them to share them with a caller that
    measures the same points.
    """
    if (obstacles or self_collision) and robot.spheres is None:
        raise ValueError(
            f"robot {robot.name!r} has no collision spheres: robot.with_spheres(fit_collision_spheres(robot)), or "
            "obstacles=False and self_collision=False"
        )
    c = config.scaled(size_scale(robot) if scale is None else scale)
    length = config.orientation_length if orientation else None
    factor = goal_weight(robot, length) if weight is None else check_positive(weight, "weight")
    if factor < 1:
        raise ValueError(f"weight must be >= 1 (the attractors' weight at the goal is m_hi x weight); got {weight!r}")
    weights = {"a": c.attractor_sharpness, "m_hi": c.attractor_near_weight, "m_lo": c.attractor_far_weight}
    weights |= {"a_m": c.attractor_weight_rate, "r_goal": c.goal_weight_radius}
    weights["m_goal"] = (factor - 1) * c.attractor_near_weight  # at the goal: m_hi x factor (1: eq. 125)
    goal = GoalOffset() @ (robot.end_effector() if end_effector is None else end_effector)
    leaf, forcing = attractor(goal, k=c.attractor_gain, **weights)
    barrier = {"lam": c.barrier_lam, "rest": rest(c.rest_barrier)}  # the sphere groups' (the limits' rest too)
    limits = JointLimits(robot.lower, robot.upper, skip_infinite=True, rest=barrier["rest"])
    posture = RedundancyResolution(robot.ready, lam=c.posture_weight)
    leaves, forces, barriers = [BaseInertia(scale=c.base_inertia), limits, posture, leaf], [forcing], [limits]
    if orientation:
        axes = [[0.0, 0.0, 0.0], [c.orientation_length, 0.0, 0.0], [0.0, c.orientation_length, 0.0]]
        turn = AxesOffset(c.orientation_length) @ robot.points([robot.end_link] * 3, axes)
        turn_leaf, turn_forcing = attractor(turn, k=c.orientation_gain, **weights)
        leaves, forces = [*leaves, turn_leaf], [*forces, turn_forcing]
    points = robot.collision_points() if points is None and robot.spheres is not None else points
    if obstacles:
        radii, near = robot.sphere_radii, c.activation
        barriers.append(ObstacleAvoidance(points, dim=3, radii=radii, activation=near, capacity=c.capacity, **barrier))
    if self_collision and len(robot.self_collision_pairs):
        pairs = robot.self_collision_pairs
        barriers.append(SelfCollision(points, robot.sphere_radii, pairs, activation=c.activation, **barrier))
    return Fabric([*leaves, *barriers[1:]], forces, _damping(c, goal), SpeedControl(speed=c.speed))


def panda_fabric(
    robot: Robot,
    config: ReachingFabric = ReachingFabric(),
    obstacles: bool = True,
    self_collision: bool = True,
    points: TaskMap | None = None,
    end_effector: TaskMap | None = None,
) -> Fabric:
    """The Panda's reaching fabric: ``reaching_fabric`` at scale 1 and goal weight 1 (``config`` as given), with its
    14 joint-limit margins, 32 link spheres and 180 self-collision pairs (``load_panda``)."""
    options = {"obstacles": obstacles, "self_collision": self_collision, "points": points}
    return reaching_fabric(robot, config, scale=1.0, weight=1.0, end_effector=end_effector, **options)


def rest(a1: float | None) -> Potential | None:
    """The presets' rest potential on their barrier leaves (``BarrierLeaf``'s ``rest``) from ``rest_barrier``: for
    ``a1`` > 0, psi = a1 / x^2 (eq. 133's first term; the envs' tuned constants), under which a pull of force F (in
    x's units) rests at x >= (2 a1 / F)^(1/3); for ``a1 = 0``, the components' default ``RestPotential()`` (bounded:
    energy 10, zero beyond x = 0.1); for None, none (the paper's barriers alone, which act on motion only: a pull
    into a boundary creeps ever closer to it)."""
    if a1 is None:
        return None
    if check_positive(a1, "rest_barrier", allow_zero=True) == 0:
        return RestPotential()
    return BarrierPotential(a1=a1, a2=0.0)


def gained(fabric: Fabric, gain_input: str = "gain", goal_input: str = "goal") -> Fabric:
    """``fabric`` (the same modules) with every forcing term whose map takes ``goal_input`` (the attractors) scaled
    by a per-call input ``gain_input`` g (B,) >= 0 (``Forcing``'s ``gain_input``): an agent sets how hard the goal
    pulls as well as where. The theorems hold for every g >= 0 (a bounded g keeps the potential finite)."""
    forcing = [
        Forcing(t.map, t.potential, gain_input=gain_input)
        if goal_input in t.map.inputs and t.gain_input is None and type(t) is Forcing
        else t
        for t in fabric.forcing
    ]
    if all(a is b for a, b in zip(forcing, fabric.forcing, strict=True)):
        raise ValueError(f"fabric has no forcing term on the {goal_input!r} input to scale")
    return Fabric(list(fabric.leaves), forcing, fabric.damping, fabric.speed)


def weighted(fabric: Fabric, kind: type[Leaf], weight_input: str) -> Fabric:
    """``fabric`` (the same modules) with every leaf of type ``kind`` scaled by a per-call input ``weight_input``
    w (B,) >= 0 (``Weighted``: its metric, forces and energy times w), e.g. an agent's weight of the posture term."""
    leaves = [Weighted(leaf, weight_input) if type(leaf) is kind else leaf for leaf in fabric.leaves]
    if all(a is b for a, b in zip(leaves, fabric.leaves, strict=True)):
        raise ValueError(f"fabric has no {kind.__name__} leaf to weight")
    return Fabric(leaves, list(fabric.forcing), fabric.damping, fabric.speed)


def _damping(config, goal: TaskMap) -> Damping:
    """Damping switched by the distance to the goal (eq. 118, 126) from a preset's damping fields."""
    c = config
    return Damping(c.damping_minimum, c.damping_gain, map=goal, rate=c.damping_rate, radius=c.damping_radius)
