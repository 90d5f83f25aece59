"""Structured Jacobians: the edges of a transform tree (Sec. 3.1.2) and the pullback of specs along them.

A fabric pulls every leaf's task-space spec back to the configuration space: J^T M J and J^T F (eq. 4).
With a dense J (B, m, n) that is two matrix products; many maps have structure that makes it cheaper:

- ``IdentityJacobian``: x = q (base inertia, posture): the spec is already a root spec.
- ``ConstantJacobian``: a constant J (joint-limit margins [-I; I]): one plain matrix product for the batch.
- ``DenseJacobian``: anything else; the fabric stacks all dense rows into one product (``assemble``).
- ``PointRows``: rows that each act on one point of an intermediate space of P points (sphere distances:
  x_pk depends on point p only). Its spec is first pulled to that space, as (B, P, d, d) blocks and (B, P d, k)
  forces, and then once through the points' own Jacobian.
- ``ChainJacobian``: J = J_outer J_inner: the spec is pulled to the inner map's space, then on (a tree node).

The result equals the dense ("star-shaped") pullback sum_i J_i^T M_i J_i exactly (up to rounding).

Metrics come in three forms: a diagonal (B, m), a full matrix (B, m, m) or diagonal blocks (B, P, d, d)
(m = P d); ``None`` is no metric (a forcing term). Forces are columns F (B, m, k).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from .spec import bmm, mv


class Linearization(NamedTuple):
    """A task map at a state: x (B, m), xd = J qd (B, m), Jdot qd (B, m) and the structured ``J``."""

    x: Tensor
    xd: Tensor
    Jdqd: Tensor
    J: Jacobian


def full_metric(metric: Tensor | None) -> Tensor | None:
    """Any metric form as a full (B, m, m) matrix."""
    if metric is None or metric.ndim == 3:
        return metric
    if metric.ndim == 2:
        return torch.diag_embed(metric)
    B, P, d, _ = metric.shape
    if P == 1:
        return metric.view(B, d, d)
    eye = torch.eye(P, dtype=metric.dtype, device=metric.device)
    return (metric.unsqueeze(3) * eye[:, None, :, None]).reshape(B, P * d, P * d)  # (B, P, d, P, d) block diagonal


def metric_times(metric: Tensor, J: Tensor) -> Tensor:
    """metric @ J for J (B, m, n) and a metric in any form, (B, m, n)."""
    if metric.ndim == 2:
        return metric.unsqueeze(-1) * J
    if metric.ndim == 3:
        return metric @ J
    B, P, d, _ = metric.shape
    Jp = J.view(B, P, 1, d, J.shape[-1])  # row e of point p's block: Jp[:, p, :, e]
    out = metric[..., :1] * Jp[:, :, :, 0]  # (B, P, d, n): sum_e G_ce J_e, one multiply-add per e
    for e in range(1, d):
        out = torch.addcmul(out, metric[..., e : e + 1], Jp[:, :, :, e])
    return out.reshape(J.shape)


def add_metrics(a: Tensor | None, b: Tensor | None) -> Tensor | None:
    """The sum of two metrics of one task space (diagonals stay diagonal)."""
    if a is None or b is None:
        return b if a is None else a
    if a.ndim == b.ndim:
        return a + b
    return full_metric(a) + full_metric(b)


class Jacobian:
    """A task map's Jacobian J (B, m, n) as a linear operator; subclasses implement the four methods."""

    def apply(self, v: Tensor) -> Tensor:
        """J v: (B, n) -> (B, m)."""
        raise NotImplementedError

    def dense(self) -> Tensor:
        """J as a (B, m, n) tensor."""
        raise NotImplementedError

    def pull(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor | None, Tensor]:
        """(J^T metric J, J^T forces): a metric of the input space (any form, or None) and (B, n, k)."""
        raise NotImplementedError

    def rows(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor, Tensor] | None:
        """Stackable rows (L (B, r, n), R (B, r, n + k)) with L^T R = [J^T metric J | J^T forces], or None
        when ``pull`` is cheaper on its own."""
        return None


class IdentityJacobian(Jacobian):
    """J = I (n x n)."""

    def __init__(self, like: Tensor):
        self.like = like  # (B, n): batch, size, dtype and device

    def apply(self, v: Tensor) -> Tensor:
        return v

    def dense(self) -> Tensor:
        B, n = self.like.shape
        return torch.eye(n, dtype=self.like.dtype, device=self.like.device).expand(B, n, n)

    def pull(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor | None, Tensor]:
        return (metric if metric is None or metric.ndim != 4 else full_metric(metric)), forces


class ConstantJacobian(Jacobian):
    """A constant J = S (m, n) for every batch entry; ``outer`` (m, n n) = the rows' outer products S_r S_r^T
    (flattened), so that the pullback of a diagonal metric g is one product g @ outer."""

    def __init__(self, S: Tensor, outer: Tensor, batch: int):
        self.S, self.outer, self.batch = S, outer, batch

    def apply(self, v: Tensor) -> Tensor:
        return v @ self.S.T

    def dense(self) -> Tensor:
        return self.S.expand(self.batch, *self.S.shape)

    def pull(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor | None, Tensor]:
        n = self.S.shape[1]
        if metric is not None:
            if metric.ndim == 2:
                metric = (metric @ self.outer).view(-1, n, n)
            else:
                metric = self.S.T @ full_metric(metric) @ self.S
        return metric, (forces.mT @ self.S).mT  # (B, n, k) by one product over the batch


class DenseJacobian(Jacobian):
    """A general J (B, m, n)."""

    def __init__(self, J: Tensor):
        self.J = J

    def apply(self, v: Tensor) -> Tensor:
        return mv(self.J, v)

    def dense(self) -> Tensor:
        return self.J

    def pull(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor | None, Tensor]:
        Jt = self.J.mT
        return (None if metric is None else Jt @ metric_times(metric, self.J)), Jt @ forces

    def rows(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor, Tensor] | None:
        MJ = torch.zeros_like(self.J) if metric is None else metric_times(metric, self.J)
        return self.J, torch.cat([MJ, forces], -1)


class ChainJacobian(Jacobian):
    """J = outer inner: specs are pulled through ``outer`` to the inner map's space, then through ``inner``."""

    def __init__(self, outer: Jacobian, inner: Jacobian):
        self.outer, self.inner = outer, inner

    def apply(self, v: Tensor) -> Tensor:
        return self.outer.apply(self.inner.apply(v))

    def dense(self) -> Tensor:
        inner = self.inner.dense()
        if isinstance(self.outer, PointRows):
            return self.outer.times(inner)
        return self.outer.dense() @ inner

    def pull(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor | None, Tensor]:
        return self.inner.pull(*self.outer.pull(metric, forces))

    def rows(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor, Tensor] | None:
        return self.inner.rows(*self.outer.pull(metric, forces))


def chain(outer: Jacobian, inner: Jacobian) -> Jacobian:
    """The Jacobian of a composition, outer after inner (an identity on either side drops out)."""
    if isinstance(outer, IdentityJacobian):
        return inner
    if isinstance(inner, IdentityJacobian):
        return outer
    return ChainJacobian(outer, inner)


class PointRows(Jacobian):
    """Rows on a space of P points of dimension d (B, P d): row (p, k) is ``directions[p, k]``^T on point p's
    coordinates, m = P K rows in (p, k) order. ``directions`` is stored component-major, (d, K, B, P), so
    every operation runs over contiguous (B, P) slabs.

    ``pull`` gives the point-space spec: blocks G_p = sum_k g_pk a_pk a_pk^T (B, P, d, d) and forces
    F_p = sum_k a_pk F_pk (B, P d, k); a full (non-diagonal) metric goes through the dense rows.
    """

    def __init__(self, directions: Tensor):
        self.a = directions  # (d, K, B, P)

    def _per_point(self, v: Tensor) -> Tensor:
        """(B, P K, ...) row values -> (K, B, P, ...)."""
        d, K, B, P = self.a.shape
        return v.view(B, P, K, *v.shape[2:]).movedim(2, 0)

    def apply(self, v: Tensor) -> Tensor:
        d, K, B, P = self.a.shape
        vp = v.view(B, P, d).permute(2, 0, 1).unsqueeze(1)  # (d, 1, B, P)
        return (self.a * vp).sum(0).permute(1, 2, 0).reshape(B, P * K)

    def dense(self) -> Tensor:
        d, K, B, P = self.a.shape
        eye = torch.eye(P, dtype=self.a.dtype, device=self.a.device)  # (P, P): point p's block
        rows = self.a.permute(2, 3, 1, 0)[:, :, :, None, :] * eye[:, None, :, None]  # (B, P, K, P, d)
        return rows.reshape(B, P * K, P * d)

    def times(self, J: Tensor) -> Tensor:
        """The rows times a (B, P d, n) point Jacobian, (B, P K, n)."""
        d, K, B, P = self.a.shape
        Jp = J.view(B, P, d, J.shape[-1]).movedim(2, 0).unsqueeze(1)  # (d, 1, B, P, n); sizes explicit: B may be 0
        return (self.a.unsqueeze(-1) * Jp).sum(0).permute(1, 2, 0, 3).reshape(B, P * K, J.shape[-1])

    def pull(self, metric: Tensor | None, forces: Tensor) -> tuple[Tensor | None, Tensor]:
        d, K, B, P = self.a.shape
        if metric is not None and metric.ndim != 2:
            rows = self.dense()
            metric = rows.mT @ full_metric(metric) @ rows
        elif metric is not None:
            weighted = self.a * self._per_point(metric)  # (d, K, B, P)
            G = (weighted.unsqueeze(1) * self.a.unsqueeze(0)).sum(2)  # (d, d, B, P)
            metric = G.permute(2, 3, 0, 1)  # (B, P, d, d)
        columns = forces.shape[-1]
        Fk = self._per_point(forces).movedim(-1, 0).unsqueeze(0)  # (1, k, K, B, P)
        if K == 0:  # no spheres: no force (explicit sizes: B or P may be 0 too)
            F = forces.new_zeros(d, columns, B, P)
        else:
            F = self.a[:, None, 0] * Fk[:, :, 0]  # (d, k, B, P): sum_k a_pk F_pk, one multiply-add per sphere
        for k in range(1, K):
            F = torch.addcmul(F, self.a[:, None, k], Fk[:, :, k])
        return metric, F.permute(2, 3, 0, 1).reshape(B, P * d, columns)


def assemble(specs: list[tuple[Jacobian, Tensor | None, Tensor]], n: int) -> tuple[Tensor, Tensor]:
    """The root spec sum_i (J_i^T M_i J_i, J_i^T F_i) of (J, metric, forces (B, m_i, k)) triples, as M (B, n, n)
    and F (B, n, k). Dense rows are stacked into one product; every other term is pulled on its own."""
    diagonal, full, forces, L, R = None, None, None, [], []
    for J, metric, F in specs:
        rows = J.rows(metric, F)
        if rows is not None:
            L.append(rows[0])
            R.append(rows[1])
            continue
        metric, F = J.pull(metric, F)
        forces = F if forces is None else forces + F
        metric = metric if metric is None or metric.ndim != 4 else full_metric(metric)  # points that are q itself
        if metric is not None and metric.ndim == 2:
            diagonal = metric if diagonal is None else diagonal + metric
        elif metric is not None:
            full = metric if full is None else full + metric
    if L:
        stacked = bmm((torch.cat(L, 1) if len(L) > 1 else L[0]).mT, torch.cat(R, 1) if len(R) > 1 else R[0])
        full = stacked[..., :n] if full is None else full + stacked[..., :n]
        forces = stacked[..., n:] if forces is None else forces + stacked[..., n:]
    if diagonal is not None:
        full = torch.diag_embed(diagonal) if full is None else full + torch.diag_embed(diagonal)
    return full, forces
