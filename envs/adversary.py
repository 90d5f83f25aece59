"""A search-based adversary: hill climbing over open-loop action sequences that minimise the clearance.

For each of S scenes (reset keys) it keeps the best action sequence (T, A) found so far and, every round, tries
``population`` perturbations of it (Gaussian steps of ``sigma`` in the action box, some of them jumps to random
box corners), all S x population episodes in one batch on the pure core. A sequence's score is the smallest
clearance or limit margin (m or rad) its episode reached, over every substep, on the task's true geometry
(``FabricTask.clearance``: link segments for the planar arm, the covering spheres for the Panda). Violations
(score <= 0) and raises are counted, never hidden: with the fabric both must stay 0. In scenes with moving obstacles
an episode in which the robot was ``struck`` (a moving obstacle it could not escape, ``envs.core``) is counted apart
(``struck``), not as a violation.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .core import FabricTask


@dataclass
class AdversaryResult:
    """Totals of a search: episodes run, env steps, violating episodes (score <= 0, not struck), raises, the best
    (smallest) score per scene (S,) and overall, the score of the starting sequence (all zeros: the greedy policy)
    per scene, and the episodes in which the robot was struck (moving scenes)."""

    episodes: int
    steps: int
    violations: int
    raises: int
    best: torch.Tensor
    greedy: torch.Tensor
    struck: int = 0

    @property
    def min_score(self) -> float:
        return float(self.best.min())


def episode_scores(task: FabricTask, keys: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The smallest clearance / limit margin (B,) over the steps of each episode reset with ``keys`` (B,) under the
    open-loop ``actions`` (B, T, A) (the whole horizon, also after a success or violation; the start state, which
    no action chooses, is not scored)."""
    return _scores(task, keys, actions)[0]


def _scores(task: FabricTask, keys: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``episode_scores`` and whether each episode was struck (B,) bool."""
    state, _ = task.reset(keys)
    score = torch.full((keys.shape[0],), float("inf"), dtype=task.dtype, device=task.device)
    struck = torch.zeros(keys.shape[0], dtype=torch.bool, device=task.device)
    for t in range(actions.shape[1]):
        state, _, _, _, info = task.step(state, actions[:, t])
        score = torch.minimum(score, torch.minimum(info["min_clearance"], info["limit_margin"]))
        struck = struck | info["struck"]
    return score, struck


def hill_climb(
    task: FabricTask,
    scenes: int = 8,
    horizon: int = 40,
    rounds: int = 10,
    population: int = 16,
    sigma: float = 0.5,
    seed: int = 0,
) -> AdversaryResult:
    """Search ``rounds`` x ``population`` open-loop action sequences per scene (module docstring)."""
    gen = torch.Generator().manual_seed(seed)
    keys = torch.randint(0, 2**62, (scenes,), generator=gen)
    A, P = task.action_dim, population
    best = torch.zeros(scenes, horizon, A, dtype=task.dtype)
    result = AdversaryResult(0, 0, 0, 0, torch.full((scenes,), float("inf")), torch.zeros(scenes))
    for r in range(rounds + 1):
        if r == 0:
            cand = best[:, None]  # the greedy policy first
        else:
            noise = sigma * torch.randn(scenes, P, horizon, A, generator=gen, dtype=task.dtype)
            corners = 2.0 * torch.randint(0, 2, (scenes, P, horizon, A), generator=gen).to(task.dtype) - 1
            jump = torch.rand(scenes, P, horizon, 1, generator=gen, dtype=task.dtype) < 0.1
            cand = torch.where(jump, corners, best[:, None] + noise).clamp(-1.0, 1.0)
        p = cand.shape[1]
        try:
            score, struck = _scores(task, keys.repeat_interleave(p), cand.flatten(0, 1).to(task.device))
        except ValueError:
            result.raises += 1
            continue
        score, struck = score.cpu().view(scenes, p).to(result.best.dtype), struck.cpu().view(scenes, p)
        result.episodes, result.steps = result.episodes + scenes * p, result.steps + scenes * p * horizon
        result.violations += int(((score <= 0) & ~struck).sum())
        result.struck += int(struck.sum())
        if r == 0:
            result.greedy = score[:, 0].clone()
        top, arg = score.min(1)
        better = top < result.best
        result.best = torch.where(better, top, result.best)
        best = torch.where(better[:, None, None], cand[torch.arange(scenes), arg], best)
    return result
