"""torchfabrics/PointMass-v0: a 2-D point with coordinate limits and circular obstacles (incl. U-shaped traps)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from torchfabrics.components import Spheres
from torchfabrics.fabric import Fabric
from torchfabrics.presets import PointMassFabric, point_mass_fabric

from .base import FabricEnv, FabricVectorEnv
from .config import TaskConfig, preset_config
from .core import Body, FabricTask
from .rng import Draws
from .scene import fit_circles, span
from .state import Scene

CUP = 7  # circles in a trap cup (obstacle slots 0..6), overlapping: their notches are obtuse
EXTRA = 3  # random circles (slots 7..9)
DRAWS = Draws(
    trap=(),  # a trap scene if < trap_fraction
    cup_center=(2,),
    cup_axis=(),
    aim=(),  # the trap start's direction noise
    start_distance=(1,),  # trap start and goal distances from the cup center
    goal_distance=(1,),
    start=(2,),  # open scenes' start and goal
    goal=(2,),
    extra=(EXTRA, 5),  # per random circle: along, side (x), y, radius, presence
)


@dataclass(frozen=True)
class PointMassConfig(TaskConfig):
    """PointMass-v0 constants (m, s)."""

    dt: float = 0.05  # integrator step: any dt <= MAX_DT keeps the guarantee (safe steps); smaller is more accurate
    substeps: int = 2
    limit: float = 3.0  # coordinate limits [-limit, limit]^2
    workspace: float = 3.5  # targets and observations live in [-workspace, workspace]^2
    target_scale: float = 3.0
    accel_scale: float = 4.0
    ee_scale: float = 0.5  # ee_delta: x* = ee + 0.5 a (m)
    speed: float = 2.0  # fabric speed control (paper Sec. 10.3.1)
    attractor_gain: float = 5.0  # k of eq. 124 (paper 5)
    attractor_far_weight: float = 0.3  # m_lo of eq. 125 (paper 0.3)
    damping_minimum: float = 1.0  # eq. 118's B_underbar (paper 0.01): damps bounces off obstacles
    damping_rate: float = 2.0  # damping switch (eq. 126; paper: 0.5, 1.5): strong damping only near the goal
    damping_radius: float = 1.0
    trap_distance: tuple[float, float] = (1.5, 2.0)  # distance of start and goal from the cup center
    cup_radius: float = 0.9  # distance of the cup circles from the cup center
    circle_radius: float = 0.38  # radius of the cup circles
    extra_radius: tuple[float, float] = (0.25, 0.55)  # radius range of the random circles
    free_margin: float = 0.35  # minimum clearance of the start and the goal
    gap: float = 0.6  # minimum free passage between a random circle and the walls / other circles
    aim_noise: float = 0.35  # trap episodes: start direction noise (rad) around the cup axis
    barrier_gain: float = 0.25  # limit/obstacle geometry gain (eq. 132, 140; paper 0.25)
    barrier_lam: float = 0.25  # limit/obstacle energy metric (eq. 134; paper 0.25)
    rest_barrier: float = 0.002  # a1 of a1 / x^2 on limits and obstacles (presets.rest; 0: the default RestPotential)
    max_episode_steps: int = 150

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_fields(
            positive=("limit", "workspace", "speed", "attractor_gain", "damping_minimum", "damping_rate")
            + ("cup_radius", "circle_radius", "barrier_gain", "barrier_lam"),
            non_negative=("attractor_far_weight", "damping_radius", "free_margin", "gap", "aim_noise", "rest_barrier"),
            positive_ranges=("trap_distance", "extra_radius"),
        )
        if self.limit <= 0.5:
            raise ValueError(f"limit must be > 0.5 (open scenes start within limit - 0.5 of 0); got {self.limit}")
        if self.workspace < self.limit:
            raise ValueError(
                f"workspace ({self.workspace}) must be >= limit ({self.limit}): observed positions would be clipped"
            )


def circle(angle: Tensor) -> Tensor:
    """Unit vectors (..., 2) at ``angle`` (...)."""
    return torch.stack([angle.cos(), angle.sin()], -1)


class PointMassTask(FabricTask):
    """The point-mass fabric task (see ``PointMassEnv``)."""

    config_class = PointMassConfig
    num_obstacles, draws = CUP + EXTRA, DRAWS

    def setup(self) -> Body:
        c, kw = self.config, {"dtype": self.dtype, "device": self.device}
        limit, workspace = torch.full((2,), c.limit, **kw), torch.full((2,), c.workspace, **kw)
        return Body(-limit, limit, -workspace, workspace, max(c.circle_radius, c.extra_radius[1]))

    def build_fabric(self, joint: bool = False) -> Fabric:
        return point_mass_fabric(preset_config(PointMassFabric, self.config))  # q is the position: joint or not

    def end_effector(self, q: Tensor) -> Tensor:
        return q

    def body_points(self, q: Tensor) -> Tensor:
        return q[:, None]

    def render_boundaries(self) -> list[tuple[str, object]]:
        L = self.config.limit
        return [("box", ((-L, -L), (L, L)))]

    def sample(self, u) -> tuple[Tensor, Scene]:
        c, B = self.config, u.trap.shape[0]
        trap = u.trap < c.trap_fraction  # (B,)
        # trap: a cup of CUP circles open toward the start, its bottom between start and goal
        center = span(u.cup_center, -0.4, 0.4)  # (B, 2)
        axis = 2 * math.pi * u.cup_axis
        phi = axis[:, None] + torch.linspace(-0.5 * math.pi, 0.5 * math.pi, CUP, dtype=axis.dtype, device=axis.device)
        cup = center[:, None] + c.cup_radius * circle(phi)  # (B, CUP, 2)
        aim = axis + span(u.aim, -c.aim_noise, c.aim_noise)
        start_trap = center - span(u.start_distance, *c.trap_distance) * circle(aim)
        goal_trap = center + span(u.goal_distance, *c.trap_distance) * circle(axis)
        # open scenes: start and goal anywhere, random circles near the line between them
        box = c.limit - 0.5
        start = torch.where(trap[:, None], start_trap, span(u.start, -box, box))
        goal = torch.where(trap[:, None], goal_trap, span(u.goal, -box, box))
        e = u.extra  # (B, EXTRA, 5)
        along = start[:, None] + span(e[..., 0:1], 0.3, 0.7) * (goal - start)[:, None]
        side = torch.stack([-(goal - start)[:, 1], (goal - start)[:, 0]], -1)[:, None]  # (B, 1, 2)
        near = along + span(e[..., 1:2], -0.3, 0.3) * side
        extra = torch.where(trap[:, None, None], span(e[..., 1:3], -box, box), near)  # (B, EXTRA, 2)
        centers = torch.cat([cup, extra], 1)  # (B, K, 2)
        radii = torch.cat([torch.full_like(phi, c.circle_radius), span(e[..., 3], *c.extra_radius)], 1)
        mask = torch.cat([trap[:, None].expand(B, CUP), e[..., 4] < 0.8], 1)
        room = c.limit - centers.abs().amax(-1) - c.gap  # (B, K): keep a passage to the walls
        free = torch.stack([start, goal], 1)  # (B, 2, 2)
        radii, mask = fit_circles(centers, radii, mask, CUP, free, room, c)
        return start, Scene(goal, (Spheres(centers, radii, mask),))


class PointMassEnv(FabricEnv):
    """## Description

    A point q in the plane, driven by a fixed geometric fabric (Ratliff et al. 2020, Sec. 10.3): base inertia,
    barrier geometries on the coordinate limits [-3, 3]^2 and on up to 10 circles, an attractor leaf, damping,
    speed control and a small fixed repulsive potential on limits and circles. The agent only moves the
    attractor's target (the forcing potential); the fabric keeps the point inside the limits and outside the
    circles under any action. Half of the episodes (``trap_fraction``) put a U-shaped cup of 7 overlapping
    circles between start and goal, open toward the start: "target = goal" gets stuck in it (greedy
    success 0 % on traps, ~50 % overall); moving the target beside the cup first solves it.

    ## Action Space

    ``Box(-1, 1, (2,), float32)`` in the default ``action_mode="target"``:

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | target x offset a_x: target_x = clip(goal_x + 3 a_x, -3.5, 3.5) | -1 | 1 | 3 m |
    | 1 | target y offset a_y: target_y = clip(goal_y + 3 a_y, -3.5, 3.5) | -1 | 1 | 3 m |

    a = 0 is the greedy policy (target = goal). The potential is the attractor of eq. 124-125 (k = 5,
    a = 10, m = 2 / 0.3, a_m = 0.75) on x = q - target. ``action_mode="target_gain"``: one more action, the
    attractor's gain: its potential times 4 ** a[-1] (input ``gain``; ``envs.core``); ``action_mode="potential"`` is
    refused (it weights a posture term; a point has none). ``action_mode="joint_target"``:
    target = limit a (the box [-limit, limit]^2 its corners at a = +-1), not offset from the goal (q is the position).
    ``action_mode="acceleration"``:
    the same Box, with qdd = 4 a m/s^2 and no fabric (the baseline; nothing prevents violations). The other baselines,
    no fabric either: ``"joint_pd"``, target = limit a tracked by qdd = 25 (target - q) - 10 qd, saturated at 4 m/s^2
    per axis; ``"ee_delta"``, target = clip(q + 0.5 a, -3.5, 3.5) through the same law (``envs.core``). Out-of-box
    actions are clipped to [-1, 1] and flagged in ``info["action_clipped"]``; NaN/inf or a wrong shape raise ValueError.

    ## Observation Space

    ``Box(-1, 1, (50,), float32)``:

    | Index | Observation | Scaling |
    |-------|-------------|---------|
    | 0-1 | position q | q / 3 (the limits) |
    | 2-3 | velocity qd | tanh(qd / 2 m/s) |
    | 4-5 | end effector (= q) | q / 3.5 |
    | 6-7 | goal | goal / 3.5 |
    | 8-9 | goal - q | / 7 |
    | 10-49 | 10 circle slots: center x, center y, radius, active | center / 3.5, radius / 0.55, 1; zeros when empty |

    ## Rewards

    r = -|q - goal| / 9.9 + 5 [success] - 5 [violation], in [-6, 5] (9.9 m = the workspace diagonal).

    ## Starting State

    At rest. Trap episodes: cup center uniform in [-0.4, 0.4]^2, start and goal 1.5-2 m on either side,
    start direction within 0.35 rad of the cup axis. Open episodes: start and goal uniform in [-2.5, 2.5]^2 with
    up to 3 circles near the line between them. Random circles keep 0.35 m from start and goal and a 0.6 m
    passage to the walls and to the other circles.

    ## Episode End

    Termination: success (|q - goal| < 0.1 m for 5 consecutive steps), or a violation (``collision`` or
    ``joint_limit_violation``; possible only in the baseline modes). Truncation: 150 steps (15 s) by
    ``gymnasium.make``'s TimeLimit (the vector env counts steps itself), or a frozen step (``info["frozen"]``:
    the safe step held the row at rest and no joint moved more than ``envs.core.FROZEN_MOTION`` over the step; its
    episode ends instead of freezing).

    One step is 2 safe semi-implicit Euler substeps of dt = 0.05 s (``torchfabrics.integrate.safe_step``: rows near
    a boundary split theirs, ``info["substeps"]`` counts the integration steps, ``info["stalled"]`` flags a row held
    at rest, ``info["frozen"]`` one frozen). Any integrator and dt <= 0.1 s keep the guarantee (tested).

    ``info``: ``q``, ``qd``, ``success``, ``collision``, ``joint_limit_violation``, ``struck`` (a moving obstacle
    reached it where it could not get away; never in this env's static scenes, ``envs.core``), ``min_clearance``
    (smallest circle surface distance over the step's substeps, m), ``limit_margin`` (m), ``energy`` (He + psi
    of the fabric at the step's start state under this step's potential; 1/2 |qd|^2 in the baseline modes),
    ``distance``, ``target``, ``action_clipped``.

    ## Arguments

    ``gymnasium.make("torchfabrics/PointMass-v0", action_mode="target", render_mode=None,
    dtype=torch.float32, device="cpu", **config)``; ``config`` overrides ``PointMassConfig`` fields (e.g.
    ``trap_fraction=1.0``, ``substeps=4``); an unknown name raises TypeError. ``reset(options=...)`` fixes
    ``goal`` (2,), ``q`` (2,), ``centers`` (K', 2) with ``radii`` (K',) or ``obstacles`` (a ``Spheres`` set of up to
    10 circles).

    ## Version History

    * v0: initial version.
    """

    task_class = PointMassTask


class PointMassVectorEnv(FabricVectorEnv):
    """The native batched ``PointMassEnv``: one batched fabric evaluation per substep for all sub-envs."""

    task_class = PointMassTask
