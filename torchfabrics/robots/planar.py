"""Planar n-link arms (Sec. 10.4-10.5) with analytic forward kinematics, Jacobians and curvature."""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_int, check_tensor
from ..components.segments import SegmentDistance
from ..jacobian import DenseJacobian, Linearization
from ..maps import Context, TaskMap, linearize
from ..spec import mv


class PlanarPoints(TaskMap):
    """Points on a planar arm: x (B, 2P), point p at distance ``offsets[p]`` along link ``links[p]``.

    With theta_i = q_1 + ... + q_i and e_i = (cos theta_i, sin theta_i), a point is sum_i c_pi e_i
    with c_pi = l_i (i < link), offset (i = link), 0 (i > link). Analytic J and Jdot qd.
    """

    def __init__(self, lengths, links, offsets, base=(0.0, 0.0)):
        super().__init__()
        lengths = check_array(lengths, "lengths", None).flatten()
        links = check_array(links, "links", None).flatten()
        if not bool((links == links.round()).all()):
            raise ValueError(f"links must be integer link indices; got {links.tolist()}")
        links = links.long()
        offsets = check_array(offsets, "offsets", None).flatten()
        n = lengths.numel()
        if links.shape != offsets.shape or not bool(((links >= 0) & (links < n)).all()):
            raise ValueError(f"links must be indices in [0, {n}) with one offset each")
        idx = torch.arange(n)
        coef = torch.where(idx < links[:, None], lengths, torch.zeros(()).double())
        coef = torch.where(idx == links[:, None], offsets[:, None], coef)  # (P, n)
        self.register_buffer("coef", coef)
        self.register_buffer("base", check_array(base, "base", (2,)))
        self.n = n

    def forward(self, q: Tensor) -> Tensor:
        """The points (B, 2P)."""
        return linearize(self, q, torch.zeros_like(q)).x

    def linearize(self, ctx: Context) -> Linearization:
        q, qd = ctx.q, ctx.qd
        check_tensor(q, "q", ("B", self.n), finite=False)
        B = q.shape[0]
        theta, thetad = q.cumsum(-1), qd.cumsum(-1)  # (B, n)
        c, s = theta.cos(), theta.sin()
        coef = self.coef.to(q)  # (P, n)
        e = torch.stack([c, s], -1)  # (B, n, 2)
        eperp = torch.stack([-s, c], -1)
        x = torch.einsum("pi,bid->bpd", coef, e) + self.base.to(q)
        # d point / d q_k = sum_{i >= k} c_pi e_i^perp
        tail = torch.einsum("pi,bid->bpid", coef, eperp).flip(2).cumsum(2).flip(2)  # (B, P, n, 2)
        P = coef.shape[0]  # explicit sizes: B may be 0
        J = tail.permute(0, 1, 3, 2).reshape(B, 2 * P, self.n)  # (B, 2P, n)
        Jdqd = -torch.einsum("pi,bid,bi->bpd", coef, e, thetad * thetad)
        return Linearization(x.reshape(B, 2 * P), mv(J, qd), Jdqd.reshape(B, 2 * P), DenseJacobian(J))


class PlanarArm:
    """An n-link planar arm: link ``lengths`` (n,), joint limits ``lower``/``upper`` (n,), base point.

    Paper Sec. 10.4 uses a 3-link arm.
    """

    def __init__(self, lengths=(1.0, 1.0, 1.0), lower=None, upper=None, base=(0.0, 0.0)):
        self.lengths = check_array(lengths, "lengths", None).flatten()
        if self.lengths.numel() == 0 or not bool((self.lengths > 0).all()):
            raise ValueError(f"lengths must be positive; got {self.lengths.tolist()}")
        self.n = self.lengths.numel()
        full = torch.full((self.n,), torch.pi, dtype=torch.float64)
        self.lower = -full if lower is None else _limits(lower, "lower")
        self.upper = full if upper is None else _limits(upper, "upper")
        if self.lower.shape != (self.n,) or self.upper.shape != (self.n,) or not bool((self.lower < self.upper).all()):
            raise ValueError(f"lower and upper must have shape ({self.n},) with lower < upper")
        self.base = tuple(check_array(base, "base", (2,)).tolist())

    def points(self, links, offsets) -> PlanarPoints:
        """A map to points at ``offsets`` along ``links`` (B, 2P)."""
        return PlanarPoints(self.lengths, links, offsets, self.base)

    def end_effector(self) -> PlanarPoints:
        """The tip of the last link (B, 2)."""
        return self.points([self.n - 1], [float(self.lengths[-1])])

    def joint_points(self) -> PlanarPoints:
        """The base, the joints and the tip (B, 2 (n + 1)): the vertices of the arm's polyline."""
        return self.points([0, *range(self.n)], [0.0, *(float(length) for length in self.lengths)])

    def link_segments(self, radii=None) -> SegmentDistance:
        """The scaled distances of the n links, as segments between the joints, to the input spheres
        (B, n K) (``SegmentDistance``; ``radii`` (n,): link half-widths, making the links capsules)."""
        return SegmentDistance(self.joint_points(), dim=2, radii=radii)

    def link_points(self, per_link: int = 2) -> PlanarPoints:
        """``per_link`` evenly spaced points on each link, tips included (B, 2 n per_link)."""
        per_link = check_int(per_link, "per_link", 1)
        links = [i for i in range(self.n) for _ in range(per_link)]
        offsets = [float(self.lengths[i]) * (k + 1) / per_link for i in range(self.n) for k in range(per_link)]
        return self.points(links, offsets)


def _limits(value, name: str) -> Tensor:
    """Joint limits (n,) float64: numbers, not NaN (+-inf: an unlimited joint)."""
    if isinstance(value, str | bytes):
        raise TypeError(f"{name} must be an array of numbers; got {value!r}")
    try:
        limits = torch.as_tensor(value, dtype=torch.float64).flatten()
    except (TypeError, ValueError, RuntimeError) as error:
        raise TypeError(f"{name} must be an array of numbers; got {value!r} ({error})") from None
    if bool(limits.isnan().any()):
        raise ValueError(f"{name} must not hold NaN; got {limits.tolist()}")
    return limits
