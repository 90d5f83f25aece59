"""Task maps x = phi(q) and transform trees.

A map author implements one method, ``forward(q, **inputs) -> x`` (B, n) -> (B, m); J = d phi / dq and the
curvature term Jdot qd = d^2 phi[qd, qd] then come from forward-mode autograd. A map with structure worth
exploiting also overrides ``linearize(ctx) -> Linearization`` (x, xd = J qd, Jdot qd and J as a structured
``Jacobian``); ``check_map`` compares it with autograd. Maps compose (``Compose``, ``outer @ inner``) into
transform trees. A fabric call makes one ``Context`` (the state and the per-call inputs) that evaluates each
map instance once; maps that wrap maps ask it for their children: ``ctx(self.points)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

import torch
from torch import Tensor, nn
from torch.func import jvp, vmap

from . import tree
from .jacobian import DenseJacobian, IdentityJacobian, Linearization, chain, full_metric
from .spec import mv

__all__ = ["Compose", "Context", "Function", "Identity", "Linearization", "TaskMap", "autograd_jacobians",
           "check_map", "linearize"]


def autograd_jacobians(phi, q: Tensor, qd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """x = phi(q) (B, m), J = d phi/dq (B, m, n) and Jdot qd = d^2 phi[qd, qd] (B, m) by forward-mode AD.

    ``phi`` maps (B, n) -> (B, m) row by row; q, qd (B, n). Note: ``torch.linalg.vector_norm``/``Tensor.norm``
    break reverse-mode through nested jvp in torch 2.13; write norms as ``sqrt(sum(x**2))``
    (``torchfabrics.ops.norm``).
    """
    x = phi(q)
    _, Jdqd = jvp(lambda q_: jvp(phi, (q_,), (qd,))[1], (q,), (qd,))
    B, n = q.shape
    basis = torch.eye(n, dtype=q.dtype, device=q.device).unsqueeze(1).expand(n, B, n)  # e_j for every row
    J = vmap(lambda e: jvp(phi, (q,), (e,))[1])(basis)  # (n, B, m): one batched jvp for all n columns
    return x, J.permute(1, 2, 0), Jdqd


class Context:
    """The maps of one evaluation: the state q, qd (B, n) and the per-call ``inputs``; ``ctx(map)`` is the map's
    ``Linearization`` here, computed once per map instance (a map shared by several terms is evaluated once)."""

    def __init__(self, q: Tensor, qd: Tensor, inputs: dict):
        self.q, self.qd, self.inputs = q, qd, inputs
        self._memo: dict = {}  # (id(owner), tag) -> (owner, value): the owner held, so its id is never reused

    def __call__(self, map: TaskMap) -> Linearization:
        return self.shared(map, lambda: map.linearize(self))

    def shared(self, owner, compute: Callable, tag: str = ""):
        """``compute()``, once per ``owner`` (and ``tag``) in this context (e.g. a chain's motion, shared by its
        point maps)."""
        key = (id(owner), tag)
        hit = self._memo.get(key)
        if hit is None or hit[0] is not owner:
            hit = self._memo[key] = (owner, compute())
        return hit[1]

    def inputs_of(self, map: TaskMap) -> dict:
        """The inputs ``map`` takes (``map.inputs``), by name (``map.defaults`` for those left out)."""
        return {k: self.inputs[k] if k in self.inputs else map.defaults[k] for k in map.inputs}

    def at(self, q: Tensor, qd: Tensor) -> Context:
        """A context at another state with the same inputs (the outer map of a composition sees the inner x, xd)."""
        return Context(q, qd, self.inputs)


def linearize(map: TaskMap, q: Tensor, qd: Tensor, **inputs) -> Linearization:
    """``map``'s ``Linearization`` at the state q, qd (B, n) with its per-call ``inputs``."""
    return Context(q, qd, inputs)(map)


class TaskMap(nn.Module):
    """A differentiable map x = phi(q): (B, n) -> (B, m).

    Subclasses implement ``forward`` and may set ``inputs`` (names of the per-call inputs the map takes, e.g.
    ``("goal",)``, passed to ``forward`` as keywords) and ``defaults`` (those a call may leave out, with the value
    they then take, e.g. ``{"obstacles": ()}``: none); see the module docstring for ``linearize``.
    """

    inputs: tuple[str, ...] = ()
    defaults: Mapping[str, object] = MappingProxyType({})

    def forward(self, q: Tensor, **inputs) -> Tensor:
        """x (B, m) at q (B, n)."""
        raise NotImplementedError(f"{type(self).__name__} must implement forward(q, **inputs)")

    def linearize(self, ctx: Context) -> Linearization:
        """x, xd, Jdot qd and J at ``ctx``'s state; the default differentiates ``forward`` by autograd."""
        inputs = ctx.inputs_of(self)
        x, J, Jdqd = autograd_jacobians(lambda q: self(q, **inputs), ctx.q, ctx.qd)
        return Linearization(x, mv(J, ctx.qd), Jdqd, DenseJacobian(J))

    def __matmul__(self, inner: TaskMap) -> Compose:
        """``outer @ inner`` is the composition x = outer(inner(q))."""
        return Compose(self, inner)


class Identity(TaskMap):
    """x = q (J = I: no tree edge)."""

    def forward(self, q: Tensor) -> Tensor:
        """x = q (B, n)."""
        return q

    def linearize(self, ctx: Context) -> Linearization:
        return Linearization(ctx.q, ctx.qd, torch.zeros_like(ctx.q), IdentityJacobian(ctx.q))


class Compose(TaskMap):
    """x = outer(inner(q)): J = Jo Ji, Jdot qd = Jo (Ji_dot qd) + Jo_dot (Ji qd) (chain rule).

    The tree edge outer -> inner: a fabric pulls specs to the inner map's space first (``ChainJacobian``).
    """

    def __init__(self, outer: TaskMap, inner: TaskMap):
        super().__init__()
        self.outer, self.inner = outer, inner
        self.inputs = tuple(dict.fromkeys(outer.inputs + inner.inputs))
        self.defaults = MappingProxyType({**outer.defaults, **inner.defaults})

    def forward(self, q: Tensor, **inputs) -> Tensor:
        """outer(inner(q)) (B, m)."""
        pick = lambda m: {k: inputs[k] if k in inputs else m.defaults[k] for k in m.inputs}  # noqa: E731
        return self.outer(self.inner(q, **pick(self.inner)), **pick(self.outer))

    def linearize(self, ctx: Context) -> Linearization:
        y, yd, Jidqd, Ji = ctx(self.inner)
        x, xd, Jodyd, Jo = ctx.at(y, yd)(self.outer)
        return Linearization(x, xd, Jo.apply(Jidqd) + Jodyd, chain(Jo, Ji))


class Function(TaskMap):
    """A task map from a plain function ``fn(q) -> x`` (batched rows); Jacobians by autograd."""

    def __init__(self, fn: Callable[[Tensor], Tensor]):
        super().__init__()
        if not callable(fn):
            raise TypeError(f"fn must be a callable (B, n) -> (B, m); got {type(fn).__name__}")
        self.fn = fn

    def forward(self, q: Tensor) -> Tensor:
        """fn(q) (B, m)."""
        return self.fn(q)


def check_map(map: TaskMap, q: Tensor, qd: Tensor, rtol: float = 1e-7, atol: float = 1e-9, **inputs) -> float:
    """Check ``map.linearize`` against autograd of ``map.forward`` at q, qd (B, n) (float64 recommended): x, xd,
    Jdot qd, the dense J, J v and the structured pullback J^T G J, J^T F of a random diagonal metric G and forces
    F. Raises ``AssertionError`` naming the first mismatch; returns the largest absolute difference.

    For authors of maps that override ``linearize`` (the shipped maps are tested with it).
    """
    ours = linearize(map, q, qd, **inputs)
    own = {k: inputs[k] for k in map.inputs}
    x, J, Jdqd = autograd_jacobians(lambda q_: map(q_, **own), q, qd)
    xd = mv(J, qd)
    if tree.moving(own):  # the total time derivatives along the motion of the state and of the inputs
        t0, one = q.new_zeros(()), q.new_ones(())
        path = lambda t: map(q + t * qd, **tree.advance(own, t))  # noqa: E731
        xd = jvp(path, (t0,), (one,))[1]
        Jdqd = jvp(lambda t: jvp(path, (t,), (one,))[1], (t0,), (one,))[1]
    gen = torch.Generator().manual_seed(0)
    B, m = x.shape
    G = torch.rand(B, m, generator=gen, dtype=q.dtype).to(q.device) + 0.5
    F = torch.randn(B, m, 2, generator=gen, dtype=q.dtype).to(q.device)
    v = torch.randn(B, q.shape[-1], generator=gen, dtype=q.dtype).to(q.device)
    pulled = ours.J.pull(G, F)
    pairs = {
        "x": (ours.x, x),
        "xd": (ours.xd, xd),
        "Jdqd": (ours.Jdqd, Jdqd),
        "J": (ours.J.dense(), J),
        "J v": (ours.J.apply(v), mv(J, v)),
        "J^T G J": (full_metric(pulled[0]), J.mT @ (G.unsqueeze(-1) * J)),
        "J^T F": (pulled[1], J.mT @ F),
    }
    worst = 0.0
    for name, (got, want) in pairs.items():
        if got.shape != want.shape:
            raise AssertionError(f"{type(map).__name__}.linearize: {name} has shape {tuple(got.shape)}, "
                                 f"autograd {tuple(want.shape)}")
        error = (got - want).abs()
        if not bool((error <= atol + rtol * want.abs()).all()):
            raise AssertionError(f"{type(map).__name__}.linearize: {name} differs from autograd by "
                                 f"{float(error.max()):.3g} (atol {atol:g}, rtol {rtol:g})")
        worst = max(worst, float(error.max()) if error.numel() else 0.0)
    return worst
