"""Polar coordinates x = (r, theta) of planar points about a center (the task space of Sec. 10.2)."""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_tensor, data_checks
from ..jacobian import DenseJacobian, Linearization
from ..maps import Context, TaskMap


class Polar(TaskMap):
    """x = (r, theta) = (|y|, atan2(y_2, y_1)) with y = q - center, q (B, 2) -> x (B, 2).

    Analytic J = [[u^T], [u_perp^T / r]] (u = y / r, u_perp = (-u_2, u_1)) and curvature
    Jdot qd = ((|qd|^2 - (u . qd)^2) / r, -2 (u_perp . qd)(u . qd) / r^2). theta lies in (-pi, pi]:
    paths must not cross the cut at theta = pi. Raises if a point sits at the center (r = 0).
    """

    def __init__(self, center=(0.0, 0.0)):
        super().__init__()
        center = check_array(center, "center", None).flatten()
        if center.shape != (2,) or not bool(torch.isfinite(center).all()):
            raise ValueError(f"center must be a finite point of shape (2,); got {tuple(center.shape)}")
        self.register_buffer("center", center)

    def forward(self, q: Tensor) -> Tensor:
        """x = (r, theta) (B, 2)."""
        y = q - self.center.to(q)  # (B, 2)
        return torch.stack([torch.sqrt((y * y).sum(-1)), torch.atan2(y[:, 1], y[:, 0])], -1)

    def linearize(self, ctx: Context) -> Linearization:
        q, qd = ctx.q, ctx.qd
        check_tensor(q, "q", ("B", 2), finite=False)
        y = q - self.center.to(q)
        r = torch.sqrt(y[:, 0] * y[:, 0] + y[:, 1] * y[:, 1])  # (B,)
        if data_checks() and not bool((r > 0).all()):
            bad = torch.nonzero(r <= 0).flatten()[:8].tolist()
            raise ValueError(f"q is at the polar center (r = 0) at batch entries {bad}")
        u = y / r[:, None]  # (B, 2)
        u_perp = torch.stack([-u[:, 1], u[:, 0]], -1)
        J = torch.stack([u, u_perp / r[:, None]], 1)  # (B, 2, 2)
        radial = u[:, 0] * qd[:, 0] + u[:, 1] * qd[:, 1]  # u . qd = r_dot
        tangential = u_perp[:, 0] * qd[:, 0] + u_perp[:, 1] * qd[:, 1]  # u_perp . qd = r theta_dot
        Jdqd = torch.stack([tangential * tangential / r, -2 * tangential * radial / (r * r)], -1)
        x = torch.stack([r, torch.atan2(y[:, 1], y[:, 0])], -1)
        return Linearization(x, torch.stack([radial, tangential / r], -1), Jdqd, DenseJacobian(J))
