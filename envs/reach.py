"""torchfabrics/Reach-v0: any robot from its URDF reaching among sphere obstacles (incl. a sphere-wall trap), and
optionally a table, a shelf, moving spheres and a depth camera's point cloud."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from types import SimpleNamespace

import torch
from torch import Tensor

from torchfabrics import checks, tree
from torchfabrics.components import Boxes, Spheres
from torchfabrics.robots import Robot, load_robot

from .base import FabricEnv, FabricVectorEnv
from .rng import Draws
from .robot_reach import RobotBody, RobotReachConfig, RobotReachTask
from .scene import centered, fit_circles, gaps, smallest, span
from .state import Scene

ROWS, COLUMNS = 3, 2  # the trap wall's spheres in the vertical plane across the segment from the start's TCP
WALL = ROWS * COLUMNS  # obstacle slots 0..5
EXTRA = 2  # random spheres (slots 6..7)
CANDIDATES = 4  # configurations drawn per start and per goal (the first that fits is taken)
SHELF_CANDIDATES = 64  # goal configurations drawn per shelf scene (the first whose TCP fits a compartment is taken)


@dataclass(frozen=True)
class ReachConfig(RobotReachConfig):
    """Reach-v0 constants: the robot, ``RobotReachConfig``'s (m, s, rad) and the scene's, whose lengths (marked R)
    are in units of the robot's reach (``Robot.reach``: the Panda's is 0.762 m)."""

    urdf: str = "ur5_like"  # a URDF file, or the name of a shipped robot (torchfabrics.robots.SHIPPED)
    end_link: str = ""  # the TCP's link ("": the URDF's only leaf link)
    root_link: str = ""  # the base link ("": the URDF's root)
    package_dirs: tuple[str, ...] = ()  # package name -> folder for package:// mesh file names, given as a mapping
    # (as ``load_urdf``'s) or "NAME=FOLDER" strings (a shell's, a config file's); kept as sorted "NAME=FOLDER"
    hold: tuple[str, ...] = ()  # joints off the chain held at a value (not swept) for the fit, as a mapping
    # {"head_pan_joint": 0.0} or "NAME=VALUE" strings; kept as sorted "NAME=VALUE"
    leave_out: tuple[str, ...] = ()  # links whose geometry the fit leaves out (with what hangs off the chain below)
    spheres: str = ""  # a collision-spheres YAML ("": a shipped robot's; else fitted at the first make in a process)
    ready: tuple[float, ...] = ()  # the posture term's pose and the scenes' center (rad; (): the robot's)
    start_noise: float = 0.3  # rad: the start is ready + uniform noise in [-0.3, 0.3] per joint
    goal_noise: float = 1.0  # rad: the goal is the TCP at ready + uniform noise in [-1, 1] per joint
    trap_distance: float = 0.6  # R: a trap's goal lies at least this far from the start's TCP (if a draw does)
    wall_radius: float = 0.15  # R
    wall_spacing: float = 0.25  # R: between neighbouring wall sphere centers (holes narrower than a link sphere)
    wall_position: tuple[float, float] = (0.35, 0.5)  # the wall's center along the segment from the start's TCP
    extra_radius: tuple[float, float] = (0.06, 0.15)  # R
    clearance: float = 0.02  # R: the start's clearance from the obstacles and from itself
    gap: float = 0.2  # R: random spheres keep this from each other and from the wall
    shelf_size: tuple[float, float, float] = (1.0, 0.5, 1.2)  # R: width, depth, height (room for any arm's wrist)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_fields(
            positive=("wall_radius", "wall_spacing", "clearance"),
            non_negative=("start_noise", "goal_noise", "trap_distance", "gap"),
            ranges=("wall_position",),
            positive_ranges=("extra_radius",),
        )
        for name in ("urdf", "end_link", "root_link", "spheres"):
            if not isinstance(getattr(self, name), str):
                raise TypeError(f"{name} must be a str; got {getattr(self, name)!r}")
        if not self.urdf:
            raise ValueError("urdf must name a URDF file or a shipped robot")
        object.__setattr__(self, "package_dirs", _package_dirs(self.package_dirs))
        object.__setattr__(self, "hold", _hold(self.hold))
        if isinstance(self.leave_out, str) or not all(isinstance(v, str) and v for v in self.leave_out):
            raise ValueError(f"leave_out must be a list of link names; got {self.leave_out!r}")
        if self.ready:
            checks.check_numbers(self.ready, "ready")


def _package_dirs(value) -> tuple[str, ...]:
    """``package_dirs`` as sorted "NAME=FOLDER" strings, from a mapping name -> folder (str or PathLike), such strings
    or (name, folder) pairs."""
    if isinstance(value, Mapping):
        items = list(value.items())
    elif isinstance(value, str) or not isinstance(value, Sequence):
        items = None
    else:
        items = [tuple(v.split("=", 1)) if isinstance(v, str) and "=" in v else v for v in value]
    pair = lambda v: isinstance(v, tuple | list) and len(v) == 2 and isinstance(v[0], str) and bool(v[0])  # noqa: E731
    if items is None or not all(pair(v) and isinstance(v[1], str | PathLike) for v in items):
        expected = "{'NAME': 'FOLDER'} or 'NAME=FOLDER' strings"
        raise ValueError(f"package_dirs must map package names to folders ({expected}); got {value!r}")
    return tuple(sorted(f"{name}={folder}" for name, folder in items))


def _hold(value) -> tuple[str, ...]:
    """``hold`` as sorted "NAME=VALUE" strings, from a mapping joint name -> value, such strings or pairs."""
    items = None
    if isinstance(value, Mapping):
        items = list(value.items())
    elif isinstance(value, Sequence) and not isinstance(value, str):
        try:
            items = [(v.split("=", 1)[0], float(v.split("=", 1)[1])) if isinstance(v, str) else tuple(v) for v in value]
        except (IndexError, ValueError, TypeError):
            items = None
    number = lambda v: isinstance(v, int | float) and not isinstance(v, bool)  # noqa: E731
    if items is None or not all(len(v) == 2 and isinstance(v[0], str) and v[0] and number(v[1]) for v in items):
        expected = "{'NAME': 0.0} or 'NAME=VALUE' strings"
        raise ValueError(f"hold must map joint names to values ({expected}); got {value!r}")
    return tuple(sorted(f"{name}={float(v)!r}" for name, v in items))


def chain_extent(robot: Robot) -> float:
    """The largest distance (m) from the base of any joint origin or the TCP in any configuration (prismatic joints:
    within finite limits): the sum of the distances between consecutive ones, each the largest at ready or at its
    joint's limits (it depends on that joint only: constant for a revolute joint, convex for a prismatic one)."""
    ends = [torch.where(torch.isfinite(limit), limit, robot.ready) for limit in (robot.lower, robot.upper)]
    q = torch.stack([robot.ready, *ends])  # (3, n)
    points = torch.cat([robot.chain.frames(q)[:, :, :3, 3], robot.end_effector()(q).view(3, 1, 3)], 1)
    return float((points[:, 1:] - points[:, :-1]).norm(dim=-1).amax(0).sum())


def unit(v: Tensor) -> Tensor:
    """v (..., 3) over its length (zero vectors stay zero)."""
    return v / torch.linalg.vector_norm(v, dim=-1, keepdim=True).clamp_min(1e-12)


class ReachTask(RobotReachTask):
    """Any robot's reaching fabric task (see ``ReachEnv``)."""

    config_class = ReachConfig
    num_obstacles = WALL + EXTRA

    def load_robot(self) -> Robot:
        c = self.config
        dirs = dict(item.split("=", 1) for item in c.package_dirs) or None
        hold = {name: float(value) for name, value in (item.split("=", 1) for item in c.hold)} or None
        names = (c.end_link, c.root_link, c.spheres)
        options = {"package_dirs": dirs, "hold": hold, "leave_out": c.leave_out}
        return load_robot(c.urdf, *(name or None for name in names), ready=c.ready or None, **options)

    def workspace(self, robot: Robot) -> tuple[Tensor, Tensor, float]:
        """A cube about the base that holds every configuration's TCP (``chain_extent``)."""
        c, extent = self.config, chain_extent(robot)
        lo = torch.full((3,), -extent, dtype=torch.float64)
        return lo, -lo, robot.reach * max(c.wall_radius, c.extra_radius[1])

    @property
    def unit(self) -> float:
        """Scene lengths are in reaches (R): the robot's reach (m)."""
        return self.reach

    def setup(self) -> RobotBody:
        body = super().setup()
        n = body.robot.n
        extra = self.scene_draws()
        if self.config.shelf:
            extra = {"shelf": (SHELF_CANDIDATES, n + 2), **extra}
        self.draws = Draws(trap=(), start=(CANDIDATES, n), goal=(CANDIDATES, n), wall=(), extra=(EXTRA, 5), **extra)
        return body

    def table_clear(self, q: Tensor) -> Tensor:
        """(...) bool: configurations q (..., n) whose moving link spheres keep ``clearance`` R from the table (all
        True without one)."""
        if not self.config.table:
            return torch.ones(q.shape[:-1], dtype=torch.bool, device=q.device)
        flat = q.reshape(-1, self.n)
        table = self.table_set(flat.shape[0])
        return self.clear_of(flat, (table,), self.config.clearance * self.reach).view(q.shape[:-1])

    def shelf_around(self, u: Tensor, q: Tensor) -> tuple[Tensor, Boxes, Tensor]:
        """A goal in a shelf's compartment: per scene SHELF_CANDIDATES goal configurations (``goal_noise`` about
        ready, from u (B, C, n + 2)) and, around each TCP, a shelf that faces the hand (its center line along the
        horizontal direction from the third-last joint origin to the TCP), the TCP ``shelf_depth`` (u[..., n + 1])
        behind its front face and across it by u[..., n]. A candidate fits when its TCP's height lies in a compartment
        (``shelf_margin`` from the boards) and its configuration and the start ``q`` (B, n) keep ``clearance`` R from
        its shelf (the start's base spheres too) and the table and from themselves: a collision-free configuration
        reaches the goal. Returns the goal (B, 3), the shelf (its slots empty where no candidate fits: then the goal
        is the first candidate's TCP) and whether one fits (B,)."""
        c, R, n = self.config, self.reach, self.n
        B, C = u.shape[:2]
        W, H = c.shelf_size[0] * R, c.shelf_size[2] * R
        b, L, m = c.shelf_board * R, c.shelf_levels, c.shelf_margin * R
        room = (H - (L + 1) * b) / L
        configurations = self.candidates(u[..., :n], c.goal_noise)  # (B, C, n)
        flat = configurations.flatten(0, 1)
        tcp = self.end_effector(flat)  # (B C, 3)
        hand = tcp - self.robot.chain.frames(flat)[:, -3, :3, 3]  # (B C, 3): the hand's direction
        yaw = torch.atan2(hand[:, 1], hand[:, 0])
        height = tcp[:, 2] - self.shelf_floor() - b
        level = torch.floor(height / (room + b))
        within = height - level * (room + b)
        fits = (level >= 0) & (level < L) & (within >= m) & (within <= room - m)
        offset = (2 * u[..., n].flatten() - 1) * (0.5 * W - b - m)  # the TCP across the shelf's center line
        depth = span(u[..., n + 1].flatten(), c.shelf_depth[0] * R, c.shelf_depth[1] * R)
        cos, sin = yaw.cos(), yaw.sin()
        front = tcp[:, 0] * cos + tcp[:, 1] * sin - depth  # the front face's distance along the center line
        across = -tcp[:, 0] * sin + tcp[:, 1] * cos - offset  # the center line beside the base axis
        shelf = self.shelf_boxes(yaw, front, across)  # (B C, N)
        margin = c.clearance * R
        fits &= self.clear_of(flat, (shelf,), margin)
        start = self.body_points(q).repeat_interleave(C, 0)
        fits &= smallest(gaps((shelf,), start, self.sphere_radii)) >= margin
        fits = fits.view(B, C) & self.self_clear(configurations) & self.table_clear(configurations)
        pick = fits.to(torch.int8).argmax(-1)  # (B,): the first that fits (0 if none)
        rows, found = torch.arange(B, device=u.device), fits.any(-1)
        chosen = tree.take(shelf, rows * C + pick)
        chosen = tree.rebuild(chosen, mask=chosen.active & found[:, None])
        return tcp.view(B, C, 3)[rows, pick], chosen, found

    def candidates(self, u: Tensor, noise: float) -> Tensor:
        """Configurations (B, C, n): ready + noise (2 u - 1) for u (B, C, n), kept 1 % of the range inside finite
        limits."""
        lower, upper = self.lower, self.upper
        inset = torch.where(torch.isfinite(upper - lower), 0.01 * (upper - lower), 0.0)
        q = self.ready + noise * (2 * u - 1)
        return torch.maximum(torch.minimum(q, upper - inset), lower + inset)

    def self_clear(self, q: Tensor) -> Tensor:
        """(...) bool: configurations q (..., n) whose self-collision pairs keep ``clearance`` R apart."""
        flat = q.reshape(-1, self.n)
        if not len(self.body.pairs):
            return torch.ones(q.shape[:-1], dtype=torch.bool, device=q.device)
        gap = self.self_gap(self.body_points(flat)).amin(-1)
        return (gap >= self.config.clearance * self.reach).view(q.shape[:-1])

    def wall(self, ee: Tensor, goal: Tensor, u: Tensor) -> Tensor:
        """The trap wall's sphere centers (B, WALL, 3): ROWS x COLUMNS spheres in the vertical plane across the
        segment from ``ee`` (B, 3) to ``goal`` (B, 3) (rows along the plane's vertical, slots 0..COLUMNS-1: the
        middle row), centered ``wall_position`` (``u`` (B,)) along it."""
        c, d = self.config, unit(goal - ee)
        up = torch.zeros_like(d)
        up[:, 2] = 1.0
        across = torch.linalg.cross(d, up)
        across = unit(torch.where(torch.linalg.vector_norm(across, dim=-1, keepdim=True) > 0.1, across, up.roll(1, -1)))
        rise = torch.linalg.cross(across, d)  # (B, 3): the plane's vertical direction
        spacing = c.wall_spacing * self.reach
        rows = centered(ROWS, spacing, d)
        rows = rows[torch.argsort(rows.abs(), stable=True)].repeat_interleave(COLUMNS)  # (WALL,): the middle first
        columns = centered(COLUMNS, spacing, d).repeat(ROWS)
        center = ee + span(u[:, None], *c.wall_position) * (goal - ee)  # (B, 3)
        return center[:, None] + columns[:, None] * across[:, None] + rows[:, None] * rise[:, None]

    def sample(self, u) -> tuple[Tensor, Scene]:
        c, R, B = self.config, self.reach, u.trap.shape[0]
        dtype, device, rows = u.trap.dtype, u.trap.device, torch.arange(u.trap.shape[0], device=u.trap.device)
        trap = (u.trap < c.trap_fraction) & (not c.shelf)  # (B,): shelf scenes have no trap wall
        # the start: the first candidate clear of itself (and of the table), else ready
        starts = self.candidates(u.start, c.start_noise)  # (B, C, n)
        ok = self.self_clear(starts) & self.table_clear(starts)
        q = torch.where(ok.any(-1, keepdim=True), starts[rows, ok.to(torch.int8).argmax(-1)], self.ready)
        points, ee = self.kinematics(q)  # (B, S, 3), (B, 3)
        margin, smallest = float(self.sphere_radii.max()) + c.clearance * R, R * c.extra_radius[0]
        # the goal: the TCP of a candidate clear of itself (in a trap: far from the start's TCP, with room for the
        # wall's center sphere between them)
        configurations = self.candidates(u.goal, c.goal_noise)
        tcp = self.end_effector(configurations.flatten(0, 1)).view(B, CANDIDATES, 3)
        far = torch.linalg.vector_norm(tcp - ee[:, None], dim=-1) >= c.trap_distance * R  # (B, C)
        middle = ee[:, None] + span(u.wall[:, None, None], *c.wall_position) * (tcp - ee[:, None])  # (B, C, 3)
        roomy = torch.cdist(middle, points).amin(-1) - margin >= c.wall_radius * R  # (B, C)
        clear = self.self_clear(configurations) & self.table_clear(configurations)
        score = 2 * clear.long() + (far & roomy & trap[:, None]).long()
        goal = tcp[rows, score.argmax(-1)]  # (B, 3)
        shelf = None
        if c.shelf:
            shelf_goal, shelf, found = self.shelf_around(u.shelf, q)
            goal = torch.where(found[:, None], shelf_goal, goal)
        # the wall (trap scenes) and random spheres near the segment, shrunk to keep clear of the start and goal
        e = u.extra  # (B, EXTRA, 5)
        along = ee[:, None] + span(e[..., 0:1], 0.3, 0.7) * (goal - ee)[:, None]  # (B, EXTRA, 3)
        centers = torch.cat([self.wall(ee, goal, u.wall), along + 0.2 * R * (2 * e[..., 1:4] - 1)], 1)  # (B, K, 3)
        wall_radii = torch.full((B, WALL), c.wall_radius * R, dtype=dtype, device=device)
        radii = torch.cat([wall_radii, R * span(e[..., 3], *c.extra_radius)], 1)
        mask = torch.cat([trap[:, None].expand(B, WALL), e[..., 4] < 0.7], 1)
        free = torch.cat([points, goal[:, None]], 1)  # (B, S + 1, 3)
        near = torch.linalg.vector_norm(centers[:, :WALL, None] - free[:, None], dim=-1).amin(-1)  # (B, WALL)
        radii[:, :WALL] = torch.minimum(radii[:, :WALL], near - margin)  # the wall's spheres may overlap
        mask[:, :WALL] &= radii[:, :WALL] >= smallest
        room = torch.full_like(radii, float("inf"))
        fits = SimpleNamespace(free_margin=margin, gap=c.gap * R, extra_radius=(smallest,))
        radii, mask = fit_circles(centers, radii, mask, WALL, free, room, fits)
        return q, self.compose(u, q, goal, Spheres(centers, radii, mask), shelf)


class ReachEnv(FabricEnv):
    """## Description

    Any serial robot from its URDF (default: the shipped UR5-like arm, ``torchfabrics.robots.load_ur5_like``)
    driven by a fixed fabric, ``torchfabrics.presets.reaching_fabric`` scaled to the robot's reach: base inertia,
    barriers on its finite joint-limit margins, a posture term toward ``ready``, an attractor on the TCP, barriers
    between its collision spheres (a YAML, or fitted to its link geometry by ``fit_collision_spheres`` once per
    process) and up to 8 obstacle spheres, a self-collision barrier on its sphere pairs, damping, speed control
    and rest barriers. The agent only moves the attractor's target. Scenes are drawn around the ready pose, so
    they suit any robot: in trap episodes (``trap_fraction`` = half) a wall of 3 x 2 spheres stands in the
    vertical plane across the segment from the start's TCP to the goal (the UR5-like: greedy success ~27 % on
    the traps whose wall keeps its middle row, ~66 % overall).

    ## Action Space

    ``Box(-1, 1, (3,), float32)``: target = clip(goal + 0.5 a, workspace) (m); a = 0 is the greedy policy.
    ``action_mode="target_gain"``: one more action, the attractor's gain: its potential times 4 ** a[-1] (input
    ``gain``; ``envs.core``).
    ``action_mode="potential"``: two more, the gain and the posture term's weight, its metric and forces times
    4 ** a[-1] (input ``posture``; ``presets.weighted``).
    ``action_mode="joint_target"``: ``Box(-1, 1, (n,))``, a configuration q* = mid + half a (the joint limits'
    middle and half range) that the same fabric's attractor pulls toward in joint space (the barriers unchanged).
    ``action_mode="acceleration"``: ``Box(-1, 1, (n,))``, joint accelerations qdd = 5 a rad/s^2, no fabric.
    ``"joint_pd"``: ``Box(-1, 1, (n,))``, the joint_target mode's q* tracked by qdd = 25 (q* - q) - 10 qd (saturated at
    5 rad/s^2), no fabric; ``"ee_delta"``: ``Box(-1, 1, (3,))``, a tool target x* = ee + 0.1 a (m) through damped
    least squares and the same law, no fabric (``envs.core``).
    Out-of-box actions are clipped and flagged in ``info["action_clipped"]``; NaN/inf or a wrong shape raise.

    ## Observation Space

    ``Box(-1, 1, (2 n + 9 + 8 * 5,), float32)`` (the UR5-like: 61): joint angles 2 (q - lower) / (upper - lower) - 1
    (continuous joints: the angle wrapped to [-pi, pi) / pi), joint velocities tanh(qd / 1.5 rad/s), TCP, goal
    and goal - TCP in the workspace cube (the base +- ``chain_extent``, which holds every TCP), then 8 sphere
    slots (center, radius / the largest, active; 0 if empty). Scene options append the groups of
    ``PandaReachEnv``'s table (lengths / the cube's half side), shelf (lengths / half its largest size), moving and
    cloud, in that order, with the same features (``task.observation_names()``).

    ## Rewards

    r = -|tcp - goal| / (the cube's diagonal) + 5 [success] - 5 [violation], in [-6, 5].

    ## Starting State

    At rest at ready + uniform noise in [-0.3, 0.3] rad per joint (the first of 4 draws whose self-collision
    pairs keep 2 % of the reach apart, else ready). The goal is the TCP of ready + noise in [-1, 1] rad (the first
    of 4 draws clear of itself; in a trap also 0.6 reaches from the start's TCP, with room for the wall between).
    The wall (trap episodes, spheres of 0.15 reaches, 0.25 apart) stands 35-50 % along the segment; up to 2 random
    spheres (0.06-0.15 reaches) near the segment; every sphere keeps clear of the start's link spheres (2 % of the
    reach) and of the goal, else shrinks or goes.

    Scene options as ``PandaReachEnv``'s, lengths in reaches (R) and speeds in R/s, with these differences:
    ``table_height`` defaults to 0 or 3 % R below the lowest sphere joint 1 moves, whichever is lower (the UR5-like's
    shoulder spheres reach 2 cm below its base's origin: its table lies at -0.042 m); the shelf (1.0 x 0.5 x 1.2 R,
    2 compartments) is built around the goal: of 64 goal configurations the first whose TCP's height lies in a
    compartment (0.1 R from its boards), with the shelf facing its hand (the TCP 6-14 % R behind the front face) and
    the configuration and the start 2 % R clear of the shelf, the table and themselves (a collision-free
    configuration reaches every shelf goal; the UR5-like: 98 % of the scenes, the rest have no shelf).

    ## Episode End

    Termination: success (TCP within 0.05 m of the goal for 5 consecutive steps), a violation (a link sphere
    inside an obstacle, a self-collision pair touching, a joint limit crossed; only in the baseline modes) or
    ``struck`` (see ``PandaReachEnv``). Truncation: 100 steps (5 s) or a frozen step. One step: 1 safe semi-implicit
    Euler step of dt = 0.05 s; ``info`` as ``PandaReachEnv``'s.

    ## Arguments

    ``gymnasium.make("torchfabrics/Reach-v0", urdf="ur5_like", end_link="", action_mode="target",
    render_mode=None, dtype=torch.float32, device="cpu", **config)``: ``urdf`` a URDF file or a shipped robot's
    name, ``end_link`` its TCP link; ``config`` overrides ``ReachConfig`` fields (``spheres``: a YAML of
    ``python -m torchfabrics.robots.urdf_spheres``, so that no process fits them). ``reset(options=...)`` fixes
    ``goal`` (3,), ``q`` (n,), ``centers`` (K', 3) with ``radii`` (K',) or ``obstacles`` (obstacle sets).

    ## Version History

    * v0: initial version.
    """

    task_class = ReachTask


class ReachVectorEnv(FabricVectorEnv):
    """The native batched ``ReachEnv``: one batched fabric evaluation per substep for all sub-envs."""

    task_class = ReachTask
