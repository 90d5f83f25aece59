"""Segment (link) obstacle avoidance: the distances of S straight segments to K spheres as one barrier group.

A robot's straight links are segments between points of a points map (for a planar arm: its joints, see
``PlanarArm.link_segments``). Sample points on a link miss the link between them; the segment distance is the
distance of the link's closest point to the sphere's center, so the whole link stays out.

For the segment from a to b (d = b - a) and a sphere of center c and radius r:

    t* = clamp((c - a) . d / |d|^2, 0, 1),   p = a + t* d,   w = p - c,   rho = |w|,   x = rho / r - 1,

the scaling of ``SphereDistance`` (eq. 139: x = 0 on the surface, 1 at one radius from it), so the barrier
constants keep their meaning: x is the sphere distance of the closest point p. By the envelope theorem
(w . d = 0 for an interior t*; t* constant where clamped) J = u^T ((1 - t*) J_a + t* J_b) / r, u = w / rho:
the Jacobian of the material point at t* held fixed. Jdot qd needs t*'s rate,
td = -(v_t . d + w . dd) / |d|^2 inside (0, 1), 0 where clamped (v_t = (1 - t*) v_a + t* v_b, dd = v_b - v_a):

    Jdot qd = [(|v_t|^2 - (u . v_t)^2 - td^2 |d|^2) / rho + u . ((1 - t*) (Jdot qd)_a + t* (Jdot qd)_b)] / r.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import data_checks
from ..jacobian import DenseJacobian, Linearization
from ..maps import Context, TaskMap, linearize
from .barrier import BarrierLeaf
from .shapes import Spheres


def closest_on_segments(a: Tensor, b: Tensor, centers: Tensor) -> tuple[Tensor, Tensor]:
    """The closest points of segments a -> b (B, S, d) to the points ``centers`` (B, K, d): t* (B, S, K) in
    [0, 1] and the points a + t* (b - a) (B, S, K, d). A zero-length segment gives t* = 0."""
    seg = b - a  # (B, S, d)
    length2 = (seg * seg).sum(-1)  # (B, S)
    rel = centers[:, None] - a[:, :, None]  # (B, S, K, d)
    along = (rel * seg[:, :, None]).sum(-1)  # (B, S, K)
    t = (along / torch.where(length2 > 0, length2, 1.0)[..., None]).clamp(0.0, 1.0)
    return t, a[:, :, None] + t[..., None] * seg[:, :, None]


def segment_gaps(a: Tensor, b: Tensor, centers: Tensor, radii: Tensor, mask: Tensor) -> Tensor:
    """Surface distances min_t |a + t (b - a) - c| - r (B, S, K) of segments a -> b (B, S, d) to spheres of
    centers (B, K, d) and radii (B, K); +inf where ``mask`` (B, K) is False. Metres, negative inside."""
    _, p = closest_on_segments(a, b, centers)
    diff = p - centers[:, None]
    gap = torch.sqrt((diff * diff).sum(-1)) - radii[:, None]
    return torch.where(mask[:, None], gap, float("inf"))


class SegmentDistance(TaskMap):
    """x_sk = min_t |a_s + t (b_s - a_s) - c_k| / r_k - 1 (see the module docstring) for the S segments
    (a_s, b_s) = (y_i, y_j), (i, j) = ``segments[s]``, between the points y = points(q) (B, V*d): (B, S*K),
    rows in (s, k) order.

    ``segments`` (S, 2) indexes the points; default: the polyline (0, 1), (1, 2), ..., (V-2, V-1).
    ``radii`` (S,) makes the segments capsules: x_sk = rho_sk / (r_k + radii_s) - 1.

    Analytic J and Jdot qd through the points map (static spheres). Masked spheres give x = 1, J = 0,
    Jdot qd = 0, so they contribute nothing. Raises if a segment enters an active sphere (x <= 0).
    """

    def __init__(self, points: TaskMap, segments=None, dim: int = 2, radii=None):
        super().__init__()
        self.points, self.dim = points, int(dim)
        self.inputs = tuple(dict.fromkeys(("obstacles",) + tuple(points.inputs)))
        if segments is not None:
            segments = torch.as_tensor(segments, dtype=torch.long)
            if segments.ndim != 2 or segments.shape[1] != 2 or segments.shape[0] == 0:
                raise ValueError(f"segments must have shape (S, 2) with S >= 1; got {tuple(segments.shape)}")
            if bool((segments < 0).any()) or bool((segments[:, 0] == segments[:, 1]).any()):
                raise ValueError("segments must index two different points (indices >= 0)")
        self.register_buffer("segments", segments)
        self.top = None if segments is None else int(segments.max())  # the largest point index (a plain int)
        if radii is not None:
            radii = torch.as_tensor(radii, dtype=torch.float64).flatten()
            if not bool((radii >= 0).all()):
                raise ValueError("radii of the segments must be >= 0")
            if segments is not None and radii.numel() != segments.shape[0]:
                raise ValueError(f"radii must hold one radius per segment ({segments.shape[0]}); got {radii.numel()}")
        self.register_buffer("radii", radii)

    def forward(self, q: Tensor, **inputs: Tensor) -> Tensor:
        """x (B, S*K)."""
        return linearize(self, q, torch.zeros_like(q), **inputs).x

    def _pairs(self, V: int, device) -> tuple[Tensor, Tensor]:
        if self.segments is None:
            if V < 2:
                raise ValueError(f"a polyline needs >= 2 points; the points map gave {V}")
            i = torch.arange(V - 1, device=device)
            return i, i + 1
        if self.top >= V:
            raise ValueError(f"segments index points in [0, {V}); the points map gave {V}")
        return self.segments[:, 0], self.segments[:, 1]

    def linearize(self, ctx: Context) -> Linearization:
        obs = ctx.inputs["obstacles"]
        if not isinstance(obs, Spheres):
            raise TypeError(f"obstacles must be a torchfabrics.components.Spheres; got {type(obs).__name__}")
        y, yd, Jydqd, Jy = ctx(self.points)  # (B, V*d) each and the points' Jacobian
        B, n, d = y.shape[0], ctx.q.shape[-1], self.dim
        if y.ndim != 2 or y.shape[-1] % d:
            raise ValueError(f"points must map to (B, V*{d}); got {tuple(y.shape)}")
        if obs.centers.shape[0] != B or obs.centers.shape[-1] != d:
            raise ValueError(f"obstacles.centers must have shape ({B}, K, {d}); got {tuple(obs.centers.shape)}")
        V = y.shape[-1] // d
        i, j = self._pairs(V, y.device)
        S = i.numel()
        if self.radii is not None and self.radii.numel() != S:
            raise ValueError(f"radii must hold one radius per segment ({S}); got {self.radii.numel()}")
        # component-major: vertices (d, B, V), segments (d, B, S, 1), spheres (d, B, 1, K), pairs (d, B, S, K)
        Y = torch.stack([y, yd, Jydqd]).view(3, B, V, d).permute(0, 3, 1, 2)  # (3, d, B, V)
        (a, va, ca), (b, vb, cb) = Y.index_select(3, i).unsqueeze(-1), Y.index_select(3, j).unsqueeze(-1)
        seg, segd = b - a, vb - va  # (d, B, S, 1)
        length2 = (seg * seg).sum(0)  # (B, S, 1)
        length2 = torch.where(length2 > 0, length2, 1.0)  # a zero-length segment: t* = 0 (a point)
        c = obs.centers.to(y).permute(2, 0, 1).unsqueeze(2)  # (d, B, 1, K)
        raw = ((c - a) * seg).sum(0) / length2  # (B, S, K)
        t = raw.clamp(0.0, 1.0)
        w = a + t * seg - c  # (d, B, S, K): from the sphere's center to the closest point
        active = obs.active[:, None]  # (B, 1, K)
        rho = torch.where(active, torch.sqrt((w * w).sum(0)), 1.0)  # 1 where masked (no 0/0)
        r = obs.radii.to(y)[:, None]  # (B, 1, K)
        r = r if self.radii is None else r + self.radii.to(y)[:, None]
        r = torch.where(active, r, 1.0)  # masked padding: r may be 0
        x = torch.where(active, rho / r - 1, 1.0)  # (B, S, K)
        if data_checks() and not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).flatten(1).any(-1)).flatten()[:8].tolist()
            raise ValueError(f"a segment is inside an obstacle at batch entries {bad}")
        u = w * (active / (rho * r))  # (d, B, S, K): the unit direction over r, 0 where masked
        vt = va + t * segd  # velocity of the material point at t* (held fixed)
        td = torch.where((raw > 0) & (raw < 1), -((vt * seg).sum(0) + (w * segd).sum(0)) / length2, 0.0)
        uv = (u * vt).sum(0)  # xd = u . v_t / r
        curv = (((vt * vt).sum(0) - td * td * length2) / r - uv * uv * r) / rho
        curv = torch.where(active, curv, 0.0) + (u * (ca + t * (cb - ca))).sum(0)
        # J rows: u^T ((1 - t*) J_a + t* J_b) / r
        Jp = Jy.dense().view(B, V, d, n)
        Ja, Jb = Jp.index_select(1, i), Jp.index_select(1, j)  # (B, S, d, n)
        ub = u * t  # (d, B, S, K)
        ua = u - ub
        J = sum(ua[e][..., None] * Ja[:, :, None, e] + ub[e][..., None] * Jb[:, :, None, e] for e in range(d))
        flat = lambda v: v.reshape(B, S * v.shape[-1])  # noqa: E731  (B, S, K) -> (B, S*K)
        return Linearization(flat(x), flat(uv), flat(curv), DenseJacobian(J.reshape(B, -1, n)))


class SegmentObstacles(BarrierLeaf):
    """Obstacle avoidance for the segments between the points of ``points`` (see ``SegmentDistance``) against
    the input spheres. Barrier parameters as ``BarrierLeaf`` (the same as ``SphereObstacles``)."""

    def __init__(self, points: TaskMap, segments=None, dim: int = 2, radii=None, **barrier):
        super().__init__(SegmentDistance(points, segments, dim, radii), **barrier)
