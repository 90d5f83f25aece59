"""Energy Lagrangians Le(x, xd) and their equations of motion Me xdd + fe = 0 (Sec. 4.2, 5.2).

``Energy.forward(x, xd) -> (M, f, H)`` with, from the Euler-Lagrange equation (eq. 170),
M = d^2 L / dxd^2, f = d_xd d_x L xd - d_x L and the Hamiltonian H = d_xd L^T xd - L, all by autograd.
x, xd are (B, m); M is (B, m, m), f (B, m), H (B,).

An ``elementwise`` energy treats each of the m coordinates as its own 1-D leaf (a *leaf group*: all
joint-limit margins, all sphere distances): its Lagrangian maps (B, m) -> (B, m) and its metric is
diagonal, returned as the (B, m) diagonal. ``Energy.terms`` (what the fabric calls) is ``forward`` except
that energies with a diagonal metric (``Euclidean``, ``Isotropic``) also return just the diagonal.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn
from torch.func import grad, jacrev, vjp, vmap

from .checks import check_positive
from .spec import mv

EnergyTerms = tuple[Tensor, Tensor, Tensor]  # M (B, m, m) or diag (B, m); f (B, m); H (B,)


def lagrangian_terms(L: Callable, x: Tensor, xd: Tensor) -> EnergyTerms:
    """(M, f, H) of a Lagrangian ``L(x, xd)``: (m,), (m,) -> () applied per batch row, by autograd.

    Reverse mode throughout (in torch 2.13 forward-mode AD of mixed dual/plain products is ~10x slower).
    """

    def per_sample(x: Tensor, xd: Tensor):
        Jx, M = jacrev(grad(L, argnums=1), argnums=(0, 1))(x, xd)  # d p / dx, d p / dxd with p = d L / dxd
        gx, p = grad(L, argnums=(0, 1))(x, xd)
        return M, Jx @ xd - gx, p @ xd - L(x, xd)

    return vmap(per_sample)(x, xd)


def elementwise_lagrangian_terms(L: Callable, x: Tensor, xd: Tensor) -> EnergyTerms:
    """(diag M, f, H) of a sum of 1-D Lagrangians ``L(x, xd) -> (B, m)`` acting coordinate-wise.

    Each L_k depends on (x_k, xd_k) only, so a vjp with ones gives the diagonal derivatives.
    """
    one = torch.ones_like(x)

    def p_of(x_: Tensor, v: Tensor) -> Tensor:  # d L_k / d xd_k
        return vjp(lambda v_: L(x_, v_), v)[1](one)[0]

    p, pull_v = vjp(lambda v: p_of(x, v), xd)
    dp = vjp(lambda x_: p_of(x_, xd), x)[1](one)[0] * xd  # d_xd d_x L xd
    Lv, pull_x = vjp(lambda x_: L(x_, xd), x)
    return pull_v(one)[0], dp - pull_x(one)[0], (p * xd - Lv).sum(-1)


class Energy(nn.Module):
    """An energy Lagrangian on a task space; subclasses implement ``lagrangian`` or ``forward``."""

    elementwise: bool = False

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        """L(x, xd): (..., m) -> (...) (or (..., m) when elementwise)."""
        raise NotImplementedError

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        """(M (B, m, m) or, elementwise, its (B, m) diagonal; f (B, m); H (B,)) at x, xd (B, m)."""
        if self.elementwise:
            return elementwise_lagrangian_terms(self.lagrangian, x, xd)
        return lagrangian_terms(self.lagrangian, x, xd)

    def terms(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        """``forward``'s (M, f, H), except that a diagonal metric may come as its (B, m) diagonal.

        The fabric calls this (a diagonal metric is pulled back without matrix products); energies
        whose metric is diagonal override it.
        """
        return self(x, xd)


class Lagrangian(Energy):
    """An energy from a user function ``fn(x, xd)``; see ``Energy.lagrangian`` for shapes."""

    def __init__(self, fn: Callable[[Tensor, Tensor], Tensor], elementwise: bool = False):
        super().__init__()
        self.fn, self.elementwise = _callable(fn, "fn"), _flag(elementwise, "elementwise")

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return self.fn(x, xd)


class Finsler(Energy):
    """The energy form Le = 1/2 Lg^2 of a Finsler structure ``Lg(x, xd)`` (Def. 5.4; He = Le, eq. 65).

    Lg must be positive for xd != 0 and positively homogeneous of degree 1 in xd.
    """

    def __init__(self, structure: Callable[[Tensor, Tensor], Tensor], elementwise: bool = False):
        super().__init__()
        self.structure, self.elementwise = _callable(structure, "structure"), _flag(elementwise, "elementwise")

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return 0.5 * self.structure(x, xd) ** 2


class Riemannian(Energy):
    """Le = 1/2 s xd^T G(x) xd with ``metric(x) -> G`` (..., m, m), fast path (one vjp, m + 1 cotangents).

    ``switch(x, xd) -> s`` (...,) is an optional velocity switch that is piecewise constant in xd
    (e.g. eq. 135), so its xd-derivatives vanish almost everywhere.
    """

    def __init__(self, metric: Callable[[Tensor], Tensor], switch: Callable | None = None):
        super().__init__()
        self.metric, self.switch = _callable(metric, "metric"), _callable(switch, "switch", optional=True)

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        s = 1.0 if self.switch is None else self.switch(x, xd)
        return 0.5 * s * (xd * mv(self.metric(x), xd)).sum(-1)

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        G, pull = vjp(self.metric, x)  # (B, m, m)
        m = x.shape[-1]
        rows = torch.eye(m, dtype=x.dtype, device=x.device).reshape(m, *(1,) * (x.ndim - 1), m, 1)
        # cotangents xd xd^T and e_i xd^T (i = 1..m): d_x (xd^T G xd) and the Jacobian of G(x) xd, (m + 1, B, m, m)
        cot = torch.cat([(xd.unsqueeze(-1) * xd.unsqueeze(-2)).unsqueeze(0), rows * xd.unsqueeze(-2).unsqueeze(0)])
        (d,) = vmap(pull)(cot)  # (m + 1, B, m)
        Gdot_xd = (d[1:] * xd).sum(-1).movedim(0, -1)  # (B, m): sum_k d (G xd)_i / d x_k xd_k
        M, f, H = G, Gdot_xd - 0.5 * d[0], 0.5 * (xd * mv(G, xd)).sum(-1)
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
        self.metric, self.switch = _callable(metric, "metric"), _callable(switch, "switch", optional=True)

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        s = 1.0 if self.switch is None else self.switch(x, xd)
        return 0.5 * s * self.metric(x) * xd * xd

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        g, pull = vjp(self.metric, x)
        (dg,) = pull(torch.ones_like(g))  # g_k depends on x_k only: the diagonal derivative
        s = 1.0 if self.switch is None else self.switch(x, xd)
        return s * g, s * 0.5 * dg * xd * xd, (s * 0.5 * g * xd * xd).sum(-1)


class Euclidean(Energy):
    """Le = scale/2 |xd|^2: constant metric scale * I, f = 0 (base inertia, eq. 128)."""

    learnable = ("scale",)  # base inertia and posture metric scales (eq. 128); see torchfabrics.parameters

    def __init__(self, scale: float = 1.0):
        super().__init__()
        self.scale = check_positive(scale, "scale")

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return 0.5 * self.scale * (xd * xd).sum(-1)

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        g, f, H = self.terms(x, xd)
        return torch.diag_embed(g), f, H

    def terms(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        """The diagonal scale (B, m), f = 0 (B, m) and H (B,)."""
        g = self.scale * torch.ones_like(xd)  # the scale may be a learnable 0-d tensor
        return g, torch.zeros_like(xd), 0.5 * self.scale * (xd * xd).sum(-1)


class Isotropic(Energy):
    """Le = 1/2 w(x) |xd|^2 for a scalar weight ``w`` (a ``Potential``: (B, m) -> (B,), with gradient).

    M = w I, f = (grad w . xd) xd - 1/2 |xd|^2 grad w. The attractor metrics of eq. 125 and 155.
    """

    def __init__(self, weight):
        super().__init__()
        if not callable(weight) or not callable(getattr(weight, "gradient", None)):
            raise TypeError(f"weight must be a Potential (callable, with a gradient); got {type(weight).__name__}")
        self.weight = weight

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return 0.5 * self.weight(x) * (xd * xd).sum(-1)

    def forward(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        g, f, H = self.terms(x, xd)
        return torch.diag_embed(g), f, H

    def terms(self, x: Tensor, xd: Tensor) -> EnergyTerms:
        """The diagonal w (B, m), f (B, m) and H (B,)."""
        w, dw = self.weight(x).unsqueeze(-1), self.weight.gradient(x)  # (B, 1), (B, m)
        v2 = (xd * xd).sum(-1, keepdim=True)
        f = (dw * xd).sum(-1, keepdim=True) * xd - 0.5 * v2 * dw
        return w.expand_as(xd), f, 0.5 * (w * v2).squeeze(-1)


def _callable(fn, name: str, optional: bool = False):
    if (fn is None and optional) or callable(fn):
        return fn
    raise TypeError(f"{name} must be a callable{' or None' if optional else ''}; got {type(fn).__name__}")


def _flag(value, name: str) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be a bool; got {value!r}")
    return value
