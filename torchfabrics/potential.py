"""Potentials psi(x) that force a fabric (eq. 8): M xdd + f = -d_x psi."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn
from torch.func import vjp


class Potential(nn.Module):
    """psi(x): (B, m) -> (B,); ``gradient`` by autograd unless a subclass gives it analytically.

    An ``elementwise`` potential is a sum of 1-D potentials and returns the (B, m) terms.
    A *finite* potential (bounded gradient, Def. 4.3) keeps the fabric's guarantees.
    """

    elementwise: bool = False

    def forward(self, x: Tensor) -> Tensor:
        """psi (B,) (elementwise: the (B, m) terms) at x (B, m)."""
        raise NotImplementedError

    def gradient(self, x: Tensor) -> Tensor:
        """d psi / dx, (B, m) (one vjp; for elementwise potentials the terms psi_k depend on x_k only)."""
        value, pull = vjp(self.forward, x)
        return pull(torch.ones_like(value))[0]


class FunctionPotential(Potential):
    """A potential from a user function ``fn(x)``: (B, m) -> (B,) (or (B, m) when elementwise)."""

    def __init__(self, fn: Callable[[Tensor], Tensor], elementwise: bool = False):
        super().__init__()
        if not callable(fn):
            raise TypeError(f"fn must be a callable psi(x); got {type(fn).__name__}")
        if not isinstance(elementwise, bool):
            raise TypeError(f"elementwise must be a bool; got {elementwise!r}")
        self.fn, self.elementwise = fn, elementwise

    def forward(self, x: Tensor) -> Tensor:
        return self.fn(x)
