"""Geometry generators xdd + h2(x, xd) = 0 with h2 positively homogeneous of degree 2 in xd (Sec. 5.1).

``Geometry.forward(x, xd) -> h2``, all (B, m). Homogeneity makes paths independent of speed; the
tests check h2(x, a xd) = a^2 h2(x, xd) for every built-in geometry.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn

from .checks import check_instance, check_real
from .energy import Energy
from .potential import Potential
from .spec import solve


class Geometry(nn.Module):
    """A generator h2(x, xd): (B, m), (B, m) -> (B, m)."""

    def forward(self, x: Tensor, xd: Tensor) -> Tensor:
        """h2 (B, m) at x, xd (B, m)."""
        raise NotImplementedError


class Flat(Geometry):
    """h2 = 0: straight lines in the leaf coordinates."""

    def forward(self, x: Tensor, xd: Tensor) -> Tensor:
        return torch.zeros_like(xd)


class Generator(Geometry):
    """A geometry from a user function ``fn(x, xd) -> h2`` (must be homogeneous of degree 2 in xd)."""

    def __init__(self, fn: Callable[[Tensor, Tensor], Tensor]):
        super().__init__()
        if not callable(fn):
            raise TypeError(f"fn must be a callable h2(x, xd); got {type(fn).__name__}")
        self.fn = fn

    def forward(self, x: Tensor, xd: Tensor) -> Tensor:
        return self.fn(x, xd)


class PotentialGeometry(Geometry):
    """h2 = gain |xd|^2 d_x psi(x) (eq. 110): pushes paths down the potential at any speed.

    With an elementwise potential each coordinate is its own 1-D leaf: h2_k = gain xd_k^2 psi_k'(x_k)
    (the limit and obstacle geometries of eq. 132 and 140).
    """

    learnable = ("gain",)  # geometry gains (eq. 110, 132, 140, 153); see torchfabrics.parameters

    def __init__(self, potential: Potential, gain: float = 1.0):
        super().__init__()
        check_instance(potential, "potential", Potential)
        self.potential, self.gain = potential, check_real(gain, "gain")  # any sign (a negative gain attracts)

    def forward(self, x: Tensor, xd: Tensor) -> Tensor:
        speed2 = xd * xd if self.potential.elementwise else (xd * xd).sum(-1, keepdim=True)
        return self.gain * speed2 * self.potential.gradient(x)


class LagrangianGeometry(Geometry):
    """The natural geometry of an energy: h2 = M^-1 f from its equations M xdd + f = 0 (eq. 120).

    It is a generator (homogeneous of degree 2) when the energy is Finsler (Thm. 5.8).
    """

    def __init__(self, energy: Energy):
        super().__init__()
        self.energy = check_instance(energy, "energy", Energy)

    def forward(self, x: Tensor, xd: Tensor) -> Tensor:
        M, f, _ = self.energy.terms(x, xd)
        return f / M if M.ndim == f.ndim else solve(M, f)  # a diagonal metric comes as its (B, m) diagonal
