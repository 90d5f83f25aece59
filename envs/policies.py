"""Scripted policies on the pure core, for baselines and the guarantee tests: ``policy(task, state, gen) -> (B, A)``.

They read the true state (goal, obstacles), so they are references, not agents.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from torchfabrics.components import sphere_gap

from .core import FabricTask
from .state import State


def greedy(task: FabricTask, state: State, gen: torch.Generator | None = None) -> Tensor:
    """Target = goal (action 0) in "potential" mode."""
    return torch.zeros(state.q.shape[0], task.action_dim, dtype=task.dtype, device=task.device)


def uniform(task: FabricTask, state: State, gen: torch.Generator | None = None) -> Tensor:
    """Uniform actions in [-1, 1]^A."""
    u = torch.rand(state.q.shape[0], task.action_dim, generator=gen, dtype=torch.float64)
    return (2 * u - 1).to(dtype=task.dtype, device=task.device)


def bang_bang(task: FabricTask, state: State, gen: torch.Generator | None = None) -> Tensor:
    """A random corner of the action box per env and step."""
    b = torch.randint(0, 2, (state.q.shape[0], task.action_dim), generator=gen)
    return (2.0 * b - 1).to(dtype=task.dtype, device=task.device)


def adversarial_targets(task: FabricTask, state: State) -> Tensor:
    """Targets (B, 3, d) that push toward a violation: the nearest obstacle's center, the workspace corner
    beyond the nearest limits, and a point far beyond the robot, away from the nearest obstacle."""
    scene, ee = state.scene, task.end_effector(state.q)
    gap = sphere_gap(ee[:, None], scene.centers, scene.radii, scene.mask)  # (B, K)
    nearest = scene.centers[torch.arange(ee.shape[0]), gap.argmin(-1)]  # (B, d) (slot 0 if none is active)
    mid = 0.5 * (task.workspace_lo + task.workspace_hi)
    corner = torch.where(ee > mid, task.workspace_hi, task.workspace_lo)
    return torch.stack([nearest, corner, ee + 10 * (ee - nearest)], 1)


def target_action(task: FabricTask, state: State, target: Tensor) -> Tensor:
    """The potential-mode action (B, d) that sets ``target`` (B, d) (clipped to the action box)."""
    return ((target - state.scene.goal) / task.config.target_scale).clamp(-1.0, 1.0)


class Adversary:
    """Mixed adversarial actions for the guarantee tests: per env a plan among {nearest obstacle's center,
    beyond the limit corner, far away, uniform, bang-bang} held for a geometric number of steps (mean 10),
    while every fifth env switches plans every step. In acceleration mode the plan's target becomes a full
    acceleration toward it."""

    def __init__(self, num_envs: int, seed: int = 0):
        self.gen = torch.Generator().manual_seed(seed)
        self.plan = torch.randint(0, 5, (num_envs,), generator=self.gen)
        self.always = torch.arange(num_envs) % 5 == 0

    def __call__(self, task: FabricTask, state: State) -> Tensor:
        B = state.q.shape[0]
        switch = self.always | (torch.rand(B, generator=self.gen) < 0.1)
        self.plan = torch.where(switch, torch.randint(0, 5, (B,), generator=self.gen), self.plan)
        targets = adversarial_targets(task, state)[torch.arange(B), self.plan.clamp(max=2)]
        if task.action_mode == "potential":
            aimed = target_action(task, state, targets)
        else:  # push the end effector (or the configuration, for a point) toward the target
            aimed = torch.sign(targets - task.end_effector(state.q))
            aimed = aimed.repeat(1, -(-task.action_dim // aimed.shape[-1]))[:, : task.action_dim]  # (B, A)
        plan = self.plan.to(task.device)[:, None]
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


def blocking(task: FabricTask, state: State, block: float) -> Tensor:
    """(B, K) bool: the active obstacles within ``block`` (m) of the segment from the end effector to the goal."""
    scene, ee = state.scene, task.end_effector(state.q)
    seg = scene.goal - ee  # (B, d)
    length2 = (seg * seg).sum(-1, keepdim=True).clamp_min(1e-12)
    t = (((scene.centers - ee[:, None]) * seg[:, None]).sum(-1) / length2).clamp(0, 1)  # (B, K)
    closest = ee[:, None] + t[..., None] * seg[:, None]  # (B, K, d): the segment's points nearest the centers
    return sphere_gap(closest, scene.centers, scene.radii, scene.mask) < block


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
    Planar tasks only."""
    scene = state.scene
    weight = blocking(task, state, block).to(scene.centers.dtype)  # (B, K)
    count = weight.sum(-1, keepdim=True)
    centroid = (weight[..., None] * scene.centers).sum(1) / count.clamp_min(1)  # (B, 2)
    extent = ((torch.linalg.vector_norm(scene.centers - centroid[:, None], dim=-1) + scene.radii) * weight).amax(-1)
    away = scene.goal - centroid
    normal = torch.stack([-away[:, 1], away[:, 0]], -1) / torch.linalg.vector_norm(away, dim=-1, keepdim=True)
    if prefer is not None:
        normal = torch.where((normal * torch.as_tensor(prefer).to(normal)).sum(-1, keepdim=True) < 0, -normal, normal)
    aside = centroid + (extent[:, None] + margin) * normal
    return target_action(task, state, torch.where(count > 0, aside, scene.goal))


def lift_detour(
    task: FabricTask, state: State, gen: torch.Generator | None = None, block: float = 0.1, lift: float = 0.15
) -> Tensor:
    """A scripted detour over the obstacles (3-D tasks): while the segment from the end effector to the goal passes
    within ``block`` (m) of an active sphere, target the point ``lift`` (m) above the highest blocking sphere's top,
    horizontally at the goal; else the goal."""
    scene, blocked = state.scene, blocking(task, state, block)  # (B, K)
    top = torch.where(blocked, scene.centers[..., 2] + scene.radii, torch.full_like(scene.radii, -math.inf)).amax(-1)
    over = torch.cat([scene.goal[:, :2], (top + lift)[:, None]], -1)  # (B, 3)
    return target_action(task, state, torch.where(blocked.any(-1, keepdim=True), over, scene.goal))
