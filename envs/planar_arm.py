"""torchfabrics/PlanarArm-v0: a 3-dof planar arm with joint limits, circular obstacles and a floor."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from torchfabrics import checks
from torchfabrics.components import Spheres, closest_on_segments, segment_gaps
from torchfabrics.fabric import Fabric
from torchfabrics.maps import Identity, TaskMap
from torchfabrics.presets import PlanarArmFabric, planar_arm_fabric
from torchfabrics.robots import PlanarArm

from .base import FabricEnv, FabricVectorEnv
from .config import TaskConfig, preset_config
from .core import Body, FabricTask
from .rng import Draws
from .scene import fit_circles, span
from .state import Scene

WALL = 3  # stacked circles of a trap wall (obstacle slots 0..2)
EXTRA = 3  # random circles (slots 3..5)
DRAWS = Draws(
    trap=(),  # a trap scene if < trap_fraction
    side=(),  # the wall and goal are left or right of the base
    wall_x=(),
    goal_behind=(),  # trap goal beyond the wall
    goal_height=(),
    goal_angle=(),  # open goal in the reachable annulus
    goal_radius=(),
    start=(3,),  # the folded start's joint angles
    spare=(2,),  # unused (keeps the later draws' numbers)
    extra=(EXTRA, 4),  # per random circle: x, y, radius, presence
)


@dataclass(frozen=True)
class PlanarArmConfig(TaskConfig):
    """PlanarArm-v0 constants (m, s, rad)."""

    dt: float = 0.025  # integrator step: any dt <= MAX_DT keeps the guarantee (safe steps); smaller is more accurate
    substeps: int = 4
    lengths: tuple[float, ...] = (1.2, 1.0, 0.8)
    base_height: float = 0.2  # the base joint's height above the floor (y = 0)
    lower: tuple[float, ...] = (0.0, -2.6, -2.6)
    upper: tuple[float, ...] = (math.pi, 2.6, 2.6)
    ready: tuple[float, ...] = (1.5708, -1.0, -1.0)  # posture term's default configuration
    posture_weight: float = 0.3  # lam of eq. 163
    points_per_link: int = 3  # floor-barrier points per link (its tip, the next joint, included)
    target_scale: float = 2.0
    accel_scale: float = 4.0
    ee_scale: float = 0.3  # ee_delta: x* = ee + 0.3 a (m)
    speed: float = 2.0  # joint-space speed control
    attractor_gain: float = 10.0  # k of eq. 124 (paper 5): a faster arm
    damping_minimum: float = 1.0
    damping_rate: float = 2.0
    damping_radius: float = 1.0
    wall_radius: float = 0.18
    wall_spacing: float = 0.24
    wall_x: tuple[float, float] = (0.9, 1.1)  # |x| of the wall
    goal_behind: tuple[float, float] = (0.55, 0.85)  # goal's |x| beyond the wall
    goal_height: tuple[float, float] = (0.2, 0.5)
    extra_radius: tuple[float, float] = (0.15, 0.3)
    free_margin: float = 0.25
    gap: float = 0.5
    rest_barrier: float = 0.02  # presets.rest; larger than the point mass's: points near the base feel more
    max_episode_steps: int = 150

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_fields(
            positive=("base_height", "posture_weight", "speed", "attractor_gain", "damping_minimum", "damping_rate")
            + ("wall_radius", "wall_spacing"),
            non_negative=("damping_radius", "free_margin", "gap", "rest_barrier"),
            counts=("points_per_link",),
            ranges=("wall_x", "goal_behind", "goal_height"),
            positive_ranges=("extra_radius",),
        )
        n = len(checks.check_numbers(self.lengths, "lengths", low=0.0, open_low=True))
        lower = checks.check_numbers(self.lower, "lower", n)
        upper = checks.check_numbers(self.upper, "upper", n)
        ready = checks.check_numbers(self.ready, "ready", n)
        for i, (lo, hi, r) in enumerate(zip(lower, upper, ready, strict=True)):
            if not lo < hi:
                raise ValueError(f"lower[{i}] must be < upper[{i}]; got {lo} and {hi}")
            if not lo < r < hi:
                raise ValueError(f"ready[{i}] must lie strictly inside (lower[{i}], upper[{i}]); got {r}")


@dataclass(frozen=True)
class PlanarArmBody(Body):
    """The arm and its maps, shared by the fabric and the measurements."""

    arm: PlanarArm
    ee_map: TaskMap  # the end effector (B, 2)
    joints_map: TaskMap  # the base, the joints and the tip (B, 2 (n + 1)): the links' segments
    points_map: TaskMap  # the floor barrier's points (B, 2 n points_per_link)


class PlanarArmTask(FabricTask):
    """The planar-arm fabric task (see ``PlanarArmEnv``)."""

    config_class = PlanarArmConfig
    num_obstacles, draws = WALL + EXTRA, DRAWS
    body: PlanarArmBody

    def setup(self) -> PlanarArmBody:
        c, kw = self.config, {"dtype": self.dtype, "device": self.device}
        arm = PlanarArm(c.lengths, c.lower, c.upper, base=(0.0, c.base_height))
        reach = sum(c.lengths)
        return PlanarArmBody(
            lower=torch.tensor(c.lower, **kw),
            upper=torch.tensor(c.upper, **kw),
            workspace_lo=torch.tensor([-reach - 0.2, -0.2], **kw),
            workspace_hi=torch.tensor([reach + 0.2, reach + c.base_height + 0.2], **kw),
            max_radius=max(c.wall_radius, c.extra_radius[1]),
            arm=arm,
            ee_map=arm.end_effector().to(**kw),
            joints_map=arm.joint_points().to(**kw),
            points_map=arm.link_points(c.points_per_link).to(**kw),
        )

    @property
    def points_map(self) -> TaskMap:
        """The floor barrier's points (``body.points_map``)."""
        return self.body.points_map

    def build_fabric(self, joint: bool = False) -> Fabric:
        b = self.body
        config = preset_config(PlanarArmFabric, self.config)
        return planar_arm_fabric(b.arm, config, Identity() if joint else b.ee_map, b.joints_map, b.points_map)

    def end_effector(self, q: Tensor) -> Tensor:
        return self.body.ee_map(q)

    def body_points(self, q: Tensor) -> Tensor:
        """The base, the joints and the tip (B, n + 1, 2): the ends of the links' segments."""
        return self.body.joints_map(q).view(q.shape[0], -1, 2)

    def kinematics(self, q: Tensor) -> tuple[Tensor, Tensor]:
        """The links' end points (B, n + 1, 2) and the end effector (their last, B, 2) from one forward kinematics."""
        vertices = self.body_points(q)
        return vertices, vertices[:, -1]

    def floor_heights(self, q: Tensor) -> Tensor:
        return self.body_points(q)[..., 1]  # a straight link's lowest point is one of its ends

    def clearance(self, q: Tensor, scene: Scene, points: Tensor | None = None) -> Tensor:
        """The true link clearance (B,) (m): the smallest surface distance of a link segment (between the
        ``points`` (B, n + 1, 2), default: ``body_points(q)``) to an active circle (the scene's ``Spheres``: links
        against circles are planar, ``segment_gaps``), and of a joint or the tip to the floor."""
        vertices = self.body_points(q) if points is None else points
        c = scene.spheres
        gaps = segment_gaps(vertices[:, :-1], vertices[:, 1:], c.centers, c.radii, c.active)  # (B, n, K)
        return torch.minimum(gaps.flatten(1).amin(-1), vertices[..., 1].amin(-1))

    def fabric_obstacles(self, sets: tuple) -> Spheres:
        """The circles (``SegmentObstacles`` takes one ``Spheres`` set: the planar links against circles)."""
        return sets[0]

    def skeleton(self, q: Tensor) -> Tensor:
        return self.body_points(q)

    def render_boundaries(self) -> list[tuple[str, object]]:
        return [("floor", 0.0)]

    def sample(self, u) -> tuple[Tensor, Scene]:
        c, B = self.config, u.trap.shape[0]
        dtype, device = u.trap.dtype, u.trap.device
        trap = u.trap < c.trap_fraction
        side = torch.where(u.side < 0.5, -1.0, 1.0).to(dtype)  # (B,): the wall and goal are left or right
        wall_x = span(u.wall_x, *c.wall_x)
        heights = c.wall_radius + c.wall_spacing * torch.arange(WALL, dtype=dtype, device=device)
        wall = torch.stack([(side * wall_x)[:, None].expand(B, WALL), heights.expand(B, WALL)], -1)  # (B, WALL, 2)
        behind = side * (wall_x + span(u.goal_behind, *c.goal_behind))
        goal_trap = torch.stack([behind, span(u.goal_height, *c.goal_height)], -1)
        # open scenes: the goal anywhere in a reachable annulus above the floor
        angle, radius = span(u.goal_angle, 0.25, math.pi - 0.25), span(u.goal_radius, 1.0, 0.9 * sum(c.lengths))
        goal_open = torch.stack([radius * angle.cos(), c.base_height + radius * angle.sin()], -1)
        goal = torch.where(trap[:, None], goal_trap, goal_open)
        # start: folded low on the wall's side of the base (mirrored for the left side)
        s = u.start
        folded = torch.stack([span(s[:, 0], 2.05, 2.35), span(s[:, 1], -2.35, -2.05), span(s[:, 2], -1.8, -1.4)], -1)
        mirrored = torch.stack([math.pi - folded[:, 0], -folded[:, 1], -folded[:, 2]], -1)
        q = torch.where(side[:, None] > 0, folded, mirrored)
        e = u.extra  # (B, EXTRA, 4)
        extra = torch.stack([span(e[..., 0], -2.2, 2.2), span(e[..., 1], 0.3, 2.3)], -1)
        centers = torch.cat([wall, extra], 1)
        wall_radii = torch.full((B, WALL), c.wall_radius, dtype=dtype, device=device)
        radii = torch.cat([wall_radii, span(e[..., 2], *c.extra_radius)], 1)
        mask = torch.cat([trap[:, None].expand(B, WALL), e[..., 3] < 0.7], 1)
        # the start arm's points closest to each center (so that fit_circles measures the true link distances)
        vertices = self.body_points(q)
        _, nearest = closest_on_segments(vertices[:, :-1], vertices[:, 1:], centers)  # (B, n, K, 2)
        free = torch.cat([nearest.flatten(1, 2), goal[:, None]], 1)  # (B, n K + 1, 2): the start arm and the goal
        radii, mask = fit_circles(centers, radii, mask, WALL, free, centers[..., 1] - c.gap, c)  # room to the floor
        return q, Scene(goal, (Spheres(centers, radii, mask),))


class PlanarArmEnv(FabricEnv):
    """## Description

    A 3-link planar arm (links 1.2, 1.0, 0.8 m; base 0.2 m above the floor y = 0) driven by a fixed fabric:
    base inertia, joint-limit barriers, barriers between the 3 links (segments between the joints) and up to 6
    circles, a floor barrier on 9 link points (3 per link, joints and tip included), a posture term toward the
    "ready" configuration (eq. 161-163), an attractor on the end effector, damping, speed control and a fixed
    repulsive potential on limits, circles and floor. The agent only moves the attractor's target. In trap
    episodes (``trap_fraction`` = half) a wall of 3 stacked circles stands on the floor between the folded
    arm and a low goal behind it: "target = goal" presses the arm into the wall (greedy success ~25 % on traps,
    ~50 % overall); lifting the target over the wall first solves it.

    ## Action Space

    ``Box(-1, 1, (2,), float32)`` in the default ``action_mode="target"``:

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | target x offset: target_x = clip(goal_x + 2 a_0, -3.2, 3.2) | -1 | 1 | 2 m |
    | 1 | target y offset: target_y = clip(goal_y + 2 a_1, -0.2, 3.4) | -1 | 1 | 2 m |

    a = 0 is the greedy policy. The attractor (eq. 124-125) has k = 10, a = 10, m = 2 / 0.3, a_m = 0.75.
    ``action_mode="target_gain"``: one more action, the attractor's gain: its potential times 4 ** a[-1] (input
    ``gain``; ``envs.core``).
    ``action_mode="potential"``: two more, the gain and the posture term's weight, its metric and forces times
    4 ** a[-1] (input ``posture``; ``presets.weighted``).
    ``action_mode="joint_target"``: ``Box(-1, 1, (3,))``, a configuration q* = mid + half a (the joint limits'
    middle and half range) that the same fabric's attractor pulls toward in joint space (the barriers unchanged).
    ``action_mode="acceleration"``: ``Box(-1, 1, (3,))``, joint accelerations qdd = 4 a rad/s^2, no fabric.
    ``"joint_pd"``: ``Box(-1, 1, (3,))``, the joint_target mode's q* tracked by qdd = 25 (q* - q) - 10 qd (saturated at
    4 rad/s^2), no fabric; ``"ee_delta"``: ``Box(-1, 1, (2,))``, a tip target x* = ee + 0.3 a (m) through damped least
    squares and the same law, no fabric (``envs.core``).
    Out-of-box actions are clipped and flagged in ``info["action_clipped"]``; NaN/inf or a wrong shape raise
    ValueError.

    ## Observation Space

    ``Box(-1, 1, (36,), float32)``:

    | Index | Observation | Scaling |
    |-------|-------------|---------|
    | 0-2 | joint angles q | 2 (q - lower) / (upper - lower) - 1 (limits [0, pi], [-2.6, 2.6], [-2.6, 2.6]) |
    | 3-5 | joint velocities qd | tanh(qd / 2 rad/s) |
    | 6-7 | end effector | (ee - (0, 1.6)) / (3.2, 1.8) |
    | 8-9 | goal | same |
    | 10-11 | goal - ee | / (6.4, 3.6) |
    | 12-35 | 6 circle slots: center x, center y, radius, active | as the goal, radius / 0.3, 1; 0 if empty |

    ## Rewards

    r = -|ee - goal| / 7.34 + 5 [success] - 5 [violation], in [-6, 5] (7.34 m = the workspace diagonal).

    ## Starting State

    At rest, folded low on the wall's side: q = (2.05..2.35, -2.35..-2.05, -1.8..-1.4) or its mirror image.
    Trap goals lie 0.55-0.85 m behind the wall (wall at |x| in [0.9, 1.1]), 0.2-0.5 m above the floor; open
    goals anywhere in the reachable annulus above the floor. Random circles keep 0.25 m from the start arm and the
    goal and a 0.5 m passage to the floor and the other circles.

    ## Episode End

    Termination: success (end effector within 0.1 m of the goal for 5 consecutive steps) or a violation (a link
    in a circle or below the floor, or a joint limit crossed; only in the baseline modes). Truncation: 150
    steps (15 s), or a frozen step (see ``PointMassEnv``).

    One step is 4 safe semi-implicit Euler substeps of dt = 0.025 s (see ``PointMassEnv``; any integrator and
    dt <= 0.1 s keep the guarantee). ``info`` as ``PointMassEnv``; ``min_clearance`` is the true link
    clearance (m): the smallest distance of a link segment to a circle's surface or of a joint to the floor.

    ## Arguments

    ``gymnasium.make("torchfabrics/PlanarArm-v0", action_mode="target", render_mode=None,
    dtype=torch.float32, device="cpu", **config)``; ``config`` overrides ``PlanarArmConfig`` fields.
    ``reset(options=...)`` fixes ``goal`` (2,), ``q`` (3,), ``centers`` (K', 2) with ``radii`` (K',) or ``obstacles``
    (a ``Spheres`` set of up to 6 circles: links against circles are planar, ``SegmentObstacles``).

    ## Version History

    * v0: initial version.
    """

    task_class = PlanarArmTask


class PlanarArmVectorEnv(FabricVectorEnv):
    """The native batched ``PlanarArmEnv``: one batched fabric evaluation per substep for all sub-envs."""

    task_class = PlanarArmTask
