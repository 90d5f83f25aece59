"""torchfabrics/PandaReach-v0: a 7-dof Franka Panda reaching among sphere obstacles (incl. a sphere-wall trap), and
optionally a table, a shelf, moving spheres and a depth camera's point cloud."""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files

import torch
from torch import Tensor

from torchfabrics import checks
from torchfabrics.components import Spheres
from torchfabrics.robots import Robot, load_panda
from torchfabrics.robots.spheres import load_samples

from .base import FabricEnv, FabricVectorEnv
from .rng import Draws
from .robot_reach import RobotReachConfig, RobotReachTask
from .scene import centered, fit_circles, gaps, span
from .state import Scene

ROWS, COLUMNS = 3, 2  # the trap wall's spheres in a vertical plane through the base axis
WALL = ROWS * COLUMNS  # obstacle slots 0..5
EXTRA = 2  # random spheres (slots 6..7)
TURN_STEP, TURN_STEPS = 0.05, 10  # rad: trap starts turn from the wall in up to 10 steps of 0.05 (see turn_from)
SHELF_TURN = (1.1, 1.7)  # rad: shelf scenes start joint 1 this far from the shelf's yaw (to the side that keeps
SHELF_TURN_LIMIT = 2.6  # it within +-2.6 rad)
DRAWS = Draws(
    trap=(),  # a trap scene if < trap_fraction
    side=(),  # the start's side of the wall
    wall_yaw=(),
    start_yaw=(),  # joint 1 of the start
    goal_yaw=(),
    goal_distance=(),  # from the base axis
    goal_height=(),
    start_noise=(6,),  # joints 2-7 of the start
    wall_distance=(),
    wall_height=(),
    extra=(EXTRA, 5),  # per random sphere: along, side, height, radius, presence
)


@dataclass(frozen=True)
class PandaReachConfig(RobotReachConfig):
    """PandaReach-v0 constants (m, s, rad): ``RobotReachConfig``'s and the Panda's scene."""

    workspace_lo: tuple[float, float, float] = (-0.6, -1.0, 0.0)  # the box of targets and observed positions
    workspace_hi: tuple[float, float, float] = (1.0, 1.0, 1.2)
    start: tuple[float, ...] = (0.0, -0.1, 0.0, -2.1, 0.0, 2.0, 0.785)  # reaching pose: TCP 0.52 m out, 0.36 m up
    start_noise: float = 0.1  # joints 2-7 start at ``start`` + uniform noise in [-0.1, 0.1]
    wall_radius: float = 0.12
    wall_spacing: float = 0.2  # between neighbouring wall sphere centers (2 cm holes between four spheres)
    wall_distance: tuple[float, float] = (0.38, 0.44)  # wall center's distance from the base axis
    wall_height: tuple[float, float] = (0.54, 0.58)  # wall center's height (at 0.3 greedy gets past 40 % of traps)
    wall_yaw: float = 0.3  # the wall's plane through the base axis has a yaw in [-0.3, 0.3]
    trap_yaw: tuple[float, float] = (0.75, 0.95)  # trap start (joint 1) and goal: this far on either side
    wall_clearance: float = 0.02  # a trap start turns further from the wall (TURN_STEP) until this clear of it
    goal_distance: tuple[float, float] = (0.45, 0.6)  # trap goal's distance from the base axis
    goal_height: tuple[float, float] = (0.2, 0.4)  # trap goal's height
    extra_radius: tuple[float, float] = (0.05, 0.12)
    free_margin: float = 0.15  # random spheres keep this from the start's sphere centers and from the goal
    gap: float = 0.15  # and this from each other and from the wall

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_fields(
            positive=("wall_radius", "wall_spacing"),
            non_negative=("start_noise", "free_margin", "gap", "wall_yaw", "wall_clearance"),
            ranges=("wall_distance", "wall_height", "trap_yaw", "goal_distance", "goal_height"),
            positive_ranges=("extra_radius",),
        )
        lo = checks.check_numbers(self.workspace_lo, "workspace_lo", 3)
        hi = checks.check_numbers(self.workspace_hi, "workspace_hi", 3)
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ValueError(f"workspace_lo and workspace_hi must hold 3 values each with lo < hi; got {lo}, {hi}")
        checks.check_numbers(self.start, "start", 7)


class PandaReachTask(RobotReachTask):
    """The Panda reaching fabric task (see ``PandaReachEnv``)."""

    config_class = PandaReachConfig
    num_obstacles, draws = WALL + EXTRA, DRAWS

    def load_robot(self) -> Robot:
        return load_panda()

    def surface_samples(self) -> dict[str, Tensor]:
        """The shipped samples of the Panda's real collision meshes (``robots/assets/panda_surface.npz``)."""
        data = load_samples(files("torchfabrics.robots") / "assets" / "panda_surface.npz")
        return {link: points for link, (points, _) in data.items()}

    def workspace(self, robot: Robot) -> tuple[Tensor, Tensor, float]:
        c = self.config
        lo, hi = (torch.tensor(v, dtype=torch.float64) for v in (c.workspace_lo, c.workspace_hi))
        return lo, hi, max(c.wall_radius, c.extra_radius[1])

    def turn_from(self, q: Tensor, sets: tuple, turn: Tensor, side: Tensor) -> Tensor:
        """Starts ``q`` (B, 7) whose link spheres come within ``wall_clearance`` of the obstacle ``sets`` (the trap
        wall's spheres, the shelf) turned further away by joint 1 (by ``side`` (B,) x TURN_STEP, up to TURN_STEPS
        times), where ``turn`` (B,): the spheres cover the real links (up to 3.4 cm past them), and the forearm of a
        start 0.75 rad from the wall can reach into it."""
        c, steps = self.config, torch.arange(TURN_STEPS + 1, dtype=q.dtype, device=q.device)
        angle = side[:, None] * TURN_STEP * steps  # (B, T): joint 1 turns the whole arm about the base z axis
        cos, sin = angle.cos()[..., None], angle.sin()[..., None]  # (B, T, 1)
        x, y, z = self.body_points(q)[:, None].unbind(-1)  # (B, 1, S) each
        turned = torch.stack([cos * x - sin * y, sin * x + cos * y, z.expand_as(cos * x)], -1)  # (B, T, S, 3)
        B, T, S = turned.shape[:3]
        fixed = None if self.body.fixed is None else self.body.fixed.repeat(T)
        gap = gaps(sets, turned.flatten(1, 2), self.sphere_radii.repeat(T), fixed)  # (B, T S, K)
        clear = gap.view(B, T, -1).amin(-1) >= c.wall_clearance  # (B, T)
        first = torch.where(clear.any(-1), clear.to(torch.int8).argmax(-1), T - 1)  # the first clear turn
        q = q.clone()
        q[:, 0] += torch.where(turn, angle.gather(1, first[:, None])[:, 0], torch.zeros_like(q[:, 0]))
        return q

    def setup(self):
        body = super().setup()
        extra = self.scene_draws()
        if self.config.shelf:
            extra = {"shelf": (6,), **extra}
        self.draws = Draws(**DRAWS.shapes, **extra) if extra else DRAWS
        return body

    def sample(self, u) -> tuple[Tensor, Scene]:
        c, B = self.config, u.trap.shape[0]
        dtype, device = u.trap.dtype, u.trap.device
        trap = (u.trap < c.trap_fraction) & (not c.shelf)  # (B,): shelf scenes have no trap wall
        side = torch.where(u.side < 0.5, -1.0, 1.0).to(dtype)  # (B,): the start's side of the wall
        wall_yaw = span(u.wall_yaw, -c.wall_yaw, c.wall_yaw)
        # trap: start and goal on either side of the wall; open: anywhere in front
        start_yaw = torch.where(trap, wall_yaw + side * span(u.start_yaw, *c.trap_yaw), span(u.start_yaw, -1.2, 1.2))
        goal_yaw = torch.where(trap, wall_yaw - side * span(u.goal_yaw, *c.trap_yaw), span(u.goal_yaw, -1.4, 1.4))
        goal_rho = torch.where(trap, span(u.goal_distance, *c.goal_distance), span(u.goal_distance, 0.3, 0.7))
        goal_z = torch.where(trap, span(u.goal_height, *c.goal_height), span(u.goal_height, 0.1, 0.7))
        goal = torch.stack([goal_rho * goal_yaw.cos(), goal_rho * goal_yaw.sin(), goal_z], -1)  # (B, 3)
        shelf = None
        if c.shelf:  # the shelf faces the base at the goal's yaw, the goal in a compartment, the start turned away
            front = span(u.shelf[:, 0], *c.shelf_distance)
            goal = self.shelf_goal(goal_yaw, front, u.shelf[:, 1:5])
            shelf = self.shelf_boxes(goal_yaw, front)
            away = span(u.shelf[:, 5], *SHELF_TURN)
            side = torch.where((goal_yaw + side * away).abs() > SHELF_TURN_LIMIT, -side, side)
            start_yaw = goal_yaw + side * away
        start = torch.as_tensor(c.start, dtype=dtype, device=device)
        q = torch.cat([start_yaw[:, None], start[1:] + c.start_noise * (2 * u.start_noise - 1)], -1)  # (B, 7)
        # the trap wall: ROWS x COLUMNS spheres in the vertical plane at wall_yaw
        rho, z = span(u.wall_distance, *c.wall_distance), span(u.wall_height, *c.wall_height)
        rhos = rho[:, None] + centered(COLUMNS, c.wall_spacing, rho).repeat_interleave(ROWS)  # (B, WALL): by column
        zs = z[:, None] + centered(ROWS, c.wall_spacing, rho).repeat(COLUMNS)
        direction = torch.stack([wall_yaw.cos(), wall_yaw.sin()], -1)  # (B, 2)
        wall = torch.cat([rhos[..., None] * direction[:, None], zs[..., None]], -1)  # (B, WALL, 3)
        wall_spheres = Spheres(wall, torch.full((B, WALL), c.wall_radius, dtype=dtype, device=device))
        q = self.turn_from(q, (wall_spheres,), trap, side)
        if shelf is not None:
            q = self.turn_from(q, (shelf,), torch.ones_like(trap), side)
        # random spheres: near the start-goal segment in open scenes, anywhere in front in trap scenes
        e = u.extra  # (B, EXTRA, 5)
        ee = self.end_effector(q)
        along = ee[:, None] + span(e[..., 0:1], 0.3, 0.7) * (goal - ee)[:, None]  # (B, EXTRA, 3)
        near = along + 0.15 * (2 * e[..., 1:4] - 1)
        anywhere = torch.stack(
            [span(e[..., 0], 0.2, 0.7), span(e[..., 1], -0.6, 0.6), span(e[..., 2], 0.1, 0.8)], -1
        )  # (B, EXTRA, 3)
        extra = torch.where(trap[:, None, None], anywhere, near)
        centers = torch.cat([wall, extra], 1)  # (B, K, 3)
        wall_radii = torch.full((B, WALL), c.wall_radius, dtype=dtype, device=device)
        radii = torch.cat([wall_radii, span(e[..., 3], *c.extra_radius)], 1)
        mask = torch.cat([trap[:, None].expand(B, WALL), e[..., 4] < 0.7], 1)
        free = torch.cat([self.body_points(q), goal[:, None]], 1)  # (B, S + 1, 3)
        room = torch.full_like(radii, float("inf"))
        radii, mask = fit_circles(centers, radii, mask, WALL, free, room, c)
        return q, self.compose(u, q, goal, Spheres(centers, radii, mask), shelf)


class PandaReachEnv(FabricEnv):
    """## Description

    A 7-dof Franka Emika Panda (``torchfabrics.robots.load_panda``) driven by a fixed fabric: base inertia,
    barriers on the 14 joint-limit margins, a posture term toward the "ready" pose (eq. 161-163), an attractor
    on the TCP (eq. 123-125), barriers between the 32 link spheres (they contain the real links' collision
    meshes, see ``torchfabrics.robots.panda_assets``) and up to 8 obstacle spheres, a self-collision barrier on
    180 sphere pairs, damping, speed control and a fixed repulsive potential on the
    limits, obstacles and sphere pairs. The agent only moves the attractor's target. In trap episodes
    (``trap_fraction`` = half) a wall of 3 x 2 spheres stands in a vertical plane through the base axis,
    with the start and the goal on either side of it: "target = goal" presses the arm into the wall's middle
    (greedy success ~20 % on traps, ~55 % overall); lifting the target over the wall first solves ~96 %.

    ## Action Space

    ``Box(-1, 1, (3,), float32)`` in the default ``action_mode="target"``:

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | target x offset: target_x = clip(goal_x + 0.5 a_0, -0.6, 1.0) | -1 | 1 | 0.5 m |
    | 1 | target y offset: target_y = clip(goal_y + 0.5 a_1, -1.0, 1.0) | -1 | 1 | 0.5 m |
    | 2 | target z offset: target_z = clip(goal_z + 0.5 a_2, 0.0, 1.2) | -1 | 1 | 0.5 m |

    a = 0 is the greedy policy. The attractor (eq. 124-125) has k = 5, a = 10, m = 2 / 0.3, a_m = 0.75.
    ``action_mode="target_gain"``: one more action, the attractor's gain: its potential times 4 ** a[-1] (input
    ``gain``; ``envs.core``).
    ``action_mode="potential"``: two more, the gain and the posture term's weight, its metric and forces times
    4 ** a[-1] (input ``posture``; ``presets.weighted``).
    ``action_mode="joint_target"``: ``Box(-1, 1, (7,))``, a configuration q* = mid + half a (the joint limits'
    middle and half range) that the same fabric's attractor pulls toward in joint space (the barriers unchanged).
    ``action_mode="acceleration"``: ``Box(-1, 1, (7,))``, joint accelerations qdd = 5 a rad/s^2, no fabric.
    ``"joint_pd"``: ``Box(-1, 1, (7,))``, the joint_target mode's q* tracked by qdd = 25 (q* - q) - 10 qd (saturated at
    5 rad/s^2), no fabric; ``"ee_delta"``: ``Box(-1, 1, (3,))``, a hand target x* = ee + 0.1 a (m) through damped least
    squares and the same law, no fabric (``envs.core``).
    Out-of-box actions are clipped and flagged in ``info["action_clipped"]``; NaN/inf or a wrong shape raise
    ValueError.

    ## Observation Space

    ``Box(-1, 1, (63,), float32)``:

    | Index | Observation | Scaling |
    |-------|-------------|---------|
    | 0-6 | joint angles q | 2 (q - lower) / (upper - lower) - 1 (the Panda's limits) |
    | 7-13 | joint velocities qd | tanh(qd / 1.5 rad/s) |
    | 14-16 | TCP position | (p - (0.2, 0, 0.6)) / (0.8, 1.0, 0.6) |
    | 17-19 | goal | same |
    | 20-22 | goal - TCP | / (1.6, 2.0, 1.2) |
    | 23-62 | 8 sphere slots: center x, y, z, radius, active | as the goal, radius / 0.12 m, 1; 0 if empty |

    Scene options (``RobotReachConfig``, m) append slot groups in this order, each slot holding its kind's
    ``Obstacles.features`` (positions as the goal, lengths and velocities scaled, a last 1; zeros when empty;
    static groups without the velocity columns); ``task.observation_names()`` names every entry:

    | Group | Option | Slots x features |
    |-------|--------|------------------|
    | table | ``table="plane"`` | 1 x 5: normal x, y, z, offset from the workspace center / 1.0 m, active |
    | table | ``table="box"`` | 1 x 13: center (3), half extents / 1.0 m (3), first two body axes (6), active |
    | shelf | ``shelf=True`` | (``shelf_levels`` + 4) x 13 boxes (boards bottom to top, sides, back), lengths / 0.5 m |
    | moving | ``moving=M`` | M x 8: center (3), radius / ``moving_radius[1]``, velocity / ``moving_speed``, active |
    | cloud | ``point_cloud=N`` | C N x 5 (x 8 with moving spheres: + velocity): point (3), radius (0), active |

    With ``point_cloud`` the spheres, shelf and moving groups are the true scene only (measured, not observed, not
    given to the fabric; the table stays exact; C cameras): obs_dim = 23 + 5 C N (8 C N) + the table's. E.g.
    ``table="box", shelf=True``: 63 + 13 + 78 = 154.

    ## Rewards

    r = -|tcp - goal| / 2.83 + 5 [success] - 5 [violation], in [-6, 5] (2.83 m = the workspace diagonal).

    ## Starting State

    At rest in the reaching pose ``start`` (TCP 0.52 m out, 0.36 m up) turned by joint 1, joints 2-7 within
    +-0.1 rad. Trap episodes: the wall's plane has a yaw in [-0.3, 0.3], its center 0.38-0.44 m from the base
    axis and 0.54-0.58 m high (spheres of radius 0.12 m, 0.2 m apart); joint 1 starts 0.75-0.95 rad to one side
    (turned further in steps of 0.05 rad, up to 0.5, until the link spheres are 2 cm clear of the wall: ~30 % of
    the starts), the goal lies 0.75-0.95 rad to the other, 0.45-0.6 m out, 0.2-0.4 m up. Open episodes: joint 1 in
    [-1.2, 1.2], the goal at a yaw in [-1.4, 1.4], 0.3-0.7 m out, 0.1-0.7 m up. Up to 2 random spheres
    (radius 0.05-0.12 m): near the segment from the TCP to the goal in open episodes, anywhere in front in trap
    episodes; they keep 0.15 m from the start's link-sphere centers, the goal, each other and the wall.

    Scene options: ``table`` (a plane or a 5 cm box top at z = ``table_height``, default 0: the base stands on it,
    its base spheres reach into it and count against no static obstacle, as in the fabric); ``shelf`` (a shelf of
    boxes facing the base at the goal's yaw, its front 0.42-0.52 m out, 0.7 x 0.35 x 1.0 m with 2 compartments,
    standing on the table; the goal 6-14 cm inside a compartment, 0.1 m from its boards; the start turned 1.1-1.7 rad
    away; no trap wall); ``moving`` spheres (radius 5-10 cm, speed uniform in [0, ``moving_speed`` = 0.3 m/s], a
    random direction, starting 0.15 m clear of the start's link spheres and of the goal, bouncing in the workspace
    box above the table: a velocity component that would carry a center out within the next step turns inward, so
    within a step each moves on the straight line the fabric predicts; obstacles pass through each other);
    ``point_cloud`` (N rays of each depth camera at ``camera`` (one position or C of them) looking at
    ``camera_target``, traced to the true surfaces, cropped to the workspace box, the table's points and the base
    filtered out, each point inflated so that a link sphere kept off the points is kept off the seen surface between
    them; recomputed every step with moving spheres; what no camera sees, the fabric does not avoid).

    ## Episode End

    Termination: success (TCP within 0.05 m of the goal for 5 consecutive steps), a violation (``collision``: a
    link sphere inside an obstacle or two spheres of a self-collision pair touching, that the robot could have
    avoided; ``joint_limit_violation``; both only in the baseline modes), or ``struck`` (a moving sphere reached the
    robot where it could not get away: the safe step reported it overrun, or the sphere approached faster than the
    arm's speed limit there, 1.5 rad/s x the point's distance from the base, or the arm was pinned at a joint
    limit; ``envs.core``). Truncation: 100 steps (5 s), or a frozen step
    (see ``PointMassEnv``).

    One step is 1 safe semi-implicit Euler step of dt = 0.05 s (see ``PointMassEnv``; any integrator and dt <= 0.1 s
    keep the guarantee). ``info`` as ``PointMassEnv`` (with ``struck``); ``min_clearance`` is the smallest signed
    surface distance between the link spheres and the true obstacles (exact shapes; the base's spheres against
    moving ones only) and between the spheres of the self-collision pairs (m): the link spheres cover the links, so
    it is a lower bound on the true body's clearance.

    ## Arguments

    ``gymnasium.make("torchfabrics/PandaReach-v0", action_mode="target", render_mode=None,
    dtype=torch.float32, device="cpu", **config)``; ``config`` overrides ``PandaReachConfig`` fields.
    ``reset(options=...)`` fixes ``goal`` (3,), ``q`` (7,), ``centers`` (K', 3) with ``radii`` (K',) (the sphere
    slots) or ``obstacles`` (obstacle sets filling the slot groups of their kinds, ``FabricTask.reset``).
    ``render()`` draws a 3-D view (every obstacle kind, goal, joint origins and TCP).

    ## Version History

    * v0: initial version.
    """

    task_class = PandaReachTask


class PandaReachVectorEnv(FabricVectorEnv):
    """The native batched ``PandaReachEnv``: one batched fabric evaluation per substep for all sub-envs."""

    task_class = PandaReachTask
