"""Self-collision avoidance: the scaled distances of sphere pairs on a robot as one barrier group."""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_instance, check_int, check_positive, data_checks
from ..jacobian import DenseJacobian, Linearization
from ..maps import Context, TaskMap, linearize
from .barrier import BarrierLeaf, DistanceMap, DistanceRows


class SelfCollisionDistance(DistanceMap):
    """x_c = |y_i - y_j| / (r_i + r_j) - 1 for the C sphere pairs (i, j) = ``pairs[c]``: (B, C).

    ``points`` maps q to the S sphere centers (B, dim * S) (e.g. ``robot.collision_points()``), ``radii`` (S,)
    and ``pairs`` (C, 2) index them. x > 0 while the spheres are apart; raises if a pair touches (x <= 0).
    Analytic J and Jdot qd through the points map.

    ``activation`` (m): only the pairs whose surfaces are within it in some batch entry are evaluated (all of them
    when compiling), each as whole (B,) rows gathered once; the switched barrier is exactly zero beyond it
    (``BarrierLeaf``), so the far rows of a taken pair add nothing. The report keeps every pair (x, xd of all C
    pairs: a few operations each).
    """

    def __init__(self, points: TaskMap, radii, pairs, dim: int = 3, activation: float | None = None):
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
        self.points, self.dim, self.inputs, self.defaults = points, int(dim), points.inputs, points.defaults
        self.register_buffer("pairs", pairs)
        self.register_buffer("scale", 1 / (radii[pairs[:, 0]] + radii[pairs[:, 1]]))  # (C,) 1 / (r_i + r_j)
        self.S = S
        self.activation = None if activation is None else check_positive(activation, "activation")

    def forward(self, q: Tensor, **inputs: Tensor) -> Tensor:
        """x (B, m)."""
        return linearize(self, q, torch.zeros_like(q), **inputs).x

    def rows(self, ctx: Context) -> DistanceRows:
        return ctx.shared(self, lambda: self._rows(ctx), "rows")

    def layout(self, ctx: Context) -> tuple[Tensor, object]:
        """The sphere centers' positions, velocities and Jdot qd as Z (3, d, S, B) (component-major and batch-last,
        so that pairs are gathered as whole rows of B and every op runs over contiguous (C, B) slabs) and their
        Jacobian."""
        y, yd, Jydqd, Jy = ctx(self.points)  # (B, dS) each and the points' Jacobian
        B, d = y.shape[0], self.dim
        if y.shape[-1] != d * self.S:
            raise ValueError(f"points gave {y.shape[-1]} coordinates; expected dim * S = {d * self.S}")
        return torch.stack([y, yd, Jydqd]).view(3, B, self.S, d).permute(0, 3, 2, 1).contiguous(), Jy

    def _rows(self, ctx: Context) -> DistanceRows:
        Z, Jy = self.layout(ctx)
        B, i, j, scale = Z.shape[-1], self.pairs[:, 0], self.pairs[:, 1], self.scale.to(Z)
        if self.activation is None or torch.compiler.is_compiling():  # compiled: every pair, the switch zeroes far ones
            lin = self.evaluate(ctx, Z, Jy, i, j, scale)
            return DistanceRows(lin, (1 / scale).expand_as(lin.x))
        # screening: every pair's x and xd (the report), then the rows of the pairs near in some batch entry
        diff, vel = Z[:2].index_select(2, i) - Z[:2].index_select(2, j)  # (d, C, B) each
        rho = torch.sqrt((diff * diff).sum(0))  # (C, B)
        x_all = rho * scale[:, None] - 1
        self._check_apart(x_all)
        xd_all = (diff * vel).sum(0) / rho * scale[:, None]  # (C, B)
        near = (x_all / scale[:, None] < self.activation).any(-1)  # (C,)
        taken = None if bool(near.all()) else torch.nonzero(near).flatten()  # (C',)
        if taken is not None:
            i, j, scale = i[taken], j[taken], scale[taken]
        lin = self.evaluate(ctx, Z, Jy, i, j, scale)

        def report(energies: Tensor) -> tuple[Tensor, Tensor, Tensor]:
            if taken is not None:  # the pairs not taken are beyond the activation distance in every row: energy 0
                energies = energies.new_zeros(B, self.pairs.shape[0]).index_copy(1, taken, energies)
            return x_all.T, xd_all.T, energies

        return DistanceRows(lin, (1 / scale).expand_as(lin.x), report)

    def evaluate(self, ctx: Context, Z: Tensor, Jy, i: Tensor, j: Tensor, scale: Tensor) -> Linearization:
        """The rows (B, C') of the pairs (i, j) (C',) with ``scale`` (C',) = 1 / (r_i + r_j), from ``layout``'s Z
        and Jacobian."""
        B, n, d = Z.shape[-1], ctx.q.shape[-1], self.dim
        Zi = Z.index_select(2, i)  # (3, d, C', B)
        diff, vel, curv = Zi - Z.index_select(2, j)  # (d, C', B) each
        rho = torch.sqrt((diff * diff).sum(0))  # (C', B)
        scale = scale[:, None]  # (C', 1)
        x = rho * scale - 1
        self._check_apart(x)
        u = diff * (scale / rho)  # (d, C', B): the unit directions over r_i + r_j, the rows of J in point space
        if hasattr(self.points, "projected"):  # chain points: u^T (J_i - J_j) without gathering J per pair
            J = self.points.projected(ctx, Zi[0].mT, u.mT, i, j)  # (B, C', n)
        else:
            Jy = Jy.dense().view(B, self.S, d, n)
            dJ = Jy.index_select(1, i) - Jy.index_select(1, j)  # (B, C', d, n)
            J = torch.einsum("dcb,bcdn->bcn", u, dJ)
        uv = (u * vel).sum(0)  # xd (C', B)
        Jdqd = ((vel * vel).sum(0) * scale * scale - uv * uv) / (rho * scale) + (u * curv).sum(0)
        return Linearization(x.T.contiguous(), uv.T.contiguous(), Jdqd.T.contiguous(), DenseJacobian(J))

    @staticmethod
    def _check_apart(x: Tensor) -> None:
        """Raise if a pair touches or overlaps (x (C, B) <= 0)."""
        if data_checks() and not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).any(0)).flatten()[:8].tolist()
            raise ValueError(f"self-collision: a sphere pair touches or overlaps at batch entries {bad}")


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
    """Self-collision avoidance for the sphere ``pairs`` of a robot (barrier parameters as ``BarrierLeaf``;
    ``activation`` as ``SelfCollisionDistance``)."""

    def __init__(self, points: TaskMap, radii, pairs, dim: int = 3, activation: float | None = None, **barrier):
        super().__init__(SelfCollisionDistance(points, radii, pairs, dim, activation), **barrier)
