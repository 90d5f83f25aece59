"""Scripted policies on the pure core, for baselines and the guarantee tests: ``policy(task, state, gen) -> (B, A)``.

They read the true state (goal, the physical obstacle sets of any kind, through the obstacle protocol), so they are
references, not agents. ``waypoint`` (planar detours around circles) needs a scene of spheres only.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from torchfabrics.components import Boxes, Capsules, Planes, Points, Spheres, sphere_gap

from .core import TARGET_MODES, FabricTask
from .state import State


def greedy(task: FabricTask, state: State, gen: torch.Generator | None = None) -> Tensor:
    """Target = goal (action 0) in "target" mode; with gain 1 in "target_gain" mode, and the posture term at its own
    weight too in "potential" mode."""
    return torch.zeros(state.q.shape[0], task.action_dim, dtype=task.dtype, device=task.device)


def uniform(task: FabricTask, state: State, gen: torch.Generator | None = None) -> Tensor:
    """Uniform actions in [-1, 1]^A."""
    u = torch.rand(state.q.shape[0], task.action_dim, generator=gen, dtype=torch.float64)
    return (2 * u - 1).to(dtype=task.dtype, device=task.device)


def bang_bang(task: FabricTask, state: State, gen: torch.Generator | None = None) -> Tensor:
    """A random corner of the action box per env and step."""
    b = torch.randint(0, 2, (state.q.shape[0], task.action_dim), generator=gen)
    return (2.0 * b - 1).to(dtype=task.dtype, device=task.device)


PLANE_DEPTH = 0.1  # m: a plane's anchor lies this far behind its surface


def anchors(s, points: Tensor) -> Tensor:
    """A point inside each obstacle of the set ``s`` (B, K, d) for the points (B, d) it is aimed from: the center of a
    sphere or box, a capsule's midpoint, a cloud point, the point ``PLANE_DEPTH`` behind a plane below ``points``."""
    if isinstance(s, Spheres | Boxes):
        return s.centers
    if isinstance(s, Points):
        return s.points
    if isinstance(s, Capsules):
        return 0.5 * (s.starts + s.ends)
    if isinstance(s, Planes):
        height = (s.normals * points[:, None]).sum(-1) - s.offsets  # (B, K)
        return points[:, None] - (height + PLANE_DEPTH)[..., None] * s.normals
    raise TypeError(f"no anchor for obstacle sets of kind {type(s).__name__}")


def tops(s) -> Tensor:
    """The highest z (B, K) (m) of each obstacle of the 3-D set ``s`` (-inf for a plane: nothing to lift over)."""
    if isinstance(s, Spheres):
        return s.centers[..., 2] + s.radii
    if isinstance(s, Points):
        return s.points[..., 2] + s.sizes
    if isinstance(s, Capsules):
        return torch.maximum(s.starts[..., 2], s.ends[..., 2]) + s.radii
    if isinstance(s, Boxes):
        reach = s.half_extents if s.rotations is None else (s.rotations[..., 2, :].abs() * s.half_extents)
        return s.centers[..., 2] + reach.sum(-1)
    if isinstance(s, Planes):
        return torch.full_like(s.offsets, -math.inf)
    raise TypeError(f"no top for obstacle sets of kind {type(s).__name__}")


def adversarial_targets(task: FabricTask, state: State) -> Tensor:
    """Targets (B, 3, d) that push toward a violation: inside the nearest physical obstacle (its ``anchors``), the
    workspace corner beyond the nearest limits, and a point far beyond the robot, away from the nearest obstacle."""
    sets, ee = task.sets(state.scene, "measured"), task.end_effector(state.q)
    if sets:
        gap = torch.cat([s.signed_distance(ee[:, None])[:, 0] for s in sets], -1)  # (B, K) over every set's slots
        points = torch.cat([anchors(s, ee) for s in sets], 1)  # (B, K, d)
        nearest = points[torch.arange(ee.shape[0]), gap.argmin(-1)]  # (B, d) (slot 0 if none is active)
    else:
        nearest = torch.zeros_like(ee)
    mid = 0.5 * (task.workspace_lo + task.workspace_hi)
    corner = torch.where(ee > mid, task.workspace_hi, task.workspace_lo)
    return torch.stack([nearest, corner, ee + 10 * (ee - nearest)], 1)


def target_action(task: FabricTask, state: State, target: Tensor, gain: float = 1.0) -> Tensor:
    """The action (B, A) that sets ``target`` (B, d) (clipped to the action box); in the "target_gain" and
    "potential" modes with the gain action ``gain`` in [-1, 1] (1: the strongest pull), "potential" also with the
    posture weight action ``gain``."""
    a = ((target - state.scene.goal) / task.config.target_scale).clamp(-1.0, 1.0)
    extra = task.action_dim - a.shape[-1]  # 0, 1 (gain) or 2 (gain, posture weight)
    return torch.cat([a, torch.full_like(a[:, :1], gain).expand(-1, extra)], -1)


class Adversary:
    """Mixed adversarial actions for the guarantee tests: per env a plan among {nearest obstacle's center,
    beyond the limit corner, far away, uniform, bang-bang} held for a geometric number of steps (mean 10),
    while every fifth env switches plans every step. In acceleration mode the plan's target becomes a full
    acceleration toward it, in ee_delta mode the largest end-effector step toward it; in the joint_target and
    joint_pd modes the aimed plans set joint targets at the nearest limits (the first) or the opposite ones
    (sweeping the arm across its workspace)."""

    def __init__(self, num_envs: int, seed: int = 0):
        self.gen = torch.Generator().manual_seed(seed)
        self.plan = torch.randint(0, 5, (num_envs,), generator=self.gen)
        self.always = torch.arange(num_envs) % 5 == 0

    def __call__(self, task: FabricTask, state: State) -> Tensor:
        B = state.q.shape[0]
        switch = self.always | (torch.rand(B, generator=self.gen) < 0.1)
        self.plan = torch.where(switch, torch.randint(0, 5, (B,), generator=self.gen), self.plan)
        plan = self.plan.to(task.device)[:, None]
        if task.action_mode in ("joint_target", "joint_pd"):  # press into the nearest limits (plan 0) or the opposite
            mid, half = task.joint_range()
            toward = torch.sign((state.q - mid) / half)
            aimed = torch.where(plan == 0, toward, -toward)
        else:
            targets = adversarial_targets(task, state)[torch.arange(B), self.plan.clamp(max=2)]
            if task.action_mode in TARGET_MODES:  # the target there, pulled hardest
                aimed = target_action(task, state, targets)
            else:  # push the end effector (or the configuration, for a point) toward the target
                aimed = torch.sign(targets - task.end_effector(state.q))
                aimed = aimed.repeat(1, -(-task.action_dim // aimed.shape[-1]))[:, : task.action_dim]  # (B, A)
        noise = torch.where(plan == 3, uniform(task, state, self.gen), bang_bang(task, state, self.gen))
        return torch.where(plan < 3, aimed, noise)


def mixed(num_envs: int, seed: int = 0):
    """The guarantee harness's policy mix: a third of the envs uniform, a third bang-bang (action-box corners),
    a third ``Adversary`` (targets inside obstacles, beyond the limit corners, far away, switching)."""
    adversary = Adversary(num_envs, seed)
    gen = torch.Generator().manual_seed(seed)
    third = torch.arange(num_envs) % 3

    def policy(task: FabricTask, state: State) -> Tensor:
        a = adversary(task, state)
        a = torch.where((third == 0)[:, None], uniform(task, state, gen), a)
        return torch.where((third == 1)[:, None], bang_bang(task, state, gen), a)

    return policy


SEGMENT_SAMPLES = 33  # points on the segment at which blocking measures kinds without a closed form


def blocking(task: FabricTask, state: State, block: float) -> Tensor:
    """(B, K) bool over the slots of the scene's physical sets in turn: the active obstacles within ``block`` (m) of
    the segment from the end effector to the goal (spheres and points exactly, other kinds at ``SEGMENT_SAMPLES``
    points along it)."""
    scene, ee = state.scene, task.end_effector(state.q)
    seg = scene.goal - ee  # (B, d)
    length2 = (seg * seg).sum(-1, keepdim=True).clamp_min(1e-12)
    parts = []
    for s in task.sets(scene, "measured"):
        if isinstance(s, Spheres | Points):
            c = s.centers if isinstance(s, Spheres) else s.points
            t = (((c - ee[:, None]) * seg[:, None]).sum(-1) / length2).clamp(0, 1)  # (B, K)
            closest = ee[:, None] + t[..., None] * seg[:, None]  # (B, K, d): the segment's points nearest the centers
            parts.append(sphere_gap(closest, c, s.sizes, s.active) < block)
        else:
            t = torch.linspace(0, 1, SEGMENT_SAMPLES, dtype=ee.dtype, device=ee.device)
            along = ee[:, None] + t[:, None] * seg[:, None]  # (B, T, d)
            parts.append(s.signed_distance(along).amin(1) < block)
    if not parts:
        return torch.zeros(ee.shape[0], 0, dtype=torch.bool, device=ee.device)
    return torch.cat(parts, -1)


def waypoint(
    task: FabricTask,
    state: State,
    gen: torch.Generator | None = None,
    block: float = 0.1,
    margin: float = 0.7,
    prefer=None,
) -> Tensor:
    """A scripted detour: while the segment from the end effector to the goal passes within ``block`` of an
    obstacle, target the point beside the blocking obstacles (their centroid + (extent + margin) along the
    left normal of centroid -> goal, or the normal on the side of ``prefer`` (d,)); else target the goal.
    Planar tasks with scenes of spheres only (ValueError otherwise)."""
    groups = [g for g in task.layout if g.measured]
    if len(groups) != 1 or groups[0].kind is not Spheres:
        kinds = [(g.name, g.kind.__name__) for g in groups]
        raise ValueError(f"waypoint detours around circles: it needs one sphere slot group; got {kinds}")
    circles, goal = state.scene.spheres, state.scene.goal
    centers, radii = circles.centers, circles.radii
    weight = blocking(task, state, block).to(centers.dtype)  # (B, K)
    count = weight.sum(-1, keepdim=True)
    centroid = (weight[..., None] * centers).sum(1) / count.clamp_min(1)  # (B, 2)
    extent = ((torch.linalg.vector_norm(centers - centroid[:, None], dim=-1) + radii) * weight).amax(-1)
    away = goal - centroid
    normal = torch.stack([-away[:, 1], away[:, 0]], -1) / torch.linalg.vector_norm(away, dim=-1, keepdim=True)
    if prefer is not None:
        normal = torch.where((normal * torch.as_tensor(prefer).to(normal)).sum(-1, keepdim=True) < 0, -normal, normal)
    aside = centroid + (extent[:, None] + margin) * normal
    return target_action(task, state, torch.where(count > 0, aside, goal))


def lift_detour(
    task: FabricTask, state: State, gen: torch.Generator | None = None, block: float = 0.1, lift: float = 0.15
) -> Tensor:
    """A scripted detour over the obstacles (3-D tasks): while the segment from the end effector to the goal passes
    within ``block`` (m) of an active physical obstacle, target the point ``lift`` (m) above the highest blocking
    obstacle's top (``tops``), horizontally at the goal; else the goal."""
    scene, blocked = state.scene, blocking(task, state, block)  # (B, K)
    sets = task.sets(scene, "measured")
    heights = torch.cat([tops(s) for s in sets], -1) if sets else torch.zeros_like(blocked, dtype=scene.goal.dtype)
    top = torch.where(blocked, heights, torch.full_like(heights, -math.inf)).amax(-1) if sets else None
    if top is None:
        return target_action(task, state, scene.goal)
    lifted = torch.where(torch.isfinite(top), top + lift, scene.goal[:, 2])  # blocked by planes only: the goal
    over = torch.cat([scene.goal[:, :2], lifted[:, None]], -1)  # (B, 3)
    return target_action(task, state, torch.where(blocked.any(-1, keepdim=True), over, scene.goal))
