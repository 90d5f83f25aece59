"""The three obstacle-avoiding geometries of Sec. 10.1 (eq. 119-121), on the configuration space q (B, d).

All use the circle barrier psi = k / phi^2 of the normalised surface distance phi(q) = |q - center| / radius - 1
(the text dump's fraction (|q - q_o| - r) / r; the same distance as eq. 139), and are positively homogeneous of
degree 2 in qd, so a particle follows the same path at any speed (path consistency).
"""

from __future__ import annotations

import torch
from torch import Tensor

from ..checks import check_array, check_positive
from ..energy import Isotropic
from ..geometry import Geometry, PotentialGeometry
from ..potential import Potential


class CircleBarrier(Potential):
    """psi(q) = k / phi^2 with phi = |q - center| / radius - 1 > 0 (Sec. 10.1), q (B, d) -> (B,).

    Analytic gradient d psi / dq = -2 k / phi^3 * u / radius (u = (q - center) / |q - center|); psi grows
    without bound at the circle, so the geometries built on it keep paths outside.
    """

    def __init__(self, center, radius: float, k: float = 0.5):
        super().__init__()
        center = check_array(center, "center", None).flatten()
        if center.numel() == 0 or not bool(torch.isfinite(center).all()):
            raise ValueError(f"center must be a finite point of shape (d,); got {tuple(center.shape)}")
        self.register_buffer("center", center)
        self.radius, self.k = check_positive(radius, "radius"), check_positive(k, "k")

    def distance(self, q: Tensor) -> tuple[Tensor, Tensor]:
        """phi (B, 1) and its gradient d phi / dq = u / radius (B, d)."""
        if q.shape[-1] != self.center.numel():
            raise ValueError(f"q must have shape (B, {self.center.numel()}); got {tuple(q.shape)}")
        y = q - self.center.to(q)  # (B, d)
        rho = torch.sqrt((y * y).sum(-1, keepdim=True))
        return rho / self.radius - 1, y / (rho * self.radius)

    def forward(self, q: Tensor) -> Tensor:
        phi, _ = self.distance(q)
        return (self.k / (phi * phi)).squeeze(-1)

    def gradient(self, q: Tensor) -> Tensor:
        phi, dphi = self.distance(q)
        return -2 * self.k / (phi * phi * phi) * dphi


class RepulsionGeometry(PotentialGeometry):
    """eq. 119: h2 = lam |qd|^2 d_q psi(phi(q)) with the ``CircleBarrier`` psi (paper: lam = 0.7, k = 0.5)."""

    def __init__(self, center, radius: float, lam: float = 0.7, k: float = 0.5):
        super().__init__(CircleBarrier(center, radius, k), check_positive(lam, "lam"))


class ChompGeometry(Geometry):
    """eq. 120: from the CHOMP-like energy Le = 1/2 psi(phi(q)) |qd|^2, h2 = -Me^-1 fe (paper: k = 0.5).

    Me = psi I and fe = (d psi . qd) qd - 1/2 |qd|^2 d psi, so xdd = -h2 = Me^-1 fe turns paths down psi,
    around the obstacle. (The energy's own geodesics, h2 = +Me^-1 fe, bend toward it; a test pins the sign.)
    """

    def __init__(self, center, radius: float, k: float = 0.5):
        super().__init__()
        self.energy = Isotropic(CircleBarrier(center, radius, k))

    def forward(self, q: Tensor, qd: Tensor) -> Tensor:
        psi, fe, _ = self.energy.terms(q, qd)  # psi (B, d): the diagonal of Me = psi I
        return -fe / psi


class FinslerRepulsionGeometry(Geometry):
    """eq. 121: h2 = lam Le d_q psi(phi(q)) with the Finsler energy Le = (J qd)^2 / (2 phi^2), J = d phi / dq.

    Le is the 1-D energy of the distance phi, so only motion toward or away from the obstacle bends the
    path (paper: lam = 0.7; psi as in eq. 119 with k = 0.5).
    """

    def __init__(self, center, radius: float, lam: float = 0.7, k: float = 0.5):
        super().__init__()
        self.barrier, self.lam = CircleBarrier(center, radius, k), check_positive(lam, "lam")

    def forward(self, q: Tensor, qd: Tensor) -> Tensor:
        phi, dphi = self.barrier.distance(q)  # (B, 1), (B, d)
        phid = (dphi * qd).sum(-1, keepdim=True)  # J qd
        energy = 0.5 * phid * phid / (phi * phi)
        return self.lam * energy * -2 * self.barrier.k / (phi * phi * phi) * dphi
