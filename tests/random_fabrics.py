"""Seeded random smooth task maps, metrics, energies and geometries for the theory tests (float64)."""

from __future__ import annotations

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.jacobian import DenseJacobian, Linearization
from torchfabrics.maps import Context

D = torch.float64


def jacobians(map: tf.TaskMap, q: Tensor, qd: Tensor, **inputs) -> tuple[Tensor, Tensor, Tensor]:
    """x (B, m), the dense J (B, m, n) and Jdot qd (B, m) of ``map`` at q, qd (B, n)."""
    lin = tf.linearize(map, q, qd, **inputs)
    return lin.x, lin.J.dense(), lin.Jdqd


def randn(generator: torch.Generator, *shape: int, scale: float = 1.0) -> Tensor:
    return scale * torch.randn(*shape, generator=generator, dtype=D)


class SineMap(tf.TaskMap):
    """x = A q + c sin(W q + b): (B, n) -> (B, m), with analytic J = A + diag(c cos z) W and
    Jdot qd = -c sin(z) (W qd)^2 (z = W q + b)."""

    def __init__(self, n: int, m: int, generator: torch.Generator, bend: float = 0.5):
        super().__init__()
        self.A, self.W = randn(generator, m, n, scale=n**-0.5), randn(generator, m, n, scale=n**-0.5)
        self.b, self.c = randn(generator, m), bend * randn(generator, m)

    def forward(self, q: Tensor) -> Tensor:
        return q @ self.A.T + self.c * torch.sin(q @ self.W.T + self.b)

    def linearize(self, ctx: Context) -> Linearization:
        q, qd = ctx.q, ctx.qd
        z, w = q @ self.W.T + self.b, qd @ self.W.T  # (B, m)
        J = self.A + (self.c * torch.cos(z)).unsqueeze(-1) * self.W  # (B, m, n)
        xd = qd @ self.A.T + self.c * torch.cos(z) * w  # J qd
        return Linearization(self(q), xd, -self.c * torch.sin(z) * w * w, DenseJacobian(J))


class SineMetric(tf.Energy):
    """Le = 1/2 xd^T G(x) xd, G(x) = L L^T + floor I + sum_k s_k u_k u_k^T with s_k = exp(sin(w_k . x + b_k)):
    a random Riemannian energy (G >= floor I) with analytic terms
    f = Gdot xd - 1/2 d_x (xd^T G xd) = sum_k s_k cos(z_k) (u_k . xd) ((w_k . xd) u_k - 1/2 (u_k . xd) w_k)."""

    def __init__(self, m: int, generator: torch.Generator, floor: float = 0.5, terms: int = 3):
        super().__init__()
        L, self.U = randn(generator, m, m, scale=0.3), randn(generator, terms, m, scale=0.4)
        self.W, self.b = randn(generator, terms, m), randn(generator, terms)
        self.base = L @ L.T + floor * torch.eye(m, dtype=D)

    def metric(self, x: Tensor) -> Tensor:
        s = torch.exp(torch.sin(x @ self.W.T + self.b))  # (..., K)
        return self.base + torch.einsum("...k,ki,kj->...ij", s, self.U, self.U)

    def lagrangian(self, x: Tensor, xd: Tensor) -> Tensor:
        return 0.5 * (xd * (self.metric(x) @ xd.unsqueeze(-1)).squeeze(-1)).sum(-1)

    def forward(self, x: Tensor, xd: Tensor):
        z = x @ self.W.T + self.b  # (B, K)
        s, u, w = torch.exp(torch.sin(z)), xd @ self.U.T, xd @ self.W.T  # (B, K) each
        G = self.base + torch.einsum("bk,ki,kj->bij", s, self.U, self.U)
        c = s * torch.cos(z) * u  # (B, K)
        f = (c * w) @ self.U - 0.5 * (c * u) @ self.W
        return G, f, 0.5 * (xd * (G @ xd.unsqueeze(-1)).squeeze(-1)).sum(-1)


def random_metric(m: int, generator: torch.Generator, floor: float = 0.5, terms: int = 3):
    """The metric function G(x): (..., m) -> (..., m, m) of a random ``SineMetric``."""
    return SineMetric(m, generator, floor, terms).metric


def randers(m: int, generator: torch.Generator, floor: float = 0.5) -> tf.energy.Finsler:
    """A Randers structure Lg = sqrt(xd^T G(x) xd) + beta(x) . xd with |beta|_{G^-1} < 1: a Finsler energy
    whose metric depends on the velocity (Def. 5.4)."""
    G, V, c = random_metric(m, generator, floor), randn(generator, m, m), randn(generator, m)
    bound = 0.6 * floor**0.5 / m**0.5  # |beta| <= 0.6 sqrt(floor) <= 0.6 / |G^-1|^(1/2)

    def structure(x: Tensor, xd: Tensor) -> Tensor:
        quad = (xd * (G(x) @ xd.unsqueeze(-1)).squeeze(-1)).sum(-1)
        return torch.sqrt(quad) + (bound * torch.tanh(x @ V.T + c) * xd).sum(-1)

    return tf.energy.Finsler(structure)


def quadratic_generator(m: int, generator: torch.Generator, scale: float = 0.3) -> tf.geometry.Generator:
    """h2_i = sum_jk Gamma_ijk(x) xd_j xd_k with smoothly varying random coefficients (degree 2 in xd)."""
    gamma, W = randn(generator, m, m, m, scale=scale), randn(generator, m, m)

    def h2(x: Tensor, xd: Tensor) -> Tensor:
        modulation = 1 + 0.5 * torch.sin(x @ W.T)  # (..., m)
        return modulation * torch.einsum("ijk,...j,...k->...i", gamma, xd, xd)

    return tf.geometry.Generator(h2)


class CosinePotential(tf.Potential):
    """psi(x) = sum_k cos(w_k . x + b_k): smooth and bounded, with analytic gradient -sum_k sin(z_k) w_k."""

    def __init__(self, m: int, generator: torch.Generator, terms: int = 3):
        super().__init__()
        self.W, self.b = randn(generator, terms, m), randn(generator, terms)

    def forward(self, x: Tensor) -> Tensor:
        return torch.cos(x @ self.W.T + self.b).sum(-1)

    def gradient(self, x: Tensor) -> Tensor:
        return -torch.sin(x @ self.W.T + self.b) @ self.W


def potential_geometry(m: int, generator: torch.Generator, gain: float = 0.5) -> tf.PotentialGeometry:
    """h2 = gain |xd|^2 d psi for a random ``CosinePotential``."""
    return tf.PotentialGeometry(CosinePotential(m, generator), gain)


class SoftDistance(tf.Potential):
    """psi(x) = k (sqrt(1 + |x|^2) - 1): a finite potential (|d psi| < k, Def. 4.3) with its minimum at x = 0."""

    def __init__(self, k: float = 2.0):
        super().__init__()
        self.k = k

    def forward(self, x: Tensor) -> Tensor:
        return self.k * (torch.sqrt(1 + (x * x).sum(-1)) - 1)

    def gradient(self, x: Tensor) -> Tensor:
        return self.k * x / torch.sqrt(1 + (x * x).sum(-1, keepdim=True))


def load_example(name: str):
    """Import ``examples/<name>.py`` (not a package) by path, for its compute functions."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look modules up by name
    spec.loader.exec_module(module)
    return module
