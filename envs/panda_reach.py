"""torchfabrics/PandaReach-v0: a 7-dof Franka Panda reaching among sphere obstacles (incl. a sphere-wall trap)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from torchfabrics import checks
from torchfabrics.robots import Robot, load_panda

from .base import FabricEnv, FabricVectorEnv
from .rng import Draws
from .robot_reach import RobotReachConfig, RobotReachTask
from .scene import centered, fit_circles, span, sphere_gaps
from .state import Scene

ROWS, COLUMNS = 3, 2  # the trap wall's spheres in a vertical plane through the base axis
WALL = ROWS * COLUMNS  # obstacle slots 0..5
EXTRA = 2  # random spheres (slots 6..7)
TURN_STEP, TURN_STEPS = 0.05, 10  # rad: trap starts turn from the wall in up to 10 steps of 0.05 (see turn_from)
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

    def workspace(self, robot: Robot) -> tuple[Tensor, Tensor, float]:
        c = self.config
        lo, hi = (torch.tensor(v, dtype=torch.float64) for v in (c.workspace_lo, c.workspace_hi))
        return lo, hi, max(c.wall_radius, c.extra_radius[1])

    def turn_from(self, q: Tensor, wall: Tensor, turn: Tensor, side: Tensor) -> Tensor:
        """Starts ``q`` (B, 7) whose link spheres come within ``wall_clearance`` of the ``wall`` spheres (B, WALL, 3)
        turned further away by joint 1 (by ``side`` (B,) x TURN_STEP, up to TURN_STEPS times), where ``turn`` (B,):
        the spheres cover the real links (up to 3.4 cm past them), and the forearm of a start 0.75 rad from the wall
        can reach into it."""
        c, steps = self.config, torch.arange(TURN_STEPS + 1, dtype=q.dtype, device=q.device)
        angle = side[:, None] * TURN_STEP * steps  # (B, T): joint 1 turns the whole arm about the base z axis
        cos, sin = angle.cos()[..., None], angle.sin()[..., None]  # (B, T, 1)
        x, y, z = self.body_points(q)[:, None].unbind(-1)  # (B, 1, S) each
        turned = torch.stack([cos * x - sin * y, sin * x + cos * y, z.expand_as(cos * x)], -1)  # (B, T, S, 3)
        B, T, S = turned.shape[:3]
        radii = torch.full(wall.shape[:2], c.wall_radius, dtype=q.dtype, device=q.device)
        everywhere = torch.ones_like(radii, dtype=torch.bool)
        gap = sphere_gaps(turned.flatten(1, 2), wall, radii, everywhere, self.sphere_radii.repeat(T))  # (B, T S, W)
        clear = gap.view(B, T, -1).amin(-1) >= c.wall_clearance  # (B, T)
        first = torch.where(clear.any(-1), clear.to(torch.int8).argmax(-1), T - 1)  # the first clear turn
        q = q.clone()
        q[:, 0] += torch.where(turn, angle.gather(1, first[:, None])[:, 0], torch.zeros_like(q[:, 0]))
        return q

    def sample(self, u) -> tuple[Tensor, Scene]:
        c, B = self.config, u.trap.shape[0]
        dtype, device = u.trap.dtype, u.trap.device
        trap = u.trap < c.trap_fraction  # (B,)
        side = torch.where(u.side < 0.5, -1.0, 1.0).to(dtype)  # (B,): the start's side of the wall
        wall_yaw = span(u.wall_yaw, -c.wall_yaw, c.wall_yaw)
        # trap: start and goal on either side of the wall; open: anywhere in front
        start_yaw = torch.where(trap, wall_yaw + side * span(u.start_yaw, *c.trap_yaw), span(u.start_yaw, -1.2, 1.2))
        goal_yaw = torch.where(trap, wall_yaw - side * span(u.goal_yaw, *c.trap_yaw), span(u.goal_yaw, -1.4, 1.4))
        goal_rho = torch.where(trap, span(u.goal_distance, *c.goal_distance), span(u.goal_distance, 0.3, 0.7))
        goal_z = torch.where(trap, span(u.goal_height, *c.goal_height), span(u.goal_height, 0.1, 0.7))
        goal = torch.stack([goal_rho * goal_yaw.cos(), goal_rho * goal_yaw.sin(), goal_z], -1)  # (B, 3)
        start = torch.as_tensor(c.start, dtype=dtype, device=device)
        q = torch.cat([start_yaw[:, None], start[1:] + c.start_noise * (2 * u.start_noise - 1)], -1)  # (B, 7)
        # the trap wall: ROWS x COLUMNS spheres in the vertical plane at wall_yaw
        rho, z = span(u.wall_distance, *c.wall_distance), span(u.wall_height, *c.wall_height)
        rhos = rho[:, None] + centered(COLUMNS, c.wall_spacing, rho).repeat_interleave(ROWS)  # (B, WALL): by column
        zs = z[:, None] + centered(ROWS, c.wall_spacing, rho).repeat(COLUMNS)
        direction = torch.stack([wall_yaw.cos(), wall_yaw.sin()], -1)  # (B, 2)
        wall = torch.cat([rhos[..., None] * direction[:, None], zs[..., None]], -1)  # (B, WALL, 3)
        q = self.turn_from(q, wall, trap, side)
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
        return q, Scene(goal, centers, radii, mask)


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

    ``Box(-1, 1, (3,), float32)`` in the default ``action_mode="potential"``:

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | target x offset: target_x = clip(goal_x + 0.5 a_0, -0.6, 1.0) | -1 | 1 | 0.5 m |
    | 1 | target y offset: target_y = clip(goal_y + 0.5 a_1, -1.0, 1.0) | -1 | 1 | 0.5 m |
    | 2 | target z offset: target_z = clip(goal_z + 0.5 a_2, 0.0, 1.2) | -1 | 1 | 0.5 m |

    a = 0 is the greedy policy. The attractor (eq. 124-125) has k = 5, a = 10, m = 2 / 0.3, a_m = 0.75.
    ``action_mode="acceleration"``: ``Box(-1, 1, (7,))``, joint accelerations qdd = 5 a rad/s^2, no fabric.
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

    ## Episode End

    Termination: success (TCP within 0.05 m of the goal for 5 consecutive steps) or a violation (a link sphere
    inside an obstacle, two spheres of a self-collision pair touching, or a joint limit crossed; only in
    acceleration mode). Truncation: 100 steps (5 s).

    One step is 1 safe semi-implicit Euler step of dt = 0.05 s (see ``PointMassEnv``; any integrator and dt <= 0.1 s
    keep the guarantee). ``info`` as ``PointMassEnv``; ``min_clearance`` is the smallest surface distance
    between link spheres and obstacles and between the spheres of the self-collision pairs (m).

    ## Arguments

    ``gymnasium.make("torchfabrics/PandaReach-v0", action_mode="potential", render_mode=None,
    dtype=torch.float32, device="cpu", **config)``; ``config`` overrides ``PandaReachConfig`` fields.
    ``reset(options=...)`` fixes ``goal`` (3,), ``q`` (7,), ``centers`` (K', 3) with ``radii`` (K',).
    ``render()`` draws a 3-D view (obstacles, goal, joint origins and TCP).

    ## Version History

    * v0: initial version.
    """

    task_class = PandaReachTask


class PandaReachVectorEnv(FabricVectorEnv):
    """The native batched ``PandaReachEnv``: one batched fabric evaluation per substep for all sub-envs."""

    task_class = PandaReachTask
