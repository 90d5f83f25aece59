"""The horizontally gated goal geometry (Sec. 10.5, eq. 167-169): descend onto a goal from above.

On the goal offset x = y - goal of an end-effector point y (B, dim): the desired acceleration
xdd = |xd|^2 (goal - y), i.e. h2 = |xd|^2 x (a ``PotentialGeometry`` of psi = 1/2 |x|^2), prioritised by
G = lam exp(-s^2 / (2 sigma^2)) I with s the horizontal distance to the goal (across the floor normal):
weak far from the goal, it takes over once the end effector is (nearly) above it.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_positive, check_tensor
from ..energy import Isotropic
from ..fabric import Leaf
from ..geometry import PotentialGeometry
from ..maps import TaskMap
from ..potential import Potential
from .attractor import GoalOffset
from .floor import unit_normal
from .redundancy import QuadraticPotential


class HorizontalGate(Potential):
    """w(x) = lam exp(-s^2 / (2 sigma^2)), s = |x - (n . x) n| the part of x (B, dim) across the normal n."""

    def __init__(self, normal=None, lam: float = 1.0, sigma: float = 0.3, dim: int = 2):
        super().__init__()
        self.register_buffer("normal", unit_normal(normal, dim))
        self.lam, self.sigma = check_positive(lam, "lam"), check_positive(sigma, "sigma")

    def _horizontal(self, x: Tensor) -> Tensor:
        check_tensor(x, "x", ("B", self.normal.numel()), finite=False)
        n = self.normal.to(x)
        return x - (x * n).sum(-1, keepdim=True) * n  # (B, dim)

    def forward(self, x: Tensor) -> Tensor:
        xh = self._horizontal(x)
        return self.lam * torch.exp(-(xh * xh).sum(-1) / (2 * self.sigma**2))

    def gradient(self, x: Tensor) -> Tensor:
        return -self(x).unsqueeze(-1) / self.sigma**2 * self._horizontal(x)


class GoalShaping(Leaf):
    """Goal geometry xdd = |xd|^2 (goal - y) gated by the horizontal distance to the goal (eq. 167-169).

    ``map`` gives the end-effector point y (B, dim); the goal is the per-call input ``name`` (B, dim).
    The paper gives no lam, sigma; the defaults are those of ``examples/fig6_7_floor_shaping.py``.
    """

    def __init__(self, map: TaskMap, normal=None, lam: float = 2.0, sigma: float = 0.3, name: str = "goal", dim=2):
        energy = Isotropic(HorizontalGate(normal, lam, sigma, dim))
        super().__init__(GoalOffset(name) @ map, energy, PotentialGeometry(QuadraticPotential()))
