"""Random vortices (Sec. 10.3.5, eq. 145-148): J swirling geometries on a 2-D space as one leaf.

Vortex j: geometry h2_j = f_j |xd| R_j xd with R_j = sign_j [[0, -1], [1, 0]] (a +-90 degree rotation) and
energy Le_j = m s_j(x) xd^T xd (metric 2 m s_j I), with the radial switch

    s_j(x) = (|x - c_j| - r)^2 / r^2 inside the radius r, 0 outside  (eq. 148).

(The text of eq. 148 shows the denominator |x - c_j|^2, which is unbounded at the centre; the paper
states s in [0, 1], which r^2 gives: 1 at the centre, 0 with zero slope at the rim.)

All vortices share the task space, so their sum is one leaf (Prop. 6.2): metric w = 2 m sum_j s_j and
geometry the metric-weighted average h2 = (sum_j s_j f_j sign_j / sum_j s_j) |xd| R xd (0 outside them).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ..checks import check_array, check_instance, check_int, check_positive, check_tensor
from ..energy import Isotropic
from ..fabric import Leaf
from ..geometry import Geometry
from ..maps import Identity, TaskMap
from ..potential import Potential
from ..spec import safe_ratio


class VortexSwitch(nn.Module):
    """The radial switches s_j(x) (B, J) of J vortices with ``centers`` (J, 2) and one ``radius``."""

    def __init__(self, centers, radius: float = 1.0):
        super().__init__()
        centers = check_array(centers, "centers", ("J", 2))
        self.register_buffer("centers", centers)
        self.radius = check_positive(radius, "radius")

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """s (B, J) and ds/dx (B, J, 2) at points x (B, 2); ds/dx = 0 at a centre (the cone's tip)."""
        check_tensor(x, "x", ("B", 2), finite=False)
        diff = x[:, None] - self.centers.to(x)  # (B, J, 2)
        rho = torch.sqrt((diff * diff).sum(-1))  # (B, J)
        inside = rho < self.radius
        gap = torch.where(inside, 1 - rho / self.radius, torch.zeros_like(rho))  # (B, J) in [0, 1]
        unit = diff / torch.where(rho > 0, rho, torch.ones_like(rho)).unsqueeze(-1)
        return gap * gap, (-2 * gap / self.radius).unsqueeze(-1) * unit


class VortexWeight(Potential):
    """The vortices' summed metric weight w(x) = 2 m sum_j s_j(x) (B,), analytic gradient (B, 2)."""

    def __init__(self, switch: VortexSwitch, mass: float = 1.0):
        super().__init__()
        self.switch, self.mass = check_instance(switch, "switch", VortexSwitch), check_positive(mass, "mass")

    def forward(self, x: Tensor) -> Tensor:
        return 2 * self.mass * self.switch(x)[0].sum(-1)

    def gradient(self, x: Tensor) -> Tensor:
        return 2 * self.mass * self.switch(x)[1].sum(-2)


class VortexGeometry(Geometry):
    """h2 = (sum_j s_j f_j sign_j / sum_j s_j) |xd| R xd, R = [[0, -1], [1, 0]]: homogeneous of degree 2."""

    def __init__(self, switch: VortexSwitch, signs, magnitudes):
        super().__init__()
        J = check_instance(switch, "switch", VortexSwitch).centers.shape[0]
        signs = torch.as_tensor(signs, dtype=torch.float64).flatten()
        magnitudes = torch.as_tensor(magnitudes, dtype=torch.float64).flatten()
        if signs.shape != (J,) or not bool((signs.abs() == 1).all()):
            raise ValueError(f"signs must hold {J} values, each +1 or -1; got {signs.tolist()}")
        if magnitudes.shape != (J,) or not bool((magnitudes > 0).all() and torch.isfinite(magnitudes).all()):
            raise ValueError(f"magnitudes must hold {J} finite values > 0; got {magnitudes.tolist()}")
        self.switch = switch
        self.register_buffer("strength", signs * magnitudes)  # (J,) f_j sign_j

    def forward(self, x: Tensor, xd: Tensor) -> Tensor:
        s = self.switch(x)[0]  # (B, J)
        gain = safe_ratio((s * self.strength.to(x)).sum(-1), s.sum(-1))  # (B,)
        speed = torch.sqrt((xd * xd).sum(-1))
        turned = torch.stack([-xd[:, 1], xd[:, 0]], -1)  # R xd
        return (gain * speed).unsqueeze(-1) * turned


class Vortices(Leaf):
    """J vortices (eq. 145-148) on the 2-D space of ``map`` (default: the configuration space itself).

    Args:
        centers: (J, 2) vortex centres.
        signs: (J,) +1 (h2 = f |xd| R xd with R the +90 degree rotation) or -1.
        magnitudes: (J,) f_j > 0 (paper: f ~ U(2, 10), see ``Vortices.random``).
        radius: r, the radius of every vortex (paper: 1).
        mass: m in Le_j = m s_j xd^T xd (the paper gives no value; 0.25, that of
            ``examples/fig3_point_mass_layers.py``, keeps the metric 2 m s_j below the base inertia's 1).
    """

    def __init__(self, centers, signs, magnitudes, radius: float = 1.0, mass: float = 0.25, map: TaskMap | None = None):
        check_instance(map, "map", TaskMap, optional=True)
        switch = VortexSwitch(centers, radius)
        geometry = VortexGeometry(switch, signs, magnitudes)
        super().__init__(Identity() if map is None else map, Isotropic(VortexWeight(switch, mass)), geometry)

    @classmethod
    def random(
        cls,
        count: int,
        low=(-4.0, -4.0),
        high=(4.0, 4.0),
        magnitude=(2.0, 10.0),
        generator: torch.Generator | None = None,
        **kwargs,
    ) -> Vortices:
        """``count`` vortices with centres uniform in the box [low, high] (2,), random signs and f ~ U(magnitude)."""
        count = check_int(count, "count", 1)
        low, high = check_array(low, "low", (2,)), check_array(high, "high", (2,))
        if not bool((low < high).all()):
            raise ValueError(f"low and high must be (2,) with low < high; got {low.tolist()}, {high.tolist()}")
        f_lo, f_hi = check_array(magnitude, "magnitude", (2,)).tolist()
        if not 0 < f_lo <= f_hi:
            raise ValueError(f"magnitude must be a range (lo, hi) with 0 < lo <= hi; got {magnitude}")
        u = torch.rand(count, 4, dtype=torch.float64, generator=generator)  # (count, 4)
        centers = low + (high - low) * u[:, :2]
        signs = torch.where(u[:, 2] < 0.5, -1.0, 1.0).double()
        return cls(centers, signs, f_lo + (f_hi - f_lo) * u[:, 3], **kwargs)
