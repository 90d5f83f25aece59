"""Redundancy resolution (Sec. 10.4, eq. 161-163): a geometry that coaxes the configuration toward a default.

The paper writes the desired acceleration qdd = |qd|^2 (q0 - q); in the xdd + h2 = 0 convention that is
h2 = |qd|^2 (q - q0) = |qd|^2 d_q psi with psi = 1/2 |q - q0|^2 (a ``PotentialGeometry``), prioritised by
the constant metric lam I (Le = lam/2 qd^T qd).
"""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_instance, check_positive, check_tensor
from ..energy import Euclidean
from ..fabric import Leaf
from ..geometry import PotentialGeometry
from ..maps import Identity, TaskMap
from ..potential import Potential


class QuadraticPotential(Potential):
    """psi(x) = 1/2 |x - center|^2 (B,) for x (B, m), gradient x - center; ``center`` (m,) (None: the origin)."""

    def __init__(self, center=None):
        super().__init__()
        if center is not None:
            center = check_tensor(torch.as_tensor(center, dtype=torch.float64).flatten(), "center", ("m",))
        self.register_buffer("center", center)

    def forward(self, x: Tensor) -> Tensor:
        return 0.5 * (self.gradient(x) ** 2).sum(-1)

    def gradient(self, x: Tensor) -> Tensor:
        if self.center is None:
            return x
        check_tensor(x, "x", ("B", self.center.numel()), finite=False)
        return x - self.center.to(x)


class RedundancyResolution(Leaf):
    """Posture geometry qdd = |qd|^2 (q0 - q) with metric lam I on ``map`` (default: the joints, eq. 161-163).

    ``q0`` (n,) is the default ("ready") configuration. The paper gives no lam; the default is that of
    ``examples/fig4_5_planar_reaching.py``.
    """

    def __init__(self, q0, lam: float = 1.0, map: TaskMap | None = None):
        check_instance(map, "map", TaskMap, optional=True)
        geometry = PotentialGeometry(QuadraticPotential(q0))
        super().__init__(Identity() if map is None else map, Euclidean(check_positive(lam, "lam")), geometry)
