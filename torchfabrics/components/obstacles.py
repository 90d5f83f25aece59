"""Sphere (circle) obstacle avoidance: the distances of P points to K spheres as one barrier group.

Obstacles are per-call data (input ``"obstacles"``): a ``Spheres`` of centers (B, K, d), radii (B, K)
and an optional mask (B, K) for padding, so each batch entry may hold a different number of spheres.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from .._checks import check_tensor
from ..maps import Identity, Jacobians, TaskMap
from ..spec import mv
from .barrier import BarrierLeaf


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
        if not bool((r[active] > 0).all()):
            raise ValueError("obstacles.radii must be > 0 for every active (unmasked) sphere")

    @property
    def active(self) -> Tensor:
        """(B, K) bool."""
        return torch.ones_like(self.radii, dtype=torch.bool) if self.mask is None else self.mask

    def signed_distance(self, points: Tensor) -> Tensor:
        """Surface distance |p - c| - r for points (B, P, d) -> (B, P, K); +inf for masked spheres."""
        d = torch.linalg.vector_norm(points[:, :, None] - self.centers[:, None], dim=-1) - self.radii[:, None]
        return torch.where(self.active[:, None], d, torch.full_like(d, float("inf")))


class SphereDistance(TaskMap):
    """x_pk = |y_p - c_k| / r_k - 1 (eq. 139) for the P points y = points(q) (B, P*d): (B, P*K).

    ``radii`` (P,) makes the points spheres (e.g. a robot's collision spheres):
    x_pk = |y_p - c_k| / (r_k + radii_p) - 1.

    Analytic J and Jdot qd through the points map (static spheres). Masked spheres give x = 1, J = 0,
    so they contribute nothing. Raises if a point is inside an active sphere (x <= 0).
    """

    inputs = ("obstacles",)

    def __init__(self, points: TaskMap | None = None, dim: int = 2, radii=None):
        super().__init__()
        self.points, self.dim = Identity() if points is None else points, int(dim)
        if radii is not None:
            radii = torch.as_tensor(radii, dtype=torch.float64).flatten()
            if not bool((radii >= 0).all()):
                raise ValueError("radii of the points must be >= 0")
        self.register_buffer("radii", radii)

    def forward(self, q: Tensor, obstacles: Spheres) -> Tensor:
        return self.jacobians(q, torch.zeros_like(q), obstacles)[0]

    def evaluate(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None = None) -> Jacobians:
        if cache is not None and id(self) in cache:
            return cache[id(self)]
        out = self._distances(*self.points.evaluate(q, qd, inputs, cache), qd, inputs["obstacles"])
        if cache is not None:
            cache[id(self)] = out
        return out

    def jacobians(self, q: Tensor, qd: Tensor, obstacles: Spheres) -> Jacobians:
        return self.evaluate(q, qd, {"obstacles": obstacles})

    def _distances(self, y: Tensor, Jy: Tensor, Jydqd: Tensor, qd: Tensor, obs: Spheres) -> Jacobians:
        if not isinstance(obs, Spheres):
            raise TypeError(f"obstacles must be a torchfabrics.components.Spheres; got {type(obs).__name__}")
        B, d, n = y.shape[0], self.dim, qd.shape[-1]
        if obs.centers.shape[0] != B or obs.centers.shape[-1] != d:
            raise ValueError(f"obstacles.centers must have shape ({B}, K, {d}); got {tuple(obs.centers.shape)}")
        P = y.shape[-1] // d
        if self.radii is not None and self.radii.numel() != P:
            raise ValueError(f"radii must hold one radius per point ({P}); got {self.radii.numel()}")
        y, Jy, Jydqd = y.view(B, P, d), Jy.view(B, P, d, n), Jydqd.view(B, P, d)
        yd = mv(Jy, qd.unsqueeze(1).expand(B, P, n))  # (B, P, d)
        diff = y[:, :, None] - obs.centers.to(y)[:, None]  # (B, P, K, d)
        active = obs.active[:, None].expand(B, P, -1)  # (B, P, K)
        ones = torch.ones(active.shape, dtype=y.dtype, device=y.device)
        rho = torch.where(active, torch.sqrt((diff * diff).sum(-1)), ones)  # (B, P, K); 1 where masked (no 0/0)
        u = diff / rho.unsqueeze(-1)
        r = obs.radii.to(y)[:, None]  # (B, 1, K)
        r = r if self.radii is None else r + self.radii.to(y)[:, None]  # (B, P, K)
        r = torch.where(active, r, ones)  # masked padding may have radius 0
        x = torch.where(active, rho / r - 1, torch.ones_like(rho))
        if not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).flatten(1).any(-1)).flatten()[:8].tolist()
            raise ValueError(f"a point is inside an obstacle at batch entries {bad}")
        w = active / r  # 1/r, 0 where masked
        J = torch.einsum("bpkd,bpdn->bpkn", u, Jy) * w.unsqueeze(-1)  # (B, P, K, n)
        ud = (u * yd[:, :, None]).sum(-1)  # (B, P, K)
        curv = ((yd * yd).sum(-1, keepdim=True) - ud * ud) / rho + (u * Jydqd[:, :, None]).sum(-1)
        return x.reshape(B, -1), J.reshape(B, -1, n), (curv * w).reshape(B, -1)


class SphereObstacles(BarrierLeaf):
    """Obstacle avoidance for P points (``points`` map, default: q itself) against the input spheres.

    Barrier parameters as ``BarrierLeaf`` (paper Sec. 10.3.4: the same as the limits).
    """

    def __init__(self, points: TaskMap | None = None, dim: int = 2, radii=None, **barrier):
        super().__init__(SphereDistance(points, dim, radii), **barrier)
