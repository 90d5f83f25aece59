"""The episode loop on the pure core: seeded first episodes under a policy, step by step or as per-episode totals.

Episode i of ``first_episodes(task, seed, count, policy)`` is the first episode of an env seeded ``seed + i`` (the
vector env's ``reset(seed=seed)`` gives sub-env i the same), whatever the batching, so every policy evaluated
with the same (seed, count) meets the same goals, obstacles and starts.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor

from torchfabrics import tree

from .core import FabricTask, StepResult
from .rng import episode_key
from .state import State

Policy = Callable[[State, Tensor], Tensor]  # policy(state, observations (B, obs_dim)) -> actions (B, A)


class EpisodeStep(NamedTuple):
    """One step of a batch of episodes."""

    t: int  # the step's index (0: the first step after the reset)
    state: State  # the state the step was taken from
    result: StepResult  # the core's step: the state after it, observations, rewards, terminations, info
    active: Tensor  # (B,) bool: the episode was running when this step was taken
    ongoing: Tensor  # (B,) bool: it runs on after this step (not terminated, not at the time limit)


def episode_steps(task: FabricTask, keys: Tensor, policy: Policy) -> Iterator[EpisodeStep]:
    """The steps of the episodes reset with ``keys`` (B,) int64 under ``policy``, until every episode terminated or
    ``max_episode_steps`` passed. An ended episode's row keeps stepping (no autoreset) until all have ended."""
    state, obs = task.reset(keys)
    active = torch.ones(keys.shape[0], dtype=torch.bool, device=task.device)
    limit = task.config.max_episode_steps
    for t in range(limit):
        result = task.step(state, policy(state, obs))
        ongoing = active & ~result.terminated if t + 1 < limit else torch.zeros_like(active)
        yield EpisodeStep(t, state, result, active, ongoing)
        if not bool(ongoing.any()):
            return
        state, obs, active = result.state, result.observation, ongoing


@dataclass(frozen=True)
class Episodes:
    """Per-episode totals (E,) of first episodes (clearances in m, the env's own measurements)."""

    start: State  # the start states (their scenes: goals and obstacles)
    success: Tensor  # bool: reached the goal (info["success"])
    collision: Tensor  # bool: had a step with info["collision"] (an obstacle or the floor; avoidable)
    violation: Tensor  # bool: had a step with info["joint_limit_violation"]
    steps: Tensor  # int64: steps to the success (0 without one)
    returns: Tensor  # float64: the undiscounted return
    min_clearance: Tensor  # the smallest clearance over the episode (+inf without obstacles and floor)
    struck: Tensor  # bool: had a step with info["struck"] (a moving obstacle it could not escape)


def first_episodes(task: FabricTask, seed: int, count: int, policy: Policy, batch: int | None = None) -> Episodes:
    """The first episodes of ``count`` envs seeded ``seed`` .. ``seed + count - 1`` under ``policy``, ``batch`` (None:
    all) at a time."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be a positive integer; got {count!r}")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise ValueError(f"batch must be None or a positive integer; got {batch!r}")
    size = count if batch is None else batch
    parts = []
    for first in range(0, count, size):
        seeds = seed + first + torch.arange(min(size, count - first), dtype=torch.int64)
        parts.append(_totals(task, episode_key(seeds, torch.zeros_like(seeds)).to(task.device), policy))
    return tree.cat(parts)


def _totals(task: FabricTask, keys: Tensor, policy: Policy) -> Episodes:
    for step in episode_steps(task, keys, policy):
        info, active = step.result.info, step.active
        if step.t == 0:
            start, success, collision, violation, struck = step.state, *(torch.zeros_like(active) for _ in range(4))
            steps = torch.zeros(active.shape, dtype=torch.int64, device=active.device)
            returns = torch.zeros(active.shape, dtype=torch.float64, device=active.device)
            clearance = torch.full_like(info["min_clearance"], float("inf"))
        reached = active & info["success"]
        steps = torch.where(reached, step.t + 1, steps)
        success, collision = success | reached, collision | (active & info["collision"])
        violation = violation | (active & info["joint_limit_violation"])
        struck = struck | (active & info["struck"])
        returns = returns + torch.where(active, step.result.reward.double(), 0.0)
        clearance = torch.where(active, torch.minimum(clearance, info["min_clearance"]), clearance)
    return Episodes(start, success, collision, violation, steps, returns, clearance, struck)
