"""Stress a fabric vector env with a policy and count guarantee violations (used by the tests and the bench)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .base import FabricVectorEnv
from .episodes import first_episodes
from .scene import advance
from .state import Scene


@dataclass
class StressResult:
    """Totals of a stress run: env steps, violating steps (``collision`` or ``joint_limit_violation``: what the
    robot could have avoided), struck steps (``struck``: a moving obstacle it could not escape, see
    ``envs.core``), fabric raises (a state left the interior inside a step), the smallest clearance / limit margin
    seen (m or rad; measured on the true body: link spheres against the exact shapes) and the largest |qd|
    component."""

    steps: int = 0
    violations: int = 0
    struck: int = 0
    raises: int = 0
    min_clearance: float = float("inf")
    min_limit_margin: float = float("inf")
    max_speed: float = 0.0
    successes: int = 0
    episodes: int = 0
    substeps: int = 0  # integration steps taken (a substep of dt is 1 unless a safe step had to split it)
    max_substeps: int = 0  # the most integration steps one env step took
    rejected: int = 0  # proposals the safe step rejected (each cost a fabric evaluation, as an accepted one)
    stalled: int = 0  # env steps in which a row was braked to rest (the safe step could not advance it)
    unseen: int = 0  # violating steps that ``stress``'s ``unseen`` said touched only what the fabric was not shown
    surface_violations: int = 0  # steps (not struck) whose ``surfaces`` clearance (the true body's) was <= 0
    min_surface_clearance: float = float("inf")  # the smallest ``surfaces`` clearance seen (m)


def stress(env: FabricVectorEnv, policy, steps: int, seed: int = 0, unseen=None, surfaces=None) -> StressResult:
    """Run ``steps`` vector steps of ``policy(task, state) -> actions`` on ``env`` (autoreset on).

    A ``ValueError`` from the fabric's barrier maps (a substep left the limits or entered an obstacle) is a
    violation: it is counted in ``raises`` and every sub-env is reset with a fresh seed. ``unseen(scene, q)``
    (optional; e.g. ``RobotReachTask.unseen_contacts``), called with the scene before a step and the configurations
    (B, n) it reached, gives (B,) bool: which collisions touched only what the fabric was not shown (a surface no
    camera saw); they are counted in ``violations`` and ``unseen`` too. ``surfaces`` (optional; an
    ``envs.surfaces.LinkSurfaces`` of the env's robot) measures the true body at every step's end: the link surfaces
    against the exact shapes, where the obstacles were then.
    """
    result = StressResult()
    env.reset(seed=seed)
    for t in range(steps):
        before = env.state
        actions = policy(env.task, before)
        try:
            _, _, terminated, truncated, info = env.step(actions.cpu().numpy())
        except ValueError:
            result.raises += 1
            env.reset(seed=seed + 1 + t)
            continue
        result.steps += env.num_envs
        result.violations += int((info["collision"] | info["joint_limit_violation"]).sum())
        q = torch.as_tensor(info["q"], dtype=before.q.dtype, device=before.q.device)  # the configurations reached
        if unseen is not None and bool(info["collision"].any()):
            result.unseen += int((unseen(before.scene, q).cpu().numpy() & info["collision"]).sum())
        result.struck += int(info["struck"].sum())
        if surfaces is not None:
            sets = before.scene.obstacles
            for _ in range(env.task.config.substeps):
                sets = advance(sets, env.task.config.dt)
            true = surfaces.clearance(env.task, env.task.sets(Scene(before.scene.goal, sets), "measured"), q)
            hit = (true <= 0).cpu().numpy() & ~info["struck"]
            result.surface_violations += int(hit.sum())
            result.min_surface_clearance = min(result.min_surface_clearance, float(true.min()))
        result.min_clearance = min(result.min_clearance, float(info["min_clearance"].min()))
        result.min_limit_margin = min(result.min_limit_margin, float(info["limit_margin"].min()))
        result.max_speed = max(result.max_speed, float(np.abs(info["qd"]).max()))
        result.successes += int(info["success"].sum())
        result.episodes += int((terminated | truncated).sum())
        result.substeps += int(info["substeps"].sum())
        result.max_substeps = max(result.max_substeps, int(info["substeps"].max()))
        result.stalled += int(info["stalled"].sum())
        result.rejected += int(info["rejected"].sum())
    return result


def first_episode_success(env: FabricVectorEnv, policy, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Run the first episodes of ``env``'s sub-envs seeded ``seed + i`` under ``policy(task, state)`` (on its task:
    ``envs.episodes.first_episodes``); returns success (N,) bool and whether the episode had a trap scene (N,) bool
    (its first obstacle slot, the trap's, is active)."""
    episodes = first_episodes(env.task, seed, env.num_envs, lambda state, obs: policy(env.task, state))
    return episodes.success.cpu().numpy(), episodes.start.scene.obstacles[0].active[:, 0].cpu().numpy()
