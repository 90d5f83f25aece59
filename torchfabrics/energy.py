"""Energy Lagrangians Le(x, xd) and their equations of motion Me xdd + fe = 0 (Sec. 4.2, 5.2).

``Energy.forward(x, xd) -> (M, f, H)`` with, from the Euler-Lagrange equation (eq. 170),
M = d^2 L / dxd^2, f = d_xd d_x L xd - d_x L and the Hamiltonian H = d_xd L^T xd - L, all by autograd.
x, xd are (B, m); M is (B, m, m), f (B, m), H (B,).

An ``elementwise`` energy treats each of the m coordinates as its own 1-D leaf (a *leaf group*: all
joint-limit margins, all sphere distances): its Lagrangian maps (B, m) -> (B, m) and its metric is
diagonal, returned as the (B, m) diagonal.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn
from torch.func import grad, jacfwd, jvp, vjp, vmap

from .spec import mv

EnergyTerms = tuple[Tensor, Tensor, Tensor]  # M (B, m, m) or diag (B, m); f (B, m); H (B,)


def lagrangian_terms(L: Callable, x: Tensor, xd: Tensor) -> EnergyTerms:
    """(M, f, H) of a Lagrangian ``L(x, xd)``: (m,), (m,) -> () applied per batch row, by autograd."""

    def per_sample(x: Tensor, xd: Tensor):
        p_of = grad(L, argnums=1)  # d L / d xd
        M = jacfwd(p_of, argnums=1)(x, xd)  # (m, m)
        p, dp = jvp(lambda x_: p_of(x_, xd), (x,), (xd,))  # dp = d_xd d_x L xd
        return M, dp - grad(L, argnums=0)(x, xd), p @ xd - L(x, xd)

    return vmap(per_sample)(x, xd)


def elementwise_lagrangian_terms(L: Callable, x: Tensor, xd: Tensor) -> EnergyTerms:
    """(diag M, f, H) of a sum of 1-D Lagrangians ``L(x, xd) -> (B, m)`` acting coordinate-wise."""
    one = torch.ones_like(x)

    def p_of(x_: Tensor, v: Tensor) -> Tensor:  # d L_k / d xd_k
        return jvp(lambda v_: L(x_, v_), (v,), (one,))[1]

    p, M = jvp(lambda v: p_of(x, v), (xd,), (one,))
    dp = jvp(lambda x_: p_of(x_, xd), (x,), (xd,))[1]
    Lv, gx = jvp(lambda x_: L(x_, xd), (x,), (one,))
    return M, dp - gx, (p * xd - Lv).sum(-1)


class Energy(nn.Module):
    """An energy Lagrangian on a task space; subclasses implement ``lagrangian`` or ``forward``."""

    elementwise: bool = False

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        """L(x, xd): (..., m) -> (...) (or (..., m) when elementwise)."""
        raise NotImplementedError

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        if self.elementwise:
            return elementwise_lagrangian_terms(self.lagrangian, x, xd)
        return lagrangian_terms(self.lagrangian, x, xd)


class Lagrangian(Energy):
    """An energy from a user function ``fn(x, xd)``; see ``Energy.lagrangian`` for shapes."""

    def __init__(self, fn: Callable[[Tensor, Tensor], Tensor], elementwise: bool = False):
        super().__init__()
        self.fn, self.elementwise = fn, elementwise

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return self.fn(x, xd)


class Finsler(Energy):
    """The energy form Le = 1/2 Lg^2 of a Finsler structure ``Lg(x, xd)`` (Def. 5.4; He = Le, eq. 65).

    Lg must be positive for xd != 0 and positively homogeneous of degree 1 in xd.
    """

    def __init__(self, structure: Callable[[Tensor, Tensor], Tensor], elementwise: bool = False):
        super().__init__()
        self.structure, self.elementwise = structure, elementwise

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return 0.5 * self.structure(x, xd) ** 2


class Riemannian(Energy):
    """Le = 1/2 s xd^T G(x) xd with ``metric(x) -> G`` (..., m, m), fast path (one jvp + one vjp).

    ``switch(x, xd) -> s`` (...,) is an optional velocity switch that is piecewise constant in xd
    (e.g. eq. 135), so its xd-derivatives vanish almost everywhere.
    """

    def __init__(self, metric: Callable[[Tensor], Tensor], switch: Callable | None = None):
        super().__init__()
        self.metric, self.switch = metric, switch

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        s = 1.0 if self.switch is None else self.switch(x, xd)
        return 0.5 * s * (xd * mv(self.metric(x), xd)).sum(-1)

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        G, Gdot = jvp(self.metric, (x,), (xd,))  # (B, m, m)
        _, pull = vjp(self.metric, x)
        (dquad,) = pull(xd.unsqueeze(-1) * xd.unsqueeze(-2))  # d_x (xd^T G xd), (B, m)
        M, f, H = G, mv(Gdot, xd) - 0.5 * dquad, 0.5 * (xd * mv(G, xd)).sum(-1)
        if self.switch is None:
            return M, f, H
        s = self.switch(x, xd)
        return s[..., None, None] * M, s[..., None] * f, s * H


class DiagonalRiemannian(Energy):
    """Elementwise Le_k = 1/2 s_k g_k(x_k) xd_k^2 with ``metric(x) -> g`` (..., m), fast path.

    The Riemannian energy of a leaf group of 1-D leaves (e.g. the barrier energies of eq. 134).
    """

    elementwise = True

    def __init__(self, metric: Callable[[Tensor], Tensor], switch: Callable | None = None):
        super().__init__()
        self.metric, self.switch = metric, switch

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        s = 1.0 if self.switch is None else self.switch(x, xd)
        return 0.5 * s * self.metric(x) * xd * xd

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        g, dg = jvp(self.metric, (x,), (torch.ones_like(x),))
        s = 1.0 if self.switch is None else self.switch(x, xd)
        return s * g, s * 0.5 * dg * xd * xd, (s * 0.5 * g * xd * xd).sum(-1)


class Euclidean(Energy):
    """Le = scale/2 |xd|^2: constant metric scale * I, f = 0 (base inertia, eq. 128)."""

    def __init__(self, scale: float = 1.0):
        super().__init__()
        self.scale = float(scale)

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return 0.5 * self.scale * (xd * xd).sum(-1)

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        B, m = xd.shape
        M = self.scale * torch.eye(m, dtype=xd.dtype, device=xd.device).expand(B, m, m)
        return M, torch.zeros_like(xd), 0.5 * self.scale * (xd * xd).sum(-1)


class Isotropic(Energy):
    """Le = 1/2 w(x) |xd|^2 for a scalar weight ``w`` (a ``Potential``: (B, m) -> (B,), with gradient).

    M = w I, f = (grad w . xd) xd - 1/2 |xd|^2 grad w. The attractor metrics of eq. 125 and 155.
    """

    def __init__(self, weight):
        super().__init__()
        self.weight = weight

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return 0.5 * self.weight(x) * (xd * xd).sum(-1)

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        B, m = x.shape
        w, dw = self.weight(x).unsqueeze(-1), self.weight.gradient(x)  # (B, 1), (B, m)
        v2 = (xd * xd).sum(-1, keepdim=True)
        M = w.unsqueeze(-1) * torch.eye(m, dtype=x.dtype, device=x.device)
        return M, (dw * xd).sum(-1, keepdim=True) * xd - 0.5 * v2 * dw, 0.5 * (w * v2).squeeze(-1)
