"""The robot-reaching task every arm env shares: a ``Robot`` with collision spheres on ``presets.reaching_fabric``,
measured by its link spheres against the obstacles and its self-collision pairs. Its envs set the robot
(``load_robot``), the target box (``workspace``) and the scene sampler (``sample``): PandaReach-v0 (the Panda and
its wall traps) and Reach-v0 (any URDF, scenes drawn around its ready pose).

Scene options (``RobotReachConfig``; all off by default: today's scenes, lengths in the env's scene unit, m for the
Panda and reaches R for Reach-v0): a ``table`` under the workspace (the robot's base stands on it: its base spheres
are fixed, so neither the fabric nor the clearance counts them against static sets), a ``shelf`` of boxes whose
compartments hold the goals, ``moving`` spheres crossing the workspace (bouncing off its box) and the
``point_cloud`` of one or several depth cameras in place of the exact shapes (but the table's: the robot's work cell
is known, the cloud holds what is on it). The slot groups, in observation order (``scene_layout``): spheres, table,
shelf, moving, cloud (those present).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import torch
from torch import Tensor

from torchfabrics import checks, tree
from torchfabrics.components import Boxes, Planes, Points, Spheres
from torchfabrics.fabric import Fabric
from torchfabrics.maps import Identity, TaskMap
from torchfabrics.presets import ReachingFabric, reaching_fabric
from torchfabrics.robots import Robot
from torchfabrics.robots.collision import surface_samples

from .config import TaskConfig, preset_config
from .core import Body, FabricTask
from .scene import (
    Slots,
    capture,
    fill,
    gaps,
    smallest,
    smallest_over_slots,
    smallest_per_point,
    span,
    sphere_gap,
    visible,
    yaw_rotations,
)
from .state import Scene

TABLES = ("", "plane", "box")
SELF_FILTER = 0.01  # U: cloud points within the base's spheres + this are the robot's own (filtered out)
TABLE_GAP = 0.03  # U: the default table top lies this far below the lowest sphere joint 1 moves (if below 0)
CAPTURE_ITERATIONS = 32  # sphere-tracing steps per ray (measured: 99.4 % of the rays agree with 256 steps)
CAPTURE_TOLERANCE = 1e-3  # m: a ray ending this near a surface hit it
MOVING_CANDIDATES = 4  # positions drawn per moving sphere (the first clear of the start and the goal is taken)
SURFACE_SAMPLES, SURFACE_SPACING = 3000, 0.005  # per link, and at least one per 5 mm x 5 mm (the true body)


@dataclass(frozen=True)
class RobotReachConfig(TaskConfig):
    """The constants of every robot-reaching task (m, s, rad): its step, actions, observations, success and fabric
    (``presets.ReachingFabric``'s fields, for a robot of the Panda's size: the fabric scales them to the robot)."""

    dt: float = 0.05  # integrator step: any dt <= MAX_DT keeps the guarantee (safe steps); smaller is more accurate
    substeps: int = 1
    target_scale: float = 0.5  # target = goal + 0.5 a (m)
    accel_scale: float = 5.0  # acceleration mode: qdd = 5 a (rad/s^2); the PD baselines' bound
    speed_scale: float = 1.5  # observed velocity tanh(qd / 1.5 rad/s)
    success_radius: float = 0.05
    base_inertia: float = 0.1
    posture_weight: float = 0.2  # lam of eq. 163, toward the ready pose
    attractor_gain: float = 5.0  # k of eq. 124
    barrier_lam: float = 0.01  # sphere and self-collision metrics (x in units of the summed radii: ReachingFabric)
    damping_minimum: float = 1.0  # eq. 118's B_underbar (paper 0.01), as the other envs
    damping_rate: float = 5.0
    damping_radius: float = 0.15
    speed: float = 1.5  # joint-space speed control (rad/s)
    rest_barrier: float = 0.01  # a1 of presets.rest on limits, obstacles, self pairs (0: the default RestPotential)
    max_episode_steps: int = 100
    # scene options (lengths in the scene unit U: m for PandaReach-v0, reaches R for Reach-v0; speeds U/s)
    table: str = ""  # "": none; "plane": a Planes half-space z >= table_height; "box": a Boxes top, table_thickness
    table_height: float | None = None  # U: the table top's z; None: 0, or just below the lowest sphere joint 1 moves
    table_thickness: float = 0.05  # U: the box top's thickness
    shelf: bool = False  # a shelf of boxes on the table (or at z = 0) whose compartments hold the goals (no traps)
    shelf_levels: int = 2  # compartments, stacked
    shelf_size: tuple[float, float, float] = (0.7, 0.35, 1.0)  # U: width, depth, height (outer)
    shelf_board: float = 0.02  # U: board thickness
    shelf_distance: tuple[float, float] = (0.42, 0.52)  # U: the front face's distance from the base axis
    shelf_depth: tuple[float, float] = (0.06, 0.14)  # U: the goal behind the front face
    shelf_margin: float = 0.1  # U: the goal keeps this from the boards (vertically and sideways)
    moving: int = 0  # moving spheres (slots); they cross the workspace box, bouncing off its walls
    moving_speed: float = 0.3  # U/s: the largest speed (each sphere's is uniform in [0, moving_speed])
    moving_radius: tuple[float, float] = (0.05, 0.1)  # U
    moving_clearance: float = 0.15  # U: a moving sphere starts this clear of the start's link spheres and the goal
    point_cloud: int = 0  # > 0: the fabric and the agent see this many points per camera instead of the shapes
    camera: tuple = (-0.5, 0.0, 1.3)  # U: the depth camera's position (x, y, z), or several ((x, y, z), ...)
    camera_target: tuple[float, float, float] = (0.5, 0.0, 0.3)  # U: where every camera looks
    camera_fov: float = 0.7  # rad: the half-angle of each camera's cone of rays

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_fields(
            positive=("base_inertia", "posture_weight", "attractor_gain", "barrier_lam", "damping_minimum", "speed")
            + ("damping_rate", "table_thickness", "shelf_board", "moving_clearance"),
            non_negative=("rest_barrier", "damping_radius", "moving_speed", "shelf_margin"),
            ranges=("shelf_distance", "shelf_depth"),
            positive_ranges=("moving_radius",),
        )
        if not isinstance(self.table, str) or self.table not in TABLES:
            raise ValueError(f"table must be one of {list(TABLES)} ('' for none); got {self.table!r}")
        if self.table_height is not None:
            checks.check_real(self.table_height, "table_height")
        if not isinstance(self.shelf, bool):
            raise TypeError(f"shelf must be a bool; got {self.shelf!r} ({type(self.shelf).__name__})")
        levels = checks.check_int(self.shelf_levels, "shelf_levels", 1)
        width, depth, height = checks.check_numbers(self.shelf_size, "shelf_size", 3, low=0.0, open_low=True)
        board = self.shelf_board
        if 2 * board >= min(width, depth) or (levels + 1) * board >= height:
            raise ValueError(
                f"shelf_board ({board}) leaves no room in shelf_size {self.shelf_size} with shelf_levels {levels}"
            )
        room = (height - (levels + 1) * board) / levels
        if 2 * self.shelf_margin >= min(room, width - 2 * board):
            raise ValueError(
                f"shelf_margin ({self.shelf_margin}) leaves no room for a goal in a compartment "
                f"({room:.3g} high, {width - 2 * board:.3g} wide)"
            )
        if self.shelf_depth[1] >= depth - board:
            raise ValueError(
                f"shelf_depth {self.shelf_depth} must end before the back board (depth {depth} - board {board})"
            )
        checks.check_int(self.moving, "moving", 0)
        checks.check_int(self.point_cloud, "point_cloud", 0)
        target = checks.check_numbers(self.camera_target, "camera_target", 3)
        for i, camera in enumerate(self.cameras):
            name = "camera" if camera is self.camera else f"camera[{i}]"
            if checks.check_numbers(camera, name, 3) == target and self.point_cloud:
                raise ValueError(f"{name} and camera_target must differ")
        if not 0.0 < checks.check_real(self.camera_fov, "camera_fov") < 1.5:
            raise ValueError(f"camera_fov must be in (0, 1.5) rad; got {self.camera_fov}")

    @property
    def cameras(self) -> tuple:
        """The camera positions: ``camera`` if it is one (x, y, z), else each of its positions."""
        nested = isinstance(self.camera, tuple | list) and all(isinstance(c, tuple | list) for c in self.camera)
        return tuple(self.camera) if nested and self.camera else (self.camera,)


@dataclass(frozen=True)
class RobotBody(Body):
    """The robot and its maps, shared by the fabric and the measurements."""

    robot: Robot
    points_map: TaskMap  # the link-sphere centers (B, 3 S), shared by the obstacle and self-collision groups
    ee_map: TaskMap  # the TCP (B, 3)
    measured_map: TaskMap  # the sphere centers and the TCP in one map (B, 3 (S + 1)), for the measurements
    ready: Tensor  # (n,) the posture term's pose
    sphere_radii: Tensor  # (S,) m
    pairs: Tensor  # (C, 2) int64: the self-collision sphere pairs
    continuous: Tensor | None  # (n,) bool: joints without finite limits (observed as wrapped angles); None: none
    reach: float  # m: the robot's size (``Robot.reach``)
    fixed: Tensor | None  # (S,) bool: link spheres on the base (no joint moves them); None: none


class RobotReachTask(FabricTask):
    """A robot reaching among K sphere obstacles (``RobotReachConfig``); subclasses implement ``load_robot``,
    ``workspace`` and ``sample`` and set ``num_obstacles`` and ``draws``."""

    config_class = RobotReachConfig
    dim = 3
    body: RobotBody

    def load_robot(self) -> Robot:
        """The robot, with collision spheres, from ``self.config``."""
        raise NotImplementedError

    def workspace(self, robot: Robot) -> tuple[Tensor, Tensor, float]:
        """The target box (lo (3,), hi (3,)) and the obstacle radius that observes as 1 (m), float64."""
        raise NotImplementedError

    def setup(self) -> RobotBody:
        kw = {"dtype": self.dtype, "device": self.device}
        robot = self.load_robot()
        lo, hi, max_radius = self.workspace(robot)
        spheres, continuous = robot.spheres, ~torch.isfinite(robot.upper - robot.lower)
        offsets = torch.cat([spheres.centers, torch.zeros(1, 3, dtype=spheres.centers.dtype)])  # (S + 1, 3): + TCP
        points_map = robot.collision_points()
        frames = getattr(points_map, "frames", None)
        fixed = None if frames is None or not bool((frames == 0).any()) else (frames == 0).to(self.device)
        return RobotBody(
            lower=robot.lower.to(**kw),
            upper=robot.upper.to(**kw),
            workspace_lo=lo.to(**kw),
            workspace_hi=hi.to(**kw),
            max_radius=max_radius,
            robot=robot,
            points_map=points_map,
            ee_map=robot.end_effector(),
            measured_map=robot.points([*spheres.links, robot.end_link], offsets),
            ready=robot.ready.to(**kw),
            sphere_radii=robot.sphere_radii.to(**kw),
            pairs=robot.self_collision_pairs.to(self.device),
            continuous=continuous.to(self.device) if bool(continuous.any()) else None,
            reach=robot.reach,
            fixed=fixed,
        )

    @property
    def robot(self) -> Robot:
        return self.body.robot

    @property
    def reach(self) -> float:
        """The robot's size (m, ``Robot.reach``)."""
        return self.body.reach

    @property
    def ready(self) -> Tensor:
        """(n,) the posture term's pose."""
        return self.body.ready

    @property
    def sphere_radii(self) -> Tensor:
        """(S,) the link spheres' radii (m)."""
        return self.body.sphere_radii

    # scenes ----------------------------------------------------------------------------------------------------
    @property
    def unit(self) -> float:
        """The scene unit U (m) of the config's scene lengths: 1 (m); Reach-v0: the robot's reach."""
        return 1.0

    @cached_property
    def table_top(self) -> float:
        """The table top's z (m): ``table_height`` U, or by default 0 or ``TABLE_GAP`` U below the lowest point of
        the spheres that joint 1 alone moves (frame 1) at ready, whichever is lower (a robot whose shoulder spheres
        reach below its base's origin still stands on the table; the base's own spheres, frame 0, may reach into
        it: no joint moves them, so they count against no static set)."""
        c = self.config
        if c.table_height is not None:
            return c.table_height * self.unit
        frames = getattr(self.body.points_map, "frames", None)
        if frames is None:
            return 0.0
        points = self.body_points(self.ready[None])[0]  # (S, 3)
        first = (frames == 1).to(points.device)
        if not bool(first.any()):
            return 0.0
        lowest = float((points[:, 2] - self.sphere_radii)[first].min())
        return min(0.0, lowest - TABLE_GAP * self.unit)

    def scene_layout(self) -> tuple[Slots, ...]:
        """The slot groups (module docstring), each only if its option is on: ``spheres`` (``num_obstacles`` static
        spheres, radius / ``max_radius``), ``table`` (1 plane or box, lengths / the largest half extent of the
        workspace), ``shelf`` (``shelf_levels`` + 4 boxes, lengths / half the shelf's largest size), ``moving``
        (``moving`` spheres, radius / the largest radius, velocity / ``moving_speed``; they bounce in the workspace
        box above the table) and ``cloud`` (``point_cloud`` points, sensed: then the other groups but the table are
        the true scene, measured only; the table, the robot's known work cell, stays exact)."""
        c, U, b = self.config, self.unit, self.body
        role = "true" if c.point_cloud else "both"
        half = 0.5 * (b.workspace_hi - b.workspace_lo)
        groups = [Slots("spheres", Spheres, self.num_obstacles, role=role, scale=b.max_radius)]
        if c.table == "plane":
            groups.append(Slots("table", Planes, 1, scale=float(half.max())))
        elif c.table == "box":
            groups.append(Slots("table", Boxes, 1, scale=float(half.max())))
        if c.shelf:
            groups.append(Slots("shelf", Boxes, c.shelf_levels + 4, role=role, scale=0.5 * max(c.shelf_size) * U))
        speed = max(c.moving_speed * U, 1e-6)
        if c.moving:
            lo = b.workspace_lo.tolist()
            if c.table:
                lo[2] = max(lo[2], self.table_top)
            hi = b.workspace_hi.tolist()
            groups.append(
                Slots("moving", Spheres, c.moving, True, role, c.moving_radius[1] * U, speed, tuple(lo), tuple(hi))
            )
        if c.point_cloud:
            count = c.point_cloud * len(c.cameras)
            groups.append(Slots("cloud", Points, count, bool(c.moving), "sensed", 1.0, speed))
        return tuple(groups)

    def scene_draws(self) -> dict:
        """The ``Draws`` shapes the scene options add (appended after the env's own: its scenes keep their numbers)."""
        c, draws = self.config, {}
        if c.moving:
            draws["moving"] = (c.moving, 3 * MOVING_CANDIDATES + 4)
        return draws

    def table_set(self, batch: int) -> Planes | Boxes | None:
        """The table (1 slot) for ``batch`` scenes, or None without one: the plane z >= top, or a box top
        ``table_thickness`` thick covering the workspace box's x-y extent."""
        c, b, kw = self.config, self.body, {"dtype": self.dtype, "device": self.device}
        top, mask = self.table_top, torch.ones(batch, 1, dtype=torch.bool, device=self.device)
        if c.table == "plane":
            normals = torch.tensor([0.0, 0.0, 1.0], **kw).expand(batch, 1, 3)
            return Planes(normals.contiguous(), torch.full((batch, 1), top, **kw), mask)
        if c.table == "box":
            thick = c.table_thickness * self.unit
            mid, half = 0.5 * (b.workspace_hi + b.workspace_lo), 0.5 * (b.workspace_hi - b.workspace_lo)
            center = torch.stack([mid[0], mid[1], torch.tensor(top - 0.5 * thick, **kw)]).expand(batch, 1, 3)
            extent = torch.stack([half[0], half[1], torch.tensor(0.5 * thick, **kw)]).expand(batch, 1, 3)
            eye = torch.eye(3, **kw).expand(batch, 1, 3, 3)
            return Boxes(center.contiguous(), extent.contiguous(), eye.contiguous(), mask)
        return None

    def shelf_floor(self) -> float:
        """The z (m) the shelf stands on: the table top, or 0 (the base's height) without a table."""
        return self.table_top if self.config.table else 0.0

    def shelf_boxes(self, yaw: Tensor, front: Tensor, across: Tensor | None = None) -> Boxes:
        """The shelf (B, shelf_levels + 4 boxes) standing on ``shelf_floor``, facing the base: its center line at
        ``yaw`` (B,) (``across`` (B,) m beside the base axis; None: through it), its open front face ``front`` (B,)
        (m) from the base along it; boards 0..L (bottom to top), the two sides, the back. Shelf frame: x along the
        center line away from the base, y across, z up."""
        c, U = self.config, self.unit
        W, D, H = (v * U for v in c.shelf_size)
        b, L = c.shelf_board * U, c.shelf_levels
        room = (H - (L + 1) * b) / L
        rows = [((0.5 * D, 0.0, 0.5 * b + k * (room + b)), (0.5 * D, 0.5 * W, 0.5 * b)) for k in range(L + 1)]
        rows += [((0.5 * D, side * (0.5 * W - 0.5 * b), 0.5 * H), (0.5 * D, 0.5 * b, 0.5 * H)) for side in (-1, 1)]
        rows.append(((D - 0.5 * b, 0.0, 0.5 * H), (0.5 * b, 0.5 * W, 0.5 * H)))
        kw = {"dtype": yaw.dtype, "device": yaw.device}
        local = torch.tensor([r[0] for r in rows], **kw)  # (N, 3) in the shelf frame, from the front's center
        half = torch.tensor([r[1] for r in rows], **kw)
        B, N = yaw.shape[0], len(rows)
        R = yaw_rotations(yaw)  # (B, 3, 3)
        side = torch.zeros_like(yaw) if across is None else across
        x, y = front * yaw.cos() - side * yaw.sin(), front * yaw.sin() + side * yaw.cos()
        origin = torch.stack([x, y, torch.full_like(yaw, self.shelf_floor())], -1)
        centers = origin[:, None] + (R[:, None] @ local[None, :, :, None])[..., 0]  # (B, N, 3)
        rotations = R[:, None].expand(B, N, 3, 3).contiguous()
        mask = torch.ones(B, N, dtype=torch.bool, device=yaw.device)
        return Boxes(centers, half.expand(B, N, 3).contiguous(), rotations, mask)

    def shelf_goal(self, yaw: Tensor, front: Tensor, u: Tensor) -> Tensor:
        """A goal (B, 3) in a compartment of ``shelf_boxes(yaw, front)`` from uniform numbers u (B, 4): the
        compartment, the height in it and the offset across (both ``shelf_margin`` from its boards) and the depth
        behind the front face (``shelf_depth``)."""
        c, U = self.config, self.unit
        W, H, b, L, m = c.shelf_size[0] * U, c.shelf_size[2] * U, c.shelf_board * U, c.shelf_levels, c.shelf_margin * U
        room = (H - (L + 1) * b) / L
        level = (u[:, 0] * L).floor().clamp(max=L - 1)
        z = self.shelf_floor() + b + level * (room + b) + m + u[:, 1] * (room - 2 * m)
        across = (2 * u[:, 2] - 1) * (0.5 * W - b - m)
        x = front + span(u[:, 3], c.shelf_depth[0] * U, c.shelf_depth[1] * U)
        cos, sin = yaw.cos(), yaw.sin()
        return torch.stack([x * cos - across * sin, x * sin + across * cos, z], -1)

    def moving_spheres(self, u: Tensor, points: Tensor, goal: Tensor) -> Spheres:
        """The moving spheres (B, M) from uniform numbers u (B, M, 3 C + 4): per sphere C candidate centers in the
        moving group's box (the first ``moving_clearance`` U clear of the start's link spheres ``points`` (B, S, 3)
        and of the ``goal`` (B, 3) is taken; none: the slot stays empty), a direction, a speed in [0, moving_speed]
        and a radius in ``moving_radius``."""
        c, U = self.config, self.unit
        group = next(g for g in self.layout if g.name == "moving")
        lo, hi = (torch.tensor(v, dtype=u.dtype, device=u.device) for v in (group.lo, group.hi))
        B, M, C = u.shape[0], u.shape[1], MOVING_CANDIDATES
        radius = span(u[..., -1], c.moving_radius[0] * U, c.moving_radius[1] * U)  # (B, M)
        centers = span(u[..., : 3 * C].reshape(B, M, C, 3), lo, hi)  # (B, M, C, 3)
        body = gaps((Spheres(centers.flatten(1, 2), radius.repeat_interleave(C, 1)),), points, self.sphere_radii)
        to_goal = torch.linalg.vector_norm(centers - goal[:, None, None], dim=-1) - radius[..., None]  # (B, M, C)
        clear = torch.minimum(body.amin(1).view(B, M, C), to_goal) >= c.moving_clearance * U
        first = clear.to(torch.int8).argmax(-1)  # (B, M)
        center = torch.take_along_dim(centers, first[..., None, None], 2)[:, :, 0]  # (B, M, 3)
        z, phi = 2 * u[..., 3 * C] - 1, 2 * math.pi * u[..., 3 * C + 1]
        ring = torch.sqrt((1 - z * z).clamp_min(0))
        direction = torch.stack([ring * phi.cos(), ring * phi.sin(), z], -1)
        speed = c.moving_speed * U * u[..., 3 * C + 2]
        return Spheres(center, radius, clear.any(-1), speed[..., None] * direction)

    def compose(self, u, q: Tensor, goal: Tensor, spheres: Spheres, shelf: Boxes | None = None) -> Scene:
        """The scene in layout order from the env's ``spheres`` and ``shelf`` and the generic groups (table, moving
        spheres about the start ``q`` and the ``goal``, an empty cloud that ``sense`` fills)."""
        B, sets = q.shape[0], []
        for g in self.layout:
            if g.name == "spheres":
                sets.append(spheres)
            elif g.name == "table":
                sets.append(self.table_set(B))
            elif g.name == "shelf":
                sets.append(shelf)
            elif g.name == "moving":
                sets.append(self.moving_spheres(u.moving, self.body_points(q), goal))
            else:
                sets.append(fill(g, Points(goal.new_zeros(B, 0, 3)), B, 3, goal.dtype, goal.device, "cloud"))
        return Scene(goal, tuple(sets))

    def sense(self, scene: Scene, q: Tensor) -> Scene:
        """With ``point_cloud``: the cloud recomputed from the true scene (``scene.capture`` from each camera, their
        points one after another; moving scenes every step, with the velocities of the obstacles hit), cropped to the
        workspace box, the points on shapes the fabric is given exactly (the table) left out, the robot's base filtered
        out (points within its spheres + ``SELF_FILTER``; the other links never touch a true surface), each point
        inflated for the robot's smallest sphere (``capture``). A point on a moving obstacle is never inflated into the
        robot at q (B, n): its radius is at most its clearance to the moving link spheres less ``SELF_FILTER`` (the
        obstacle reaching the robot is *struck*, not a collision). A point on a static shape keeps its radius whatever q
        is (a radius that shrank as the robot came near would let the body sink between the points): a start within
        ``envs.core.SENSED_MARGIN`` of the inflated cloud is drawn again (``FabricTask.reset``)."""
        c = self.config
        if not c.point_cloud:
            return scene
        U, kw = self.unit, {"dtype": self.dtype, "device": self.device}
        target = torch.tensor(c.camera_target, **kw) * U
        true = [s for g, s in zip(self.layout, scene.obstacles, strict=True) if g.measured]
        known = [s for g, s in zip(self.layout, scene.obstacles, strict=True) if g.role == "both"]
        far = 2 * self.diagonal
        body = float(self.sphere_radii.min())  # inflated for the robot's smallest sphere
        clouds = [
            capture(true, camera, target, c.point_cloud, c.camera_fov, far, CAPTURE_ITERATIONS, CAPTURE_TOLERANCE, body)
            for camera in self.camera_positions()
        ]
        cloud = clouds[0] if len(clouds) == 1 else tree.map_tensors(lambda *parts: torch.cat(parts, 1), *clouds)
        p = cloud.points
        keep = cloud.active & ((p >= self.workspace_lo) & (p <= self.workspace_hi)).all(-1)  # cropped to the box
        if known:  # the known shapes are given exactly: their points are left out
            keep &= smallest_over_slots(known, p) >= CAPTURE_TOLERANCE
        if self.body.fixed is not None:  # the robot filtered out of the depth image: its base (the rest moves clear)
            base = self.body_points(self.ready[None])[:, self.body.fixed]  # (1, F, 3)
            radii = self.sphere_radii[self.body.fixed] + SELF_FILTER * U
            keep &= ~(torch.cdist(p, base.expand(cloud.batch, -1, -1)) <= radii).any(-1)  # (B, N)
        velocities = None if cloud.velocities is None else cloud.velocities * keep[..., None]
        body = self.body_points(q)  # (B, S, 3)
        moves = torch.ones(body.shape[1], dtype=torch.bool, device=self.device)
        if self.body.fixed is not None:
            moves = ~self.body.fixed
        room = (torch.cdist(p, body[:, moves]) - self.sphere_radii[moves]).amin(-1) - SELF_FILTER * U  # (B, N)
        moving = [s for s in true if s.moving]
        on_moving = smallest_over_slots(moving, p) < CAPTURE_TOLERANCE if moving else torch.zeros_like(keep)
        radii = torch.where(on_moving, torch.minimum(cloud.radii, room.clamp_min(0.0)), cloud.radii) * keep
        cloud = tree.rebuild(cloud, mask=keep, points=p * keep[..., None], radii=radii, velocities=velocities)
        sets = [cloud if g.role == "sensed" else s for g, s in zip(self.layout, scene.obstacles, strict=True)]
        return Scene(scene.goal, tuple(sets))

    def unseen_contacts(self, scene: Scene, q: Tensor) -> Tensor:
        """(B,) bool: the body at q (B, n) is inside a true static shape of ``scene`` only where the camera does not
        see it (``scene.visible``: outside its cone or behind a seen surface), judged at the surface point nearest
        each link sphere's center that is inside a shape; False where the body touches nothing or touches a seen
        surface. With ``point_cloud``, what no camera sees the fabric is not given."""
        c, U, kw = self.config, self.unit, {"dtype": self.dtype, "device": self.device}
        target = torch.tensor(c.camera_target, **kw) * U
        true = [s for s in self.sets(scene, "measured") if not s.moving]
        with torch.enable_grad():
            centers = self.body_points(q).detach().requires_grad_(True)
            g = gaps(true, centers, None, self.body.fixed)  # (B, P, K): the centers' signed distances
            d = smallest_per_point(g)
            (normal,) = torch.autograd.grad(torch.where(torch.isfinite(d), d, 0.0).sum(), centers)
        d, centers = d.detach(), centers.detach()
        inside = d < self.sphere_radii  # (B, P): the link spheres inside a true shape
        surface = centers - d[..., None] * normal  # the nearest surface point, seen by any camera
        seen = torch.stack([visible(true, camera, target, c.camera_fov, surface) for camera in self.camera_positions()])
        return inside.any(-1) & ~(inside & seen.any(0)).any(-1)

    def camera_positions(self) -> list[Tensor]:
        """The cameras' positions (3,) (m): ``config.cameras`` in the scene unit."""
        kw = {"dtype": self.dtype, "device": self.device}
        return [torch.tensor(camera, **kw) * self.unit for camera in self.config.cameras]

    def clear_of(self, q: Tensor, sets, margin: float) -> Tensor:
        """(B,) bool: the link spheres at q (B, n) keep ``margin`` (m) from the ``sets`` (base spheres left out
        against static sets)."""
        return smallest(gaps(sets, self.body_points(q), self.sphere_radii, self.body.fixed)) >= margin

    def build_fabric(self, joint: bool = False) -> Fabric:
        b = self.body
        config = preset_config(ReachingFabric, self.config)
        return reaching_fabric(b.robot, config, points=b.points_map, end_effector=Identity() if joint else b.ee_map)

    def end_effector(self, q: Tensor) -> Tensor:
        return self.body.ee_map(q)

    def body_points(self, q: Tensor) -> Tensor:
        return self.body.points_map(q).view(q.shape[0], -1, 3)

    def self_gap(self, points: Tensor) -> Tensor:
        """Surface distances (B, C) between the spheres of the self-collision pairs (m), link spheres ``points``
        (B, S, 3)."""
        r = self.sphere_radii
        i, j = self.body.pairs.unbind(-1)
        return sphere_gap(points[:, i], points[:, j], r[i]) - r[j]

    def clearance(self, q: Tensor, scene: Scene, points: Tensor | None = None) -> Tensor:
        """Smallest surface distance (B,) between the link spheres (``points`` (B, S, 3), default: at q) and the
        physical obstacles (``FabricTask.clearance``: signed distances to the exact shapes; the base's spheres left
        out against static sets, as in the fabric), and between the spheres of the self-collision pairs (m). The
        link spheres cover the link meshes, so this is a lower bound on the true body's clearance."""
        points = self.body_points(q) if points is None else points  # (B, S, 3)
        self_gap = self.self_gap(points).amin(-1) if len(self.body.pairs) else torch.full_like(q[:, 0], math.inf)
        return torch.minimum(super().clearance(q, scene, points), self_gap)

    def point_radii(self) -> Tensor:
        return self.sphere_radii

    def fixed_points(self) -> Tensor | None:
        """(S,) bool: the link spheres on the base (frame 0 of ``points_map``), which no joint moves."""
        return self.body.fixed

    def speed_limits(self, points: Tensor) -> Tensor:
        """The arm's speed limit (B, S) (m/s) at its link spheres: the speed target (rad/s) times the sphere's distance
        from the base (m), the speed of a turn of the whole arm about the base at that rate (a point near the base
        cannot get away from anything)."""
        return self.config.speed * torch.linalg.vector_norm(points, dim=-1)

    def surface_samples(self) -> dict[str, Tensor]:
        """The true body for ``envs.surfaces.LinkSurfaces``: link name -> samples (P, 3) of its surface in its frame
        (m): the robot's own link geometry (``robots.collision.surface_samples``, at least one per 5 mm x 5 mm)."""
        samples = surface_samples(self.robot, SURFACE_SAMPLES, spacing=SURFACE_SPACING)
        return {link: torch.as_tensor(points) for link, (points, _) in samples.items()}

    def kinematics(self, q: Tensor) -> tuple[Tensor, Tensor]:
        """The link-sphere centers (B, S, 3) and the TCP (B, 3) from one forward kinematics."""
        y = self.body.measured_map(q).view(q.shape[0], -1, 3)  # (B, S + 1, 3)
        return y[:, :-1], y[:, -1]

    def skeleton(self, q: Tensor) -> Tensor:
        """Joint-frame origins and the TCP, (B, n + 2, 3)."""
        frames = self.robot.chain.frames(q)[:, :, :3, 3]  # (B, n + 1, 3)
        return torch.cat([frames, self.end_effector(q)[:, None]], 1)

    def joint_features(self, q: Tensor) -> Tensor:
        """2 (q - lower) / (upper - lower) - 1, and the angle wrapped to [-pi, pi) over pi for continuous joints."""
        b = self.body
        if b.continuous is None:
            return super().joint_features(q)
        lower, upper = torch.where(b.continuous, -math.pi, b.lower), torch.where(b.continuous, math.pi, b.upper)
        q = torch.where(b.continuous, torch.remainder(q + math.pi, 2 * math.pi) - math.pi, q)
        return 2 * (q - lower) / (upper - lower) - 1
