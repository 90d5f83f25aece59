"""Task maps x = phi(q) and transform trees.

A ``TaskMap`` implements ``forward(q, **inputs) -> x``; its Jacobian J = d phi / dq and curvature
term Jdot qd = d^2 phi[qd, qd] come from forward-mode autograd, unless the map overrides
``jacobians`` with an analytic version (which the tests check against ``autograd_jacobians``).
Maps compose (``Compose``, ``outer @ inner``) into transform trees; a shared map instance is
evaluated once per fabric call.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.func import jvp, vmap

from .jacobian import DenseJacobian, IdentityJacobian, Linearization, chain
from .spec import mv

Jacobians = tuple[Tensor, Tensor, Tensor]  # x (B, m), J (B, m, n), Jdqd (B, m)


def autograd_jacobians(phi, q: Tensor, qd: Tensor) -> Jacobians:
    """x = phi(q), J = d phi/dq and Jdot qd = d^2 phi[qd, qd] by forward-mode AD. q, qd (B, n).

    ``phi`` maps (B, n) -> (B, m) row by row. Note: ``torch.linalg.vector_norm``/``Tensor.norm``
    break reverse-mode through nested jvp in torch 2.13; write norms as ``sqrt(sum(x**2))``
    (``torchfabrics.ops.norm``).
    """
    x = phi(q)
    _, Jdqd = jvp(lambda q_: jvp(phi, (q_,), (qd,))[1], (q,), (qd,))
    B, n = q.shape
    basis = torch.eye(n, dtype=q.dtype, device=q.device).unsqueeze(1).expand(n, B, n)  # e_j for every row
    J = vmap(lambda e: jvp(phi, (q,), (e,))[1])(basis)  # (n, B, m): one batched jvp for all n columns
    return x, J.permute(1, 2, 0), Jdqd


class TaskMap(nn.Module):
    """A differentiable map x = phi(q): (B, n) -> (B, m).

    Subclasses set ``dim`` (m, the task-space dimension, or None when it depends on the inputs),
    ``inputs`` (names of per-call inputs the map needs, e.g. ``("goal",)``) and implement ``forward``.
    """

    inputs: tuple[str, ...] = ()

    def forward(self, q: Tensor, **inputs: Tensor) -> Tensor:
        raise NotImplementedError

    def jacobians(self, q: Tensor, qd: Tensor, **inputs: Tensor) -> Jacobians:
        """(x, J, Jdot qd) at the state (q, qd); the default is forward-mode autograd."""
        return autograd_jacobians(lambda q_: self(q_, **inputs), q, qd)

    def evaluate(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None = None) -> Jacobians:
        """``jacobians`` with this map's inputs picked from ``inputs``, memoised per call in ``cache``."""
        if cache is not None and id(self) in cache:
            return cache[id(self)]
        out = self.jacobians(q, qd, **{k: inputs[k] for k in self.inputs})
        if cache is not None:
            cache[id(self)] = out
        return out

    def linearize(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None = None) -> Linearization:
        """x, xd = J qd, Jdot qd and J as a structured ``Jacobian`` (what a fabric pulls specs back with),
        memoised per call in ``cache``; maps with structure override ``_linearize``."""
        key = ("linearize", id(self))
        if cache is not None and key in cache:
            return cache[key]
        out = self._linearize(q, qd, inputs, cache)
        if cache is not None:
            cache[key] = out
        return out

    def _linearize(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None) -> Linearization:
        """``linearize`` without the memo; the default wraps ``evaluate``'s dense J."""
        x, J, Jdqd = self.evaluate(q, qd, inputs, cache)
        return Linearization(x, mv(J, qd), Jdqd, DenseJacobian(J))

    def __matmul__(self, inner: TaskMap) -> Compose:
        """``outer @ inner`` is the composition x = outer(inner(q))."""
        return Compose(self, inner)


class StructuredMap(TaskMap):
    """A map that computes its structured ``Linearization`` directly (``_linearize``); ``evaluate`` and
    ``jacobians`` give its dense form."""

    def evaluate(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None = None) -> Jacobians:
        x, _, Jdqd, J = self.linearize(q, qd, inputs, cache)
        return x, J.dense(), Jdqd

    def jacobians(self, q: Tensor, qd: Tensor, **inputs: Tensor) -> Jacobians:
        return self.evaluate(q, qd, inputs)


class Identity(TaskMap):
    """x = q."""

    def forward(self, q: Tensor) -> Tensor:
        return q

    def jacobians(self, q: Tensor, qd: Tensor) -> Jacobians:
        B, n = q.shape
        eye = torch.eye(n, dtype=q.dtype, device=q.device).expand(B, n, n)
        return q, eye, torch.zeros_like(q)

    def _linearize(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None) -> Linearization:
        return Linearization(q, qd, torch.zeros_like(q), IdentityJacobian(q))


class Compose(TaskMap):
    """x = outer(inner(q)): J = Jo Ji, Jdot qd = Jo (Ji_dot qd) + Jo_dot (Ji qd) (chain rule)."""

    def __init__(self, outer: TaskMap, inner: TaskMap):
        super().__init__()
        self.outer, self.inner = outer, inner
        self.inputs = tuple(dict.fromkeys(outer.inputs + inner.inputs))

    def forward(self, q: Tensor, **inputs: Tensor) -> Tensor:
        pick = lambda m: {k: inputs[k] for k in m.inputs}  # noqa: E731
        return self.outer(self.inner(q, **pick(self.inner)), **pick(self.outer))

    def evaluate(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None = None) -> Jacobians:
        if cache is not None and id(self) in cache:
            return cache[id(self)]
        y, Ji, Jidqd = self.inner.evaluate(q, qd, inputs, cache)
        yd = mv(Ji, qd)
        x, Jo, Jodyd = self.outer.evaluate(y, yd, inputs, None)
        out = (x, Jo @ Ji, mv(Jo, Jidqd) + Jodyd)
        if cache is not None:
            cache[id(self)] = out
        return out

    def jacobians(self, q: Tensor, qd: Tensor, **inputs: Tensor) -> Jacobians:
        return self.evaluate(q, qd, inputs)

    def _linearize(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict | None) -> Linearization:
        """The tree edge outer -> inner: specs are pulled to the inner map's space first (``ChainJacobian``)."""
        y, yd, Jidqd, Ji = self.inner.linearize(q, qd, inputs, cache)
        x, xd, Jodyd, Jo = self.outer.linearize(y, yd, inputs, None)
        return Linearization(x, xd, Jo.apply(Jidqd) + Jodyd, chain(Jo, Ji))


class Function(TaskMap):
    """A task map from a plain function ``fn(q) -> x`` (batched rows); Jacobians by autograd."""

    def __init__(self, fn):
        super().__init__()
        self.fn = fn

    def forward(self, q: Tensor) -> Tensor:
        return self.fn(q)
