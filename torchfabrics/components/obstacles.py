"""Sphere (circle) obstacle avoidance: the distances of P points to K spheres as one barrier group.

Obstacles are per-call data (input ``"obstacles"``): a ``Spheres`` of centers (B, K, d), radii (B, K)
and an optional mask (B, K) for padding, so each batch entry may hold a different number of spheres.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from ..checks import check_array, check_instance, check_int, check_tensor, data_checks
from ..jacobian import Linearization, PointRows, chain
from ..maps import Context, Identity, TaskMap, linearize
from .barrier import BarrierLeaf


def sphere_gap(points: Tensor, centers: Tensor, radii, mask: Tensor | None = None) -> Tensor:
    """Surface distances |p - c| - r (...) of points (..., d) to spheres with centers (..., d) and radii (...), all
    broadcast; +inf where ``mask`` (...) is False. Summed over d one coordinate at a time (a reduction over a last
    dim of 2 or 3 is several times slower). The one surface-distance formula of the library (envs included)."""
    comp = [(points[..., i] - centers[..., i]) ** 2 for i in range(points.shape[-1])]
    gap = torch.sqrt(sum(comp[1:], comp[0])) - radii
    return gap if mask is None else torch.where(mask, gap, float("inf"))


@dataclass(frozen=True)
class Spheres:
    """K spheres per batch entry: centers (B, K, d), radii (B, K) > 0 where mask (B, K) is True."""

    centers: Tensor
    radii: Tensor
    mask: Tensor | None = None

    def __post_init__(self) -> None:
        c = check_tensor(self.centers, "obstacles.centers", ("B", "K", "d"))
        r = check_tensor(self.radii, "obstacles.radii", (c.shape[0], c.shape[1]), like=c)
        if self.mask is not None:
            if not isinstance(self.mask, Tensor) or self.mask.dtype != torch.bool or self.mask.shape != r.shape:
                raise ValueError(f"obstacles.mask must be a bool tensor of shape {tuple(r.shape)}")
        active = torch.ones_like(r, dtype=torch.bool) if self.mask is None else self.mask
        if data_checks() and not bool((r[active] > 0).all()):
            raise ValueError("obstacles.radii must be > 0 for every active (unmasked) sphere")

    @property
    def active(self) -> Tensor:
        """(B, K) bool."""
        return torch.ones_like(self.radii, dtype=torch.bool) if self.mask is None else self.mask

    def signed_distance(self, points: Tensor) -> Tensor:
        """Surface distance |p - c| - r for points (B, P, d) -> (B, P, K); +inf for masked spheres."""
        return sphere_gap(points[:, :, None], self.centers[:, None], self.radii[:, None], self.active[:, None])


class SphereDistance(TaskMap):
    """x_pk = |y_p - c_k| / r_k - 1 (eq. 139) for the P points y = points(q) (B, P*d): (B, P*K).

    ``radii`` (P,) makes the points spheres (e.g. a robot's collision spheres):
    x_pk = |y_p - c_k| / (r_k + radii_p) - 1.

    Analytic J and Jdot qd through the points map (static spheres). Masked spheres give x = 1, J = 0,
    so they contribute nothing. Raises if a point is inside an active sphere (x <= 0).

    A node of the transform tree: row pk of J is u_pk^T / r_pk (u the unit direction from the sphere) on point p,
    so a fabric pulls the distances' spec to the points (3 x 3 blocks per point, ``PointRows``) and then once
    through the points' Jacobian, instead of forming the (B, P K, n) Jacobian.
    """

    inputs = ("obstacles",)

    def __init__(self, points: TaskMap | None = None, dim: int = 2, radii=None):
        super().__init__()
        check_instance(points, "points", TaskMap, optional=True)
        self.points, self.dim = Identity() if points is None else points, check_int(dim, "dim", 1)
        if radii is not None:
            radii = check_array(radii, "radii", None).flatten()
            if not bool((radii >= 0).all()):
                raise ValueError("radii of the points must be >= 0")
        self.register_buffer("radii", radii)

    def forward(self, q: Tensor, obstacles: Spheres) -> Tensor:
        """x (B, P*K)."""
        return linearize(self, q, torch.zeros_like(q), obstacles=obstacles).x

    def linearize(self, ctx: Context) -> Linearization:
        return self._distances(ctx(self.points), ctx.inputs["obstacles"])

    def _distances(self, points: Linearization, obs: Spheres) -> Linearization:
        if not isinstance(obs, Spheres):
            raise TypeError(f"obstacles must be a torchfabrics.components.Spheres; got {type(obs).__name__}")
        y, yd, Jydqd, Jy = points  # (B, P*d) each and the points' Jacobian
        B, d = y.shape[0], self.dim
        if obs.centers.shape[0] != B or obs.centers.shape[-1] != d:
            raise ValueError(f"obstacles.centers must have shape ({B}, K, {d}); got {tuple(obs.centers.shape)}")
        P = y.shape[-1] // d
        if self.radii is not None and self.radii.numel() != P:
            raise ValueError(f"radii must hold one radius per point ({P}); got {self.radii.numel()}")
        # component-major layouts, so that every op runs over contiguous (B, P) slabs: points (d, 1, B, P),
        # spheres (d, K, B, 1), point-sphere pairs (d, K, B, P)
        comp = lambda v: v.view(B, P, d).permute(2, 0, 1).contiguous().unsqueeze(1)  # noqa: E731  -> (d, 1, B, P)
        diff = comp(y) - obs.centers.to(y).permute(2, 1, 0).contiguous().unsqueeze(-1)  # (d, K, B, P)
        active = obs.active.T.unsqueeze(-1)  # (K, B, 1)
        rho = torch.where(active, torch.sqrt((diff * diff).sum(0)), 1.0)  # (K, B, P); 1 where masked (no 0/0)
        u = diff / rho
        r = obs.radii.to(y).T.unsqueeze(-1)  # (K, B, 1)
        r = torch.where(active, r if self.radii is None else r + self.radii.to(y), 1.0)  # masked padding: r may be 0
        x = torch.where(active, rho / r - 1, 1.0)  # (K, B, P)
        if data_checks() and not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).any(0).any(-1)).flatten()[:8].tolist()
            raise ValueError(f"a point is inside an obstacle at batch entries {bad}")
        w = active / r  # 1/r, 0 where masked
        vel = comp(yd)  # (d, 1, B, P)
        ud = (u * vel).sum(0)  # (K, B, P)
        curv = ((vel * vel).sum(0) - ud * ud) / rho + (u * comp(Jydqd)).sum(0)
        flat = lambda v: v.permute(1, 2, 0).reshape(B, P * v.shape[0])  # noqa: E731  (K, B, P) -> (B, P*K)
        return Linearization(flat(x), flat(ud * w), flat(curv * w), chain(PointRows(u * w), Jy))


class SphereObstacles(BarrierLeaf):
    """Obstacle avoidance for P points (``points`` map, default: q itself) against the input spheres.

    Barrier parameters as ``BarrierLeaf`` (paper Sec. 10.3.4: the same as the limits).
    """

    def __init__(self, points: TaskMap | None = None, dim: int = 2, radii=None, **barrier):
        super().__init__(SphereDistance(points, dim, radii), **barrier)
