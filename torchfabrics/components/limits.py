"""Coordinate (joint) limit avoidance: 2n margins as one barrier leaf group (eq. 130-135)."""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_tensor, data_checks
from ..jacobian import ConstantJacobian, Linearization
from ..maps import Context, TaskMap
from .barrier import BarrierLeaf


class LimitMargins(TaskMap):
    """x = [upper - q, q - lower] (B, 2n) (eq. 130-131); raises if q is not strictly inside the limits."""

    def __init__(self, lower, upper):
        super().__init__()
        lower, upper = (_numbers(v, name) for v, name in ((lower, "lower"), (upper, "upper")))
        if lower.shape != upper.shape or lower.numel() == 0:
            raise ValueError(
                f"lower and upper must be non-empty with equal shapes; got {tuple(lower.shape)}, {tuple(upper.shape)}"
            )
        if not bool(torch.isfinite(lower).all() and torch.isfinite(upper).all()):
            raise ValueError("lower and upper limits must be finite")
        if not bool((lower < upper).all()):
            bad = torch.nonzero(lower >= upper).flatten().tolist()
            raise ValueError(f"limits need lower < upper for every coordinate; violated at {bad}")
        self.register_buffer("lower", lower)
        self.register_buffer("upper", upper)
        sign = torch.cat([-torch.eye(lower.numel()), torch.eye(lower.numel())]).double()
        self.register_buffer("sign", sign)  # (2n, n): J
        self.register_buffer("outer", (sign[:, :, None] * sign[:, None, :]).flatten(1))  # (2n, n n): J_r J_r^T

    def forward(self, q: Tensor) -> Tensor:
        """x = [upper - q, q - lower] (B, 2n)."""
        x = torch.cat([self.upper.to(q) - q, q - self.lower.to(q)], -1)
        if data_checks() and not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).any(-1)).flatten()[:8].tolist()
            raise ValueError(f"q is outside the limits [lower, upper] at batch entries {bad}")
        return x

    def linearize(self, ctx: Context) -> Linearization:
        """The constant J = [-I; I] as a ``ConstantJacobian``: its pullback is one product for the whole batch."""
        q, qd = ctx.q, ctx.qd
        check_tensor(q, "q", ("B", self.lower.numel()), finite=False)
        J = ConstantJacobian(self.sign.to(q), self.outer.to(q), q.shape[0])
        x = self(q)
        return Linearization(x, torch.cat([-qd, qd], -1), torch.zeros_like(x), J)


def _numbers(value, name: str) -> Tensor:
    """Limits as a flat float64 tensor (their finiteness is checked with a message naming both)."""
    try:
        return check_array(value, name, None).flatten()
    except ValueError:  # non-finite: reported below
        return torch.as_tensor(value, dtype=torch.float64).flatten()


class JointLimits(BarrierLeaf):
    """Limit avoidance for every coordinate (paper Sec. 10.3.3 defaults: lam = 0.25, eq. 133 barrier)."""

    def __init__(self, lower, upper, **barrier):
        super().__init__(LimitMargins(lower, upper), **barrier)
