"""Deterministic evaluation of an agent (or the greedy "target = goal" policy) on seeded episodes.

Episode i of ``evaluate(..., episodes=N, seed=s)`` is the first episode of an env seeded s + i, whatever the
batching, so every agent evaluated with the same (N, s) meets the same goals, obstacles and starts.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from torchfabrics.envs.core import TARGET_MODES

GREEDY = "greedy"  # the policy "action 0": target = goal (the target modes only)
BATCH = 500  # sub-envs stepped together


@dataclass(frozen=True)
class Metrics:
    """Rates are shares of episodes; times in s, clearances in m (the env's own measurements)."""

    episodes: int
    success: float  # reached the goal (info["success"])
    collision: float  # had a step with info["collision"] (an obstacle or the floor)
    violation: float  # had a step with info["joint_limit_violation"]
    time_to_goal: float  # mean time of the successful episodes (nan if none)
    min_clearance: float  # mean over episodes of the smallest clearance (nan if no episode had obstacles)
    ep_return: float  # mean undiscounted return
    # the action's high-frequency energy: per episode the mean over its steps after the first of |a_t - a_(t-1)|^2 / 4
    # per action dimension (0: constant actions, 1: every entry flipping between -1 and 1), then the mean over
    # episodes (nan for runs evaluated before it was measured)
    action_roughness: float = math.nan

    def row(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class Policy(Protocol):
    """What the evaluation acts with: an SB3 model or ``train.rllib.RLlibPolicy``."""

    def predict(self, observation: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, Any]: ...


def _act(policy: Policy | str, obs: np.ndarray, action_dim: int) -> np.ndarray:
    if isinstance(policy, str):
        return np.zeros((obs.shape[0], action_dim), np.float32)
    return policy.predict(obs, deterministic=True)[0]


def _check_policy(policy: Policy | str, env_kwargs: dict[str, Any]) -> None:
    if isinstance(policy, str):
        if policy != GREEDY:
            raise ValueError(f"policy must be an SB3 model, an RLlibPolicy or {GREEDY!r}; got {policy!r}")
        mode = env_kwargs.get("action_mode", "target")
        if mode not in TARGET_MODES:
            raise ValueError("the greedy policy (action 0 = target at the goal) needs a target action mode, not "
                             f"action_mode={mode!r}")  # fmt: skip
    elif not callable(getattr(policy, "predict", None)):
        raise TypeError(f"policy must be an SB3 model, an RLlibPolicy or {GREEDY!r}; got {type(policy).__name__}")


def evaluate(policy: Policy | str, env_id: str, env_kwargs: dict[str, Any], episodes: int, seed: int) -> Metrics:
    """Run ``episodes`` seeded episodes (seeds ``seed`` .. ``seed + episodes - 1``) of ``env_id`` with
    ``env_kwargs`` under ``policy`` (a ``Policy``, acting deterministically, or ``GREEDY``)."""
    _check_policy(policy, env_kwargs)
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer; got {episodes!r}")
    parts = [_run(policy, env_id, env_kwargs, min(BATCH, episodes - k), seed + k) for k in range(0, episodes, BATCH)]
    columns = (np.concatenate(x) for x in zip(*parts, strict=True))  # per-episode arrays (episodes,)
    success, collision, violation, steps, clearance, returns, step_time, roughness = columns
    finite = np.isfinite(clearance)
    return Metrics(
        episodes=episodes,
        success=float(success.mean()),
        collision=float(collision.mean()),
        violation=float(violation.mean()),
        time_to_goal=float((steps * step_time)[success].mean()) if success.any() else math.nan,
        min_clearance=float(clearance[finite].mean()) if finite.any() else math.nan,
        ep_return=float(returns.mean()),
        action_roughness=float(roughness.mean()),
    )


def _run(policy, env_id: str, env_kwargs: dict[str, Any], n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Per-episode arrays (n,) of the first episodes of ``n`` sub-envs seeded ``seed + i``."""
    env = gym.make_vec(env_id, num_envs=n, **env_kwargs).unwrapped
    action_dim = env.single_action_space.shape[0]
    obs, _ = env.reset(seed=seed)
    active = np.ones(n, bool)
    success, collision, violation = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    steps, returns, clearance = np.zeros(n), np.zeros(n), np.full(n, np.inf)
    change, changes, previous = np.zeros(n), np.zeros(n), None  # summed squared action changes, their count
    for t in range(env.max_episode_steps):
        action = _act(policy, obs, action_dim)
        acted = np.clip(action, -1.0, 1.0)  # what the env acts on (it clips and flags the rest)
        if previous is not None:
            change += np.where(active, ((acted - previous) ** 2).mean(-1) / 4, 0.0)
            changes += active
        previous = acted
        obs, reward, terminated, truncated, info = env.step(action)
        returns += np.where(active, reward, 0.0)
        reached = active & info["success"]
        steps[reached] = t + 1
        success |= reached
        collision |= active & info["collision"]
        violation |= active & info["joint_limit_violation"]
        clearance = np.where(active, np.minimum(clearance, info["min_clearance"]), clearance)
        active &= ~(terminated | truncated)
        if not active.any():
            break
    env.close()
    step_time = np.full(n, env.task.config.dt * env.task.config.substeps)  # s per env step
    roughness = change / np.maximum(changes, 1)  # 0 for an episode of one step
    return success, collision, violation, steps, clearance, returns, step_time, roughness


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Write ``rows`` (dicts with the same keys) as a CSV file with a header."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def read_csv(path: Path) -> list[dict[str, float | str]]:
    """Rows of a CSV written by ``write_csv``; numeric fields as floats."""

    def number(v: str) -> float | str:
        try:
            return float(v)
        except ValueError:
            return v

    with path.open(newline="") as f:
        return [{k: number(v) for k, v in row.items()} for row in csv.DictReader(f)]
