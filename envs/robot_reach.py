"""The robot-reaching task every arm env shares: a ``Robot`` with collision spheres on ``presets.reaching_fabric``,
measured by its link spheres against the obstacles and its self-collision pairs. Its envs set the robot
(``load_robot``), the target box (``workspace``) and the scene sampler (``sample``): PandaReach-v0 (the Panda and
its wall traps) and Reach-v0 (any URDF, scenes drawn around its ready pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from torchfabrics.fabric import Fabric
from torchfabrics.maps import TaskMap
from torchfabrics.presets import ReachingFabric, reaching_fabric
from torchfabrics.robots import Robot

from .config import TaskConfig, preset_config
from .core import Body, FabricTask
from .scene import sphere_gap, sphere_gaps
from .state import Scene


@dataclass(frozen=True)
class RobotReachConfig(TaskConfig):
    """The constants of every robot-reaching task (m, s, rad): its step, actions, observations, success and fabric
    (``presets.ReachingFabric``'s fields, for a robot of the Panda's size: the fabric scales them to the robot)."""

    dt: float = 0.05  # integrator step: any dt <= MAX_DT keeps the guarantee (safe steps); smaller is more accurate
    substeps: int = 1
    target_scale: float = 0.5  # target = goal + 0.5 a (m)
    accel_scale: float = 5.0  # acceleration mode: qdd = 5 a (rad/s^2)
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
    rest_barrier: float = 0.01  # a1 of presets.rest_barriers on limits, obstacles and self-collision pairs
    max_episode_steps: int = 100

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_fields(
            positive=("base_inertia", "posture_weight", "attractor_gain", "barrier_lam", "damping_minimum", "speed")
            + ("damping_rate",),
            non_negative=("rest_barrier", "damping_radius"),
        )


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
        return RobotBody(
            lower=robot.lower.to(**kw),
            upper=robot.upper.to(**kw),
            workspace_lo=lo.to(**kw),
            workspace_hi=hi.to(**kw),
            max_radius=max_radius,
            robot=robot,
            points_map=robot.collision_points(),
            ee_map=robot.end_effector(),
            measured_map=robot.points([*spheres.links, robot.end_link], offsets),
            ready=robot.ready.to(**kw),
            sphere_radii=robot.sphere_radii.to(**kw),
            pairs=robot.self_collision_pairs.to(self.device),
            continuous=continuous.to(self.device) if bool(continuous.any()) else None,
            reach=robot.reach,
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

    def build_fabric(self) -> Fabric:
        b = self.body
        config = preset_config(ReachingFabric, self.config)
        return reaching_fabric(b.robot, config, points=b.points_map, end_effector=b.ee_map)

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
        obstacles, and between the spheres of the self-collision pairs (m)."""
        points = self.body_points(q) if points is None else points  # (B, S, 3)
        gap = sphere_gaps(points, scene.centers, scene.radii, scene.mask, self.sphere_radii)  # (B, S, K)
        self_gap = self.self_gap(points).amin(-1) if len(self.body.pairs) else torch.full_like(q[:, 0], math.inf)
        return torch.minimum(gap.flatten(1).amin(-1), self_gap)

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
