"""A floor (plane) in task space: signed point heights above it, and the floor-lifting behaviour (eq. 164-166).

``PlaneDistance`` gives the heights h_p = n . y_p - offset of P points above the plane n . y = offset;
with ``strict=True`` it is a distance space for ``BarrierLeaf`` (``FloorAvoidance``), which keeps the
points above the floor. ``FloorLifting`` lifts an end effector off the floor: the desired acceleration
xdd = |xd|^2 n (h2 = -|xd|^2 n in xdd + h2 = 0), prioritised by G = lam exp(-h / sigma) I.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_instance, check_int, check_positive, check_real, check_tensor, data_checks
from ..energy import Isotropic
from ..fabric import Leaf
from ..geometry import Geometry
from ..jacobian import DenseJacobian, Linearization
from ..maps import Context, Identity, TaskMap, linearize
from ..potential import Potential
from ..spec import mv
from .barrier import BarrierLeaf


def unit_normal(normal, dim: int) -> Tensor:
    """The plane's unit normal as a float64 (dim,) tensor; default (None): the last axis (y up in 2-D, z in 3-D)."""
    dim = check_int(dim, "dim", 1)
    if normal is None:
        return torch.eye(dim, dtype=torch.float64)[-1]
    n = check_array(normal, "normal", None).flatten()
    if n.shape != (dim,) or not bool(torch.isfinite(n).all()):
        raise ValueError(f"normal must be a finite vector of shape ({dim},); got {tuple(n.shape)}")
    length = torch.sqrt((n * n).sum())
    if not bool(length > 0):
        raise ValueError("normal must be non-zero")
    return n / length


class PlaneDistance(TaskMap):
    """Signed heights h_p = n . y_p - offset (B, P) of the P points y = points(q) (B, P*dim) above a plane.

    ``normal`` (dim,) is normalised (default: the last axis); the plane is n . y = offset. Analytic
    J = n^T J_p and Jdot qd = n . (Jdot qd)_p through the points map. ``strict=True`` raises if a point is
    not strictly above the plane (needed when the heights feed a barrier).
    """

    def __init__(self, points: TaskMap | None = None, normal=None, offset: float = 0.0, dim: int = 2, strict=False):
        super().__init__()
        self.register_buffer("normal", unit_normal(normal, dim))
        check_instance(points, "points", TaskMap, optional=True)
        if not isinstance(strict, bool):
            raise TypeError(f"strict must be a bool; got {strict!r}")
        self.points, self.dim, self.strict = Identity() if points is None else points, int(dim), strict
        self.offset = check_real(offset, "offset")
        self.inputs, self.defaults = self.points.inputs, self.points.defaults

    def forward(self, q: Tensor, **inputs: Tensor) -> Tensor:
        """The heights h (B, P)."""
        return linearize(self, q, torch.zeros_like(q), **inputs).x

    def linearize(self, ctx: Context) -> Linearization:
        y, _, Jydqd, Jy = ctx(self.points)
        Jy = Jy.dense()
        B, n, d = y.shape[0], Jy.shape[-1], self.dim
        if y.ndim != 2 or y.shape[-1] % d:
            raise ValueError(f"points must map to (B, P*{d}) (P points of dim {d}); got {tuple(y.shape)}")
        P, normal = y.shape[-1] // d, self.normal.to(y)
        h = (y.reshape(B, P, d) * normal).sum(-1) - self.offset  # (B, P)
        if self.strict and data_checks() and not bool((h > 0).all()):
            bad = torch.nonzero((h <= 0).any(-1)).flatten()[:8].tolist()
            raise ValueError(f"a point is on or below the plane (height <= 0) at batch entries {bad}")
        J = torch.einsum("d,bpdn->bpn", normal, Jy.reshape(B, P, d, n))  # (B, P, n)
        return Linearization(h, mv(J, ctx.qd), (Jydqd.reshape(B, P, d) * normal).sum(-1), DenseJacobian(J))


class FloorAvoidance(BarrierLeaf):
    """Keeps P points (``points`` map, (B, P*dim)) strictly above the plane n . y = offset.

    A barrier group (eq. 132-135) on their heights; barrier parameters as ``BarrierLeaf``.
    """

    def __init__(self, points: TaskMap | None = None, normal=None, offset: float = 0.0, dim: int = 2, **barrier):
        super().__init__(PlaneDistance(points, normal, offset, dim, strict=True), **barrier)


class FloorWeight(Potential):
    """w(x) = lam exp(-h(x) / sigma), h = n . x - offset the height of the point x (B, dim) (eq. 166)."""

    def __init__(self, normal=None, offset: float = 0.0, lam: float = 1.0, sigma: float = 0.2, dim: int = 2):
        super().__init__()
        self.register_buffer("normal", unit_normal(normal, dim))
        self.offset, self.lam = check_real(offset, "offset"), check_positive(lam, "lam")
        self.sigma = check_positive(sigma, "sigma")

    def forward(self, x: Tensor) -> Tensor:
        check_tensor(x, "x", ("B", self.normal.numel()), finite=False)
        return self.lam * torch.exp(-((x * self.normal.to(x)).sum(-1) - self.offset) / self.sigma)

    def gradient(self, x: Tensor) -> Tensor:
        return -self(x).unsqueeze(-1) / self.sigma * self.normal.to(x)  # (B, dim)


class LiftGeometry(Geometry):
    """h2 = -gain |xd|^2 n: the desired acceleration gain |xd|^2 n pushes x along the unit normal at any speed
    (eq. 164 has gain 1: paths bend up with radius >= 1 / gain)."""

    def __init__(self, normal=None, dim: int = 2, gain: float = 1.0):
        super().__init__()
        self.register_buffer("normal", unit_normal(normal, dim))
        self.gain = check_positive(gain, "gain")

    def forward(self, x: Tensor, xd: Tensor) -> Tensor:
        return -self.gain * (xd * xd).sum(-1, keepdim=True) * self.normal.to(xd)


class FloorLifting(Leaf):
    """Floor lifting (eq. 164-166) on the end-effector ``map`` (B, dim): xdd = gain |xd|^2 n, metric
    G = lam exp(-h / sigma) I with h = n . x - offset the height above the floor n . x = offset.

    The priority is large near (and below) the floor and fades above it. The paper has gain 1 and gives no
    values for lam, sigma; the defaults of lam, sigma are those of ``examples/fig6_7_floor_shaping.py``.
    """

    def __init__(
        self,
        map: TaskMap,
        normal=None,
        offset: float = 0.0,
        lam: float = 5.0,
        sigma: float = 0.3,
        gain: float = 1.0,
        dim: int = 2,
    ):
        energy = Isotropic(FloorWeight(normal, offset, lam, sigma, dim))
        super().__init__(map, energy, LiftGeometry(normal, dim, gain))
