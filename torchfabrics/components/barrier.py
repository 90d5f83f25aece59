"""The barrier behaviour shared by limit and obstacle avoidance (Sec. 10.3.3-10.3.4).

On a group of 1-D distance spaces x > 0 (one coordinate per limit / per point-obstacle pair):
geometry h2 = gain xd^2 psi'(x) (eq. 132, 140) with the barrier psi of eq. 133, and priority from the
switched energy Le = 1/2 s(xd) (lam / x) xd^2 (eq. 134-135), active only while approaching (xd < 0).
The energy is unbounded as x -> 0 while approaching (boundary limiting, Def. 4.14).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from .._checks import check_positive
from ..energy import DiagonalRiemannian
from ..fabric import Leaf
from ..geometry import PotentialGeometry
from ..maps import TaskMap
from ..ops import approach_switch
from ..potential import Potential


class BarrierPotential(Potential):
    """psi(x) = a1 / x^2 + a2 log(exp(-a3 (x - a4)) + 1) per coordinate (eq. 133; paper: 0.4, 0.2, 20, 5)."""

    elementwise = True

    def __init__(self, a1: float = 0.4, a2: float = 0.2, a3: float = 20.0, a4: float = 5.0):
        super().__init__()
        self.a1, self.a2 = check_positive(a1, "a1"), check_positive(a2, "a2", allow_zero=True)
        self.a3, self.a4 = check_positive(a3, "a3"), float(a4)

    def forward(self, x: Tensor) -> Tensor:
        return self.a1 / (x * x) + self.a2 * F.softplus(-self.a3 * (x - self.a4))

    def gradient(self, x: Tensor) -> Tensor:
        return -2 * self.a1 / (x * x * x) - self.a2 * self.a3 * torch.sigmoid(-self.a3 * (x - self.a4))


class BarrierEnergy(DiagonalRiemannian):
    """Le_k = 1/2 s(xd_k) (lam / x_k) xd_k^2 with s = [xd_k < 0] (eq. 134-135), analytic terms."""

    def __init__(self, lam: float = 0.25):
        lam = check_positive(lam, "lam")
        super().__init__(lambda x: self.lam / x, approach_switch)  # self.lam: it may become learnable
        self.lam = lam

    def forward(self, x: Tensor, xd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        s = approach_switch(x, xd)
        g = s * self.lam / x
        return g, -0.5 * g / x * xd * xd, (0.5 * g * xd * xd).sum(-1)


class BarrierLeaf(Leaf):
    """A leaf group of barriers on the distances ``map`` (B, m) produces; all must stay > 0."""

    def __init__(
        self,
        map: TaskMap,
        lam: float = 0.25,
        gain: float = 0.25,
        a1: float = 0.4,
        a2: float = 0.2,
        a3: float = 20.0,
        a4: float = 5.0,
    ):
        potential = BarrierPotential(a1, a2, a3, a4)
        super().__init__(map, BarrierEnergy(lam), PotentialGeometry(potential, check_positive(gain, "gain")))
