"""Self-collision avoidance: the scaled distances of sphere pairs on a robot as one barrier group."""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_instance, check_int, data_checks
from ..jacobian import DenseJacobian, Linearization
from ..maps import Context, TaskMap, linearize
from .barrier import BarrierLeaf


class SelfCollisionDistance(TaskMap):
    """x_c = |y_i - y_j| / (r_i + r_j) - 1 for the C sphere pairs (i, j) = ``pairs[c]``: (B, C).

    ``points`` maps q to the S sphere centers (B, dim * S) (e.g. ``robot.collision_points()``), ``radii`` (S,)
    and ``pairs`` (C, 2) index them. x > 0 while the spheres are apart; raises if a pair touches (x <= 0).
    Analytic J and Jdot qd through the points map.
    """

    def __init__(self, points: TaskMap, radii, pairs, dim: int = 3):
        super().__init__()
        check_instance(points, "points", TaskMap)
        dim = check_int(dim, "dim", 1)
        radii = check_array(radii, "radii", None).flatten()
        S = radii.numel()
        if not bool((radii > 0).all()):
            raise ValueError("radii must be > 0")
        pairs = _pairs(pairs)
        if pairs.ndim != 2 or pairs.shape[1] != 2:
            raise ValueError(f"pairs must have shape (C, 2) (C = 0: no pair); got {tuple(pairs.shape)}")
        if not bool(((pairs >= 0) & (pairs < S)).all()) or bool((pairs[:, 0] == pairs[:, 1]).any()):
            raise ValueError(f"pairs must index two different spheres in [0, {S})")
        if getattr(points, "dim", None) not in (None, dim * S):
            raise ValueError(f"points must give dim * S = {dim * S} coordinates (S = {S} radii); got {points.dim}")
        self.points, self.dim, self.inputs = points, int(dim), points.inputs
        self.register_buffer("pairs", pairs)
        self.register_buffer("scale", 1 / (radii[pairs[:, 0]] + radii[pairs[:, 1]]))  # (C,) 1 / (r_i + r_j)
        self.S = S

    def forward(self, q: Tensor, **inputs: Tensor) -> Tensor:
        """x (B, C)."""
        return linearize(self, q, torch.zeros_like(q), **inputs).x

    def linearize(self, ctx: Context) -> Linearization:
        y, yd, Jydqd, Jy = ctx(self.points)  # (B, dS) each and the points' Jacobian
        B, n, d = y.shape[0], ctx.q.shape[-1], self.dim
        if y.shape[-1] != d * self.S:
            raise ValueError(f"points gave {y.shape[-1]} coordinates; expected dim * S = {d * self.S}")
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        # (3 kinds, d, S, B): positions, velocities, Jdot qd, component-major and batch-last, so that the pairs
        # are gathered as whole rows of B and every op runs over contiguous (C, B) slabs
        Z = torch.stack([y, yd, Jydqd]).view(3, B, self.S, d).permute(0, 3, 2, 1).contiguous()
        Zi = Z.index_select(2, i)  # (3, d, C, B)
        diff, vel, curv = Zi - Z.index_select(2, j)  # (d, C, B) each
        rho = torch.sqrt((diff * diff).sum(0))  # (C, B)
        scale = self.scale.to(y)[:, None]  # (C, 1)
        x = rho * scale - 1
        if data_checks() and not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).any(0)).flatten()[:8].tolist()
            raise ValueError(f"self-collision: a sphere pair touches or overlaps at batch entries {bad}")
        u = diff * (scale / rho)  # (d, C, B): the unit directions over r_i + r_j, the rows of J in point space
        if hasattr(self.points, "projected"):  # chain points: u^T (J_i - J_j) without gathering J per pair
            J = self.points.projected(ctx, Zi[0].mT, u.mT, i, j)  # (B, C, n)
        else:
            Jy = Jy.dense().view(B, self.S, d, n)
            dJ = Jy.index_select(1, i) - Jy.index_select(1, j)  # (B, C, d, n)
            J = torch.einsum("dcb,bcdn->bcn", u, dJ)
        uv = (u * vel).sum(0)  # xd (C, B)
        Jdqd = ((vel * vel).sum(0) * scale * scale - uv * uv) / (rho * scale) + (u * curv).sum(0)
        return Linearization(x.T.contiguous(), uv.T.contiguous(), Jdqd.T.contiguous(), DenseJacobian(J))


def _pairs(pairs) -> torch.Tensor:
    """Sphere index pairs as a long tensor; non-integer indices raise instead of being truncated."""
    try:
        values = torch.as_tensor(pairs)
    except (TypeError, ValueError, RuntimeError) as error:
        raise TypeError(f"pairs must be an integer array of shape (C, 2); got {pairs!r} ({error})") from None
    if values.numel() == 0:  # [] or (0, 2): no pair
        return torch.zeros(0, 2, dtype=torch.long)
    if values.is_floating_point() or values.is_complex() or values.dtype == torch.bool:
        raise TypeError(f"pairs must hold integer sphere indices; got dtype {values.dtype}")
    return values.to(torch.long)


class SelfCollision(BarrierLeaf):
    """Self-collision avoidance for the sphere ``pairs`` of a robot (barrier parameters as ``BarrierLeaf``)."""

    def __init__(self, points: TaskMap, radii, pairs, dim: int = 3, **barrier):
        super().__init__(SelfCollisionDistance(points, radii, pairs, dim), **barrier)
