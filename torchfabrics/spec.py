"""Spectral semi-sprays (Sec. 3): the natural form M xdd + f = 0 and its algebra.

Batch-first: M (B, m, m), f (B, m). Pullback (eq. 4), combination (eq. 5), canonical form / metric
weighted average of accelerations (eq. 6-7), energization (Prop. 4.22, eq. 41-43).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from ._checks import data_checks


def mv(M: Tensor, v: Tensor) -> Tensor:
    """Batched matrix-vector product: (B, m, n) @ (B, n) -> (B, m)."""
    return (M @ v.unsqueeze(-1)).squeeze(-1)


def dot(a: Tensor, b: Tensor) -> Tensor:
    """Batched inner product over the last dim: (B, m), (B, m) -> (B,)."""
    return (a * b).sum(-1)


def solve(M: Tensor, rhs: Tensor) -> Tensor:
    """Solve M x = rhs for (B, n, n) metrics and (B, n) or (B, n, k) right-hand sides.

    A singular metric raises ``ValueError`` naming the batch entries: a fabric needs a positive definite
    root metric, which a base inertia leaf guarantees (paper Sec. 10.3.2). Non-finite inputs (a diverged
    state) raise ``ValueError`` saying so.
    """
    vec = rhs.ndim == M.ndim - 1
    x, info = torch.linalg.solve_ex(M, rhs.unsqueeze(-1) if vec else rhs)
    if data_checks() and (not bool(torch.isfinite(x).all()) or bool(info.any())):
        given = torch.isfinite(M).flatten(1).all(-1) & torch.isfinite(rhs).flatten(1).all(-1)
        if not bool(given.all()):
            idx = torch.nonzero(~given).flatten()[:8].tolist()
            raise ValueError(
                f"non-finite root metric or forces at batch entries {idx}: the state has diverged or left the "
                "domain of a task map (try a smaller dt)"
            )
        idx = torch.nonzero((info != 0) | ~torch.isfinite(x).flatten(1).all(-1)).flatten()[:8].tolist()
        raise ValueError(
            f"singular root metric at batch entries {idx}: a fabric needs a positive definite metric; "
            "add a base inertia leaf (torchfabrics.components.BaseInertia, paper Sec. 10.3.2)"
        )
    return x.squeeze(-1) if vec else x


@dataclass(frozen=True)
class Spec:
    """The differential equation ``M xdd + f = 0`` in natural form; M (B, m, m), f (B, m)."""

    M: Tensor
    f: Tensor

    def __post_init__(self) -> None:
        m = self.f.shape[-1]
        if self.M.shape[-2:] != (m, m) or self.M.shape[:-2] != self.f.shape[:-1]:
            raise ValueError(f"Spec needs M (B, m, m) and f (B, m); got {tuple(self.M.shape)}, {tuple(self.f.shape)}")

    def __add__(self, other: Spec) -> Spec:
        """Combination (eq. 5): (M1 + M2, f1 + f2)."""
        return Spec(self.M + other.M, self.f + other.f)

    def pull(self, J: Tensor, Jdqd: Tensor) -> Spec:
        """Pullback through x = phi(q) (eq. 4): (J^T M J, J^T (f + M Jdot qd)); J (B, m, n), Jdqd (B, m)."""
        Jt = J.mT
        return Spec(Jt @ self.M @ J, mv(Jt, self.f + mv(self.M, Jdqd)))

    def accel(self) -> Tensor:
        """Canonical acceleration xdd = -M^-1 f, (B, m)."""
        return -solve(self.M, self.f)

    @staticmethod
    def from_accel(M: Tensor, a: Tensor) -> Spec:
        """Natural form of the canonical spec (M, a): (M, -M a) (eq. 6)."""
        return Spec(M, -mv(M, a))

    def energize(self, energy: Spec, xd: Tensor) -> Spec:
        """Energize this spec's acceleration xdd = -M^-1 f with an energy's equations (Me, fe) (eq. 42).

        Returns (Me, fe + Pe (Me h - fe)) with h = M^-1 f, i.e. the same path bent to conserve the energy.
        """
        h = -self.accel()
        return energy.project(mv(energy.M, h) - energy.f, xd, add=energy.f)

    def project(self, g: Tensor, xd: Tensor, add: Tensor | None = None) -> Spec:
        """Zero-work projection Pe g = g - M xd (xd^T g) / (xd^T M xd) (Lemma 4.20); returns (M, add + Pe g)."""
        Pg = g - mv(self.M, xd) * safe_ratio(dot(xd, g), dot(xd, mv(self.M, xd))).unsqueeze(-1)
        return Spec(self.M, Pg if add is None else add + Pg)


def safe_ratio(num: Tensor, den: Tensor) -> Tensor:
    """num / den, and 0 where den == 0 (the limit of the energization terms at xd = 0), gradient-safe."""
    ok = den > torch.finfo(den.dtype).tiny
    return torch.where(ok, num / torch.where(ok, den, 1.0), 0.0)


def energy_alpha(M: Tensor, f: Tensor, xd: Tensor, a: Tensor) -> Tensor:
    """The alpha that makes ``xdd = a + alpha xd`` conserve the energy with equations M xdd + f = 0.

    alpha = -(xd^T M xd)^-1 xd^T (M a + f)  (eq. 41 and 105, with a = -h).  Shapes (B, n, n), (B, n) -> (B,).
    """
    return -safe_ratio(dot(xd, mv(M, a) + f), dot(xd, mv(M, xd)))
