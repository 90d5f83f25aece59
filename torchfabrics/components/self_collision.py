"""Self-collision avoidance: the scaled distances of sphere pairs on a robot as one barrier group."""

from __future__ import annotations

import torch
from torch import Tensor

from ..maps import Jacobians, TaskMap
from ..spec import mv
from .barrier import BarrierLeaf


class SelfCollisionDistance(TaskMap):
    """x_c = |y_i - y_j| / (r_i + r_j) - 1 for the C sphere pairs (i, j) = ``pairs[c]``: (B, C).

    ``points`` maps q to the S sphere centers (B, dim * S) (e.g. ``robot.collision_points()``), ``radii`` (S,)
    and ``pairs`` (C, 2) index them. x > 0 while the spheres are apart; raises if a pair touches (x <= 0).
    Analytic J and Jdot qd through the points map.
    """

    def __init__(self, points: TaskMap, radii, pairs, dim: int = 3):
        super().__init__()
        radii = torch.as_tensor(radii, dtype=torch.float64).flatten()
        pairs = torch.as_tensor(pairs, dtype=torch.long)
        S = radii.numel()
        if not bool((radii > 0).all()):
            raise ValueError("radii must be > 0")
        if pairs.ndim != 2 or pairs.shape[1] != 2 or pairs.shape[0] == 0:
            raise ValueError(f"pairs must have shape (C, 2) with C >= 1; got {tuple(pairs.shape)}")
        if not bool(((pairs >= 0) & (pairs < S)).all()) or bool((pairs[:, 0] == pairs[:, 1]).any()):
            raise ValueError(f"pairs must index two different spheres in [0, {S})")
        if getattr(points, "dim", None) not in (None, dim * S):
            raise ValueError(f"points must give dim * S = {dim * S} coordinates (S = {S} radii); got {points.dim}")
        self.points, self.dim, self.inputs = points, int(dim), points.inputs
        self.register_buffer("pairs", pairs)
        self.register_buffer("scale", 1 / (radii[pairs[:, 0]] + radii[pairs[:, 1]]))  # (C,) 1 / (r_i + r_j)
        self.S = S

    def forward(self, q: Tensor, **inputs: Tensor) -> Tensor:
        return self.evaluate(q, torch.zeros_like(q), inputs)[0]

    def jacobians(self, q: Tensor, qd: Tensor, **inputs: Tensor) -> Jacobians:
        return self.evaluate(q, qd, inputs)

    def evaluate(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None = None) -> Jacobians:
        if cache is not None and id(self) in cache:
            return cache[id(self)]
        y, Jy, Jydqd = self.points.evaluate(q, qd, inputs, cache)  # (B, dS), (B, dS, n), (B, dS)
        B, n, d = q.shape[0], q.shape[-1], self.dim
        if y.shape[-1] != d * self.S:
            raise ValueError(f"points gave {y.shape[-1]} coordinates; expected dim * S = {d * self.S}")
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        Z = torch.stack([y, mv(Jy, qd), Jydqd], -1).view(B, self.S, d, 3)  # positions, velocities, Jdot qd
        Zi = Z.index_select(1, i)  # (B, C, d, 3)
        diff, vel, curv = (Zi - Z.index_select(1, j)).unbind(-1)  # (B, C, d) each
        rho = torch.sqrt((diff * diff).sum(-1))  # (B, C)
        scale = self.scale.to(y)
        x = rho * scale - 1
        if not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).any(-1)).flatten()[:8].tolist()
            raise ValueError(f"self-collision: a sphere pair touches or overlaps at batch entries {bad}")
        u = diff / rho.unsqueeze(-1)
        if hasattr(self.points, "projected"):  # chain points: u^T (J_i - J_j) without gathering J per pair
            J = self.points.projected(q, qd, Zi[..., 0], u, i, j, cache) * scale[:, None]  # (B, C, n)
        else:
            Jy = Jy.view(B, self.S, d, n)
            J = torch.einsum("bcd,bcdn->bcn", u, Jy.index_select(1, i) - Jy.index_select(1, j)) * scale[:, None]
        uv = (u * vel).sum(-1)
        Jdqd = (((vel * vel).sum(-1) - uv * uv) / rho + (u * curv).sum(-1)) * scale
        out = (x, J, Jdqd)
        if cache is not None:
            cache[id(self)] = out
        return out


class SelfCollision(BarrierLeaf):
    """Self-collision avoidance for the sphere ``pairs`` of a robot (barrier parameters as ``BarrierLeaf``)."""

    def __init__(self, points: TaskMap, radii, pairs, dim: int = 3, **barrier):
        super().__init__(SelfCollisionDistance(points, radii, pairs, dim), **barrier)
