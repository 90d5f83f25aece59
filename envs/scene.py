"""Scene geometry for the tasks and their samplers: sphere surface distances and fitting random circles.

``sphere_gap`` (``torchfabrics.components``) is the one surface-distance formula (clearances, scene sampling,
scripted policies, examples); ``sphere_gaps`` is its all-pairs layout.
"""

from __future__ import annotations

import torch
from torch import Tensor

from torchfabrics.components import sphere_gap


def span(u: Tensor, lo, hi) -> Tensor:
    """Uniform numbers u in [0, 1) mapped to [lo, hi) (elementwise; lo and hi broadcast)."""
    return lo + (hi - lo) * u


def centered(k: int, spacing: float, like: Tensor) -> Tensor:
    """k offsets (k,) ``spacing`` apart, centered on 0."""
    return spacing * (torch.arange(k, dtype=like.dtype, device=like.device) - 0.5 * (k - 1))


def sphere_gaps(points: Tensor, centers: Tensor, radii: Tensor, mask: Tensor, extra=None) -> Tensor:
    """``sphere_gap`` of every point (B, P, d) to every sphere (B, K, d), radii (B, K): (B, P, K), +inf where
    ``mask`` (B, K) is False; ``extra`` (P,): the points' own radii (spheres against spheres)."""
    gap = sphere_gap(points[:, :, None], centers[:, None], radii[:, None], mask[:, None])
    return gap if extra is None else gap - extra[:, None]


def fit_circles(
    centers: Tensor, radii: Tensor, mask: Tensor, first: int, free: Tensor, bound: Tensor, config
) -> tuple[Tensor, Tensor]:
    """Shrink circles ``first``.. K-1 in turn so each keeps ``config.free_margin`` to the ``free`` points
    (B, F, d), ``config.gap`` to the active circles before it and stays within ``bound`` (B, K) (the room
    walls or floor leave); drop those below ``config.extra_radius[0]``. Returns new radii (B, K), mask (B, K).
    No narrow passages or sharp wedges between random circles (traps are the scenes' purpose, not dead ends)."""
    radii, mask = radii.clone(), mask.clone()
    for k in range(first, centers.shape[1]):
        ck = centers[:, k : k + 1]  # (B, 1, d)
        others = torch.linalg.vector_norm(centers[:, :k] - ck, dim=-1) - radii[:, :k] - config.gap  # (B, k)
        others = torch.where(mask[:, :k], others, torch.full_like(others, float("inf"))).amin(-1)
        clear = torch.linalg.vector_norm(free - ck, dim=-1).amin(-1) - config.free_margin  # (B,)
        r = torch.minimum(torch.minimum(radii[:, k], bound[:, k]), torch.minimum(others, clear))
        keep = mask[:, k] & (r >= config.extra_radius[0])
        radii[:, k], mask[:, k] = torch.where(keep, r, radii[:, k]), keep
    return radii, mask
