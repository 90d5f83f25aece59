"""Spectral semi-sprays (Sec. 3): the natural form M xdd + f = 0 and its algebra.

Batch-first: M (B, m, m), f (B, m). Pullback (eq. 4), combination (eq. 5), canonical form / metric
weighted average of accelerations (eq. 6-7), energization (Prop. 4.22, eq. 41-43).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from .checks import data_checks


def mv(M: Tensor, v: Tensor) -> Tensor:
    """Batched matrix-vector product: (B, m, n) @ (B, n) -> (B, m)."""
    return (M @ v.unsqueeze(-1)).squeeze(-1)


def bmm(a: Tensor, b: Tensor) -> Tensor:
    """a @ b for batches of small matrices, (B, m, k) @ (B, k, n) -> (B, m, n). Inside ``torch.compile`` a broadcast
    product and sum, which inductor fuses into one loop: its extern bmm calls BLAS once per matrix at these sizes."""
    if torch.compiler.is_compiling():
        return (a.unsqueeze(-1) * b.unsqueeze(-3)).sum(-2)
    return a @ b


def dot(a: Tensor, b: Tensor) -> Tensor:
    """Batched inner product over the last dim: (B, m), (B, m) -> (B,)."""
    return (a * b).sum(-1)


NEAR_SINGULAR = 2.0**-8  # a metric is near-singular when its estimated condition number exceeds this / eps


def solve(M: Tensor, rhs: Tensor) -> Tensor:
    """Solve M x = rhs for (B, n, n) metrics and (B, n) or (B, n, k) right-hand sides.

    A singular metric raises ``ValueError`` naming the batch entries: a fabric needs a positive definite
    root metric, which a base inertia leaf guarantees (paper Sec. 10.3.2). So does a near-singular one, whose
    solution would be rounding noise (e.g. an end-effector attractor alone on a redundant arm: 1e17 accelerations):
    its condition number, estimated as ``condition_estimate`` does, exceeds ``NEAR_SINGULAR`` / eps of the dtype
    (1.8e13 in float64, 3.3e4 in float32). Non-finite inputs (a diverged state) raise ``ValueError`` saying so.
    These value checks run only while ``data_checks()`` is on; they add two columns to the one LU solve.
    """
    vec = rhs.ndim == M.ndim - 1
    b = rhs.unsqueeze(-1) if vec else rhs
    check = data_checks()
    probe = check and b.shape[:-1] == M.shape[:-1]  # probe columns share the factorization of M
    if probe:
        scale, columns = _probes(M)
        b = torch.cat([b, columns], -1)
    x, info = _solve_ex(M, b)
    if check:
        if probe:
            cond = _condition(scale, x[..., -2:])
            x = x[..., :-2]
        else:
            cond = condition_estimate(M)
        _raise_if_singular(M, rhs, x, info, cond)
    return x.squeeze(-1) if vec else x


UNROLLED = 12  # inside torch.compile, metrics up to this size are factorized by ``cholesky_solve`` (unrolled)
ASYMMETRY = 1024  # |M - M^T| above this many eps of max |M| is not rounding: such an M is not symmetric


def _solve_ex(M: Tensor, b: Tensor) -> tuple[Tensor, Tensor]:
    """``torch.linalg.solve_ex(M, b)``: (x (*, n, k), info (*,) int32, 0 where solved). Inside ``torch.compile`` a
    small metric is factorized by ``cholesky_solve`` instead (one fused loop over the batch, no LAPACK call per
    matrix); where M is not symmetric positive definite its x is not finite, and a compiled fabric's edge check
    sends that row to the eager path (LU), which gives the eager result or error."""
    if torch.compiler.is_compiling() and M.shape[-1] <= UNROLLED:
        limit = ASYMMETRY * torch.finfo(M.dtype).eps * M.abs().amax((-2, -1))
        symmetric = (M - M.mT).abs().amax((-2, -1)) <= limit  # cholesky_solve reads the lower triangle only
        x = torch.where(symmetric[..., None, None], cholesky_solve(M, b), float("nan"))
        return x, (~torch.isfinite(x).flatten(-2).all(-1)).to(torch.int32)
    return torch.linalg.solve_ex(M, b)


def cholesky_solve(M: Tensor, b: Tensor) -> Tensor:
    """x = M^-1 b (*, n, k) for symmetric positive definite M (*, n, n) by a Cholesky factorization M = L L^T written
    out entry by entry (O(n^3 / 3) elementwise ops on (*,) tensors: for small n, which torch.compile fuses into one
    loop over the batch). Not finite where M is not positive definite (the square root of a negative pivot)."""
    n = M.shape[-1]
    L = [[M[..., i, j] for j in range(i + 1)] for i in range(n)]  # the lower triangle, overwritten by L
    inv = []  # 1 / L_jj
    for j in range(n):
        for k in range(j):
            L[j][j] = L[j][j] - L[j][k] * L[j][k]
        inv.append(torch.rsqrt(L[j][j]))
        L[j][j] = L[j][j] * inv[j]
        for i in range(j + 1, n):
            for k in range(j):
                L[i][j] = L[i][j] - L[i][k] * L[j][k]
            L[i][j] = L[i][j] * inv[j]
    y = []  # L y = b, rows (*, k)
    for i in range(n):
        r = b[..., i, :]
        for k in range(i):
            r = r - L[i][k].unsqueeze(-1) * y[k]
        y.append(r * inv[i].unsqueeze(-1))
    x: list = [None] * n  # L^T x = y
    for i in reversed(range(n)):
        r = y[i]
        for k in range(i + 1, n):
            r = r - L[k][i].unsqueeze(-1) * x[k]
        x[i] = r * inv[i].unsqueeze(-1)
    return torch.stack(x, -2)


_PROBES: dict[int, Tensor] = {}  # n -> _probe_vectors(n) (a plain dict: torch.compile reads it as a constant)


def _probe_vectors(n: int) -> Tensor:
    """Two unit probe vectors (n, 2), float64: p_i = sqrt(prime_i) and (-1)^i sqrt(prime_i). Square roots of distinct
    primes have no rational relation, so no null vector with rational entries (e.g. e_i - e_j: two coordinates that
    move together) is orthogonal to them, as it would be to the vector of ones."""
    if n not in _PROBES:
        _PROBES[n] = _make_probes(n)
    return _PROBES[n]


def _make_probes(n: int) -> Tensor:
    primes, k = [], 2
    while len(primes) < n:
        if all(k % p for p in primes if p * p <= k):
            primes.append(k)
        k += 1
    root = torch.tensor(primes, dtype=torch.float64).sqrt()
    sign = 1.0 - 2.0 * (torch.arange(n) % 2).double()
    p = torch.stack([root, sign * root], -1)
    return p / p.norm(dim=0)


def _probes(M: Tensor) -> tuple[Tensor, Tensor]:
    """The Jacobi scale s = |diag M|^-1/2 (*, n) and the two probe columns D^1/2 p (*, n, 2) (``_probe_vectors``)
    whose solutions give ``_condition``."""
    with torch.no_grad():
        d = M.detach().diagonal(dim1=-2, dim2=-1).abs()
        s = torch.where(d > 0, d, torch.ones_like(d)).rsqrt()  # (*, n)
        p = _probe_vectors(M.shape[-1]).to(device=M.device, dtype=M.dtype)
        return s, p / s.unsqueeze(-1)


def _condition(s: Tensor, y: Tensor) -> Tensor:
    """max_k |S^-1 p_k| (*,) from the probe solutions y = M^-1 D^1/2 p (*, n, 2): with S = D^-1/2 M D^-1/2 (unit
    diagonal, so |S| is in [1, n] when M is positive definite), a lower bound on cond(S), tight when M is
    near-singular (the probes' component along the null direction dominates)."""
    with torch.no_grad():
        return torch.linalg.vector_norm(y.detach() / s.unsqueeze(-1), dim=-2).amax(-1)


def condition_estimate(M: Tensor) -> Tensor:
    """A cheap estimate (B,) of the condition number of the Jacobi-scaled metric D^-1/2 M D^-1/2 (D = diag M) of
    (B, n, n) metrics: one LU solve with two probe columns (``solve`` shares its factorization). Inf where M is
    exactly singular."""
    s, columns = _probes(M)
    with torch.no_grad():
        y, info = _solve_ex(M.detach(), columns)
        cond = _condition(s, y)
        return torch.where((info == 0) & torch.isfinite(cond), cond, torch.full_like(cond, float("inf")))


def _raise_if_singular(M: Tensor, rhs: Tensor, x: Tensor, info: Tensor, cond: Tensor) -> None:
    """``solve``'s value checks, one device sync when nothing is wrong."""
    limit = NEAR_SINGULAR / torch.finfo(M.dtype).eps
    bad = (info != 0) | ~torch.isfinite(x).flatten(info.ndim).all(-1) | ~(cond <= limit)
    if not bool(bad.any()):
        return
    given = torch.isfinite(M).flatten(info.ndim).all(-1) & torch.isfinite(rhs).flatten(info.ndim).all(-1)
    if not bool(given.all()):
        idx = torch.nonzero(~given.flatten()).flatten()[:8].tolist()
        raise ValueError(
            f"non-finite root metric or forces at batch entries {idx}: the state has diverged or left the "
            "domain of a task map (try a smaller dt)"
        )
    hint = "add a base inertia leaf (torchfabrics.components.BaseInertia, paper Sec. 10.3.2)"
    singular = ((info != 0) | ~torch.isfinite(x).flatten(info.ndim).all(-1)).flatten()
    if bool(singular.any()):
        idx = torch.nonzero(singular).flatten()[:8].tolist()
        raise ValueError(
            f"singular root metric at batch entries {idx}: a fabric needs a positive definite metric; {hint}"
        )
    near = bad.flatten()
    idx = torch.nonzero(near).flatten()[:8].tolist()
    worst = float(cond.flatten()[near].max())
    raise ValueError(
        f"near-singular root metric at batch entries {idx} (estimated condition number {worst:.2g} > {limit:.2g}, "
        f"the limit for {M.dtype}): its solution would be rounding noise; a fabric needs a positive definite "
        f"metric; {hint}{', or use float64' if M.dtype != torch.float64 else ''}"
    )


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
        a = self.accel()
        return Spec.from_accel(energy.M, a + energy_alpha(energy.M, energy.f, xd, a).unsqueeze(-1) * xd)

    def project(self, g: Tensor, xd: Tensor, add: Tensor | None = None) -> Spec:
        """Zero-work projection Pe g = g - M xd (xd^T g) / (xd^T M xd) (Lemma 4.20); returns (M, add + Pe g)."""
        Mxd = mv(self.M, xd)
        Pg = g + Mxd * alpha_of(dot(xd, g), dot(xd, Mxd)).unsqueeze(-1)
        return Spec(self.M, Pg if add is None else add + Pg)


def safe_ratio(num: Tensor, den: Tensor) -> Tensor:
    """num / den, and 0 where den == 0 (the limit of the energization terms at xd = 0), gradient-safe."""
    ok = den > torch.finfo(den.dtype).tiny
    return torch.where(ok, num / torch.where(ok, den, 1.0), 0.0)


def energy_alpha(M: Tensor, f: Tensor, xd: Tensor, a: Tensor) -> Tensor:
    """The alpha that makes ``xdd = a + alpha xd`` conserve the energy with equations M xdd + f = 0.

    alpha = -(xd^T M xd)^-1 xd^T (M a + f)  (eq. 41 and 105, with a = -h).  Shapes (B, n, n), (B, n) -> (B,).
    """
    return alpha_of(dot(xd, mv(M, a) + f), dot(xd, mv(M, xd)))


def alpha_of(work: Tensor, kinetic: Tensor) -> Tensor:
    """The energization coefficient alpha = -work / kinetic (B,) from work = xd^T (M a + f) and kinetic =
    xd^T M xd (eq. 41, 105); 0 at rest. Every energization (``Spec``, ``energy_alpha``, ``Fabric``) uses it."""
    return -safe_ratio(work, kinetic)
