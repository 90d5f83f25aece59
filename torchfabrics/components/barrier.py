"""The barrier behaviour shared by limit and obstacle avoidance (Sec. 10.3.3-10.3.4).

On a group of 1-D distance spaces x > 0 (one coordinate per limit / per point-obstacle pair):
geometry h2 = gain xd^2 psi'(x) (eq. 132, 140) with the barrier psi of eq. 133, and priority from the
switched energy Le = 1/2 s(xd) g(x) xd^2 (eq. 134-135), active only while approaching (xd < 0).

The metric g. The paper's g = lam / x (eq. 134, ``metric="paper"``) is boundary limiting (Def. 4.14), but
the boundary lies at a *finite* metric distance, int_0 sqrt(lam / x) dx < inf, so an energized approach
reaches it in finite time. The default ``metric="complete"`` is g = lam (1 / x + edge / x^2): the paper's
for x >> edge, and int_0 sqrt(g) dx = inf. Why that keeps the state interior: while the fabric's total
energy He + psi does not rise (Prop. 8.1: damping >= 0) and psi is bounded below on the interior (a finite
potential, Def. 4.3: psi >= psi_min), every leaf energy is >= 0, so 1/2 g(x) xd^2 <= He <= E :=
He(0) + psi(0) - psi_min while approaching. Then |xd| <= x sqrt(2 E / (lam edge)) and
x(t) >= x(0) exp(-t sqrt(2 E / (lam edge))) > 0 for every finite t (with the paper's g, |xd| <=
sqrt(2 E x / lam) lets x reach 0 by t = sqrt(2 lam x(0) / E)). Receding phases (s = 0) only raise x.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from ..checks import check_positive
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


BARRIER_METRICS = ("complete", "paper")


class BarrierEnergy(DiagonalRiemannian):
    """Le_k = 1/2 s(xd_k) g(x_k) xd_k^2 with s = [xd_k < 0] (eq. 134-135), analytic terms.

    ``metric="complete"`` (default): g = lam (1 / x + edge / x^2), the boundary at infinite metric distance (never
    reached in continuous time, see the module docstring); ``metric="paper"``: g = lam / x (eq. 134; reachable in
    finite time, for reproducing the paper's figures). ``edge`` (> 0, x's units) is where the two differ.
    """

    learnable = ("lam",)  # barrier metric scale (eq. 134); see torchfabrics.parameters

    def __init__(self, lam: float = 0.25, metric: str = "complete", edge: float = 0.1):
        lam = check_positive(lam, "lam")
        if metric not in BARRIER_METRICS:
            raise ValueError(f"metric must be one of {list(BARRIER_METRICS)}; got {metric!r}")
        super().__init__(self._metric, approach_switch)
        self.lam, self.metric_form = lam, metric  # self.lam: it may become learnable
        self.edge = check_positive(edge, "edge") if metric == "complete" else 0.0

    def _metric(self, x: Tensor) -> Tensor:
        return self.lam * (1 + self.edge / x) / x

    def forward(self, x: Tensor, xd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        s = approach_switch(x, xd)
        inv = 1 / x
        g = s * self.lam * (1 + self.edge * inv) * inv
        dg = -s * self.lam * (1 + 2 * self.edge * inv) * inv * inv  # d g / dx
        return g, 0.5 * dg * xd * xd, (0.5 * g * xd * xd).sum(-1)


class BarrierLeaf(Leaf):
    """A leaf group of barriers on the distances ``map`` (B, m) produces; all must stay > 0."""

    barrier = True

    def __init__(
        self,
        map: TaskMap,
        lam: float = 0.25,
        gain: float = 0.25,
        a1: float = 0.4,
        a2: float = 0.2,
        a3: float = 20.0,
        a4: float = 5.0,
        metric: str = "complete",
        edge: float = 0.1,
    ):
        potential = BarrierPotential(a1, a2, a3, a4)
        energy = BarrierEnergy(lam, metric, edge)
        super().__init__(map, energy, PotentialGeometry(potential, check_positive(gain, "gain")))
