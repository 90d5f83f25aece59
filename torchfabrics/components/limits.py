"""Coordinate (joint) limit avoidance: 2n margins as one barrier leaf group (eq. 130-135)."""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_tensor, data_checks
from ..jacobian import ConstantJacobian, Linearization
from ..maps import Context, TaskMap
from .barrier import BarrierLeaf


class LimitMargins(TaskMap):
    """x = [upper - q, q - lower] (B, 2n) (eq. 130-131); raises if q is not strictly inside the limits.

    ``skip_infinite=True`` leaves out the margins of infinite limits (a continuous joint's): x (B, m) holds the
    finite ones, in the same order; at least one must be finite.
    """

    def __init__(self, lower, upper, skip_infinite: bool = False):
        super().__init__()
        lower, upper = (_numbers(v, name) for v, name in ((lower, "lower"), (upper, "upper")))
        if lower.shape != upper.shape or lower.numel() == 0:
            raise ValueError(
                f"lower and upper must be non-empty with equal shapes; got {tuple(lower.shape)}, {tuple(upper.shape)}"
            )
        finite = torch.cat([torch.isfinite(upper), torch.isfinite(lower)])  # (2n,): the margins to keep
        if bool(torch.isnan(lower).any() or torch.isnan(upper).any()) or not (skip_infinite or bool(finite.all())):
            hint = "" if skip_infinite else " (skip_infinite=True leaves infinite ones out)"
            raise ValueError(f"lower and upper limits must be finite{hint}")
        if not bool(finite.any()):
            raise ValueError("lower and upper limits: at least one must be finite")
        if not bool((lower < upper).all()):
            bad = torch.nonzero(lower >= upper).flatten().tolist()
            raise ValueError(f"limits need lower < upper for every coordinate; violated at {bad}")
        self.register_buffer("lower", lower)
        self.register_buffer("upper", upper)
        self.register_buffer("keep", None if bool(finite.all()) else torch.nonzero(finite).flatten())
        sign = torch.cat([-torch.eye(lower.numel()), torch.eye(lower.numel())]).double()[finite]
        self.register_buffer("sign", sign)  # (m, n): J
        self.register_buffer("outer", (sign[:, :, None] * sign[:, None, :]).flatten(1))  # (m, n n): J_r J_r^T

    def forward(self, q: Tensor) -> Tensor:
        """x = [upper - q, q - lower] (B, 2n), the finite margins only with ``skip_infinite``."""
        x = torch.cat([self.upper.to(q) - q, q - self.lower.to(q)], -1)
        if self.keep is not None:
            x = x.index_select(-1, self.keep)
        if data_checks() and not bool((x > 0).all()):
            bad = torch.nonzero((x <= 0).any(-1)).flatten()[:8].tolist()
            raise ValueError(f"q is outside the limits [lower, upper] at batch entries {bad}")
        return x

    def linearize(self, ctx: Context) -> Linearization:
        """The constant J = [-I; I] as a ``ConstantJacobian``: its pullback is one product for the whole batch."""
        q, qd = ctx.q, ctx.qd
        check_tensor(q, "q", ("B", self.lower.numel()), finite=False)
        J = ConstantJacobian(self.sign.to(q), self.outer.to(q), q.shape[0])
        x, xd = self(q), torch.cat([-qd, qd], -1)
        return Linearization(x, xd if self.keep is None else xd.index_select(-1, self.keep), torch.zeros_like(x), J)


def _numbers(value, name: str) -> Tensor:
    """Limits as a flat float64 tensor (their finiteness is checked with a message naming both)."""
    try:
        return check_array(value, name, None).flatten()
    except ValueError:  # non-finite: reported below
        return torch.as_tensor(value, dtype=torch.float64).flatten()


class JointLimits(BarrierLeaf):
    """Limit avoidance for every coordinate (paper Sec. 10.3.3 defaults: lam = 0.25, eq. 133 barrier);
    ``skip_infinite``: no barrier on infinite limits (see ``LimitMargins``)."""

    def __init__(self, lower, upper, skip_infinite: bool = False, **barrier):
        super().__init__(LimitMargins(lower, upper, skip_infinite), **barrier)
