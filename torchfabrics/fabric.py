"""The fabric: leaves on a transform tree, pulled back and energized at the root, forced, damped and
speed controlled (Sec. 6-9).

One call, for states q, qd (B, n):

    leaves     x = phi(q), J, Jdot qd;  Me, fe, He = energy(x, xd);  h2 = geometry(x, xd)
    pull back  M = sum J^T Me J,  f_h = sum J^T Me (h2 + Jdot qd),  f_e = sum J^T (fe + Me Jdot qd)
    root       h = M^-1 f_h (metric weighted average of the geometries, Prop. 6.2)
    force      d_q psi = sum J^T d_x psi (eq. 8, 113-114)
    energize   alpha_Le makes xdd = -h + alpha_Le qd conserve He (eq. 41, Thm. 6.1)
    speed      alpha_ex = eta alpha_ex^0 + (1 - eta) alpha_ex^psi (eq. 89, 104-109)
    damp       beta = damping + max(0, alpha_ex - alpha_Le) (eq. 118)
    qdd = -h - M^-1 d_q psi + (alpha_ex - beta) qd

With beta - (alpha_ex - alpha_Le) >= damping.minimum > 0 the total energy He + psi decreases at the
rate -(beta - alpha_ex + alpha_Le) qd^T M qd, so the forced system comes to rest (Prop. 8.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from ._checks import check_inputs, check_positive, check_state
from .energy import Energy
from .geometry import Geometry
from .maps import TaskMap
from .ops import norm, tanh_switch
from .potential import Potential
from .spec import dot, mv, safe_ratio, solve


class Leaf(nn.Module):
    """A behaviour on a task space: ``map`` x = phi(q), ``energy`` (its metric is the priority) and
    ``geometry`` h2 (None: flat). With an elementwise energy the m coordinates form a leaf group."""

    def __init__(self, map: TaskMap, energy: Energy, geometry: Geometry | None = None):
        super().__init__()
        self.map, self.energy, self.geometry = map, energy, geometry

    def task_terms(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict) -> tuple[Tensor, ...]:
        """J (B, m, n) and the task-space terms Me J (B, m, n), Me (h2 + Jdot qd) (B, m),
        fe + Me Jdot qd (B, m) and He (B,); J^T of the first three are the root M, f_h, f_e (eq. 4, 7)."""
        x, J, Jdqd = self.map.evaluate(q, qd, inputs, cache)  # (B, m), (B, m, n), (B, m)
        xd = mv(J, qd)
        Me, fe, He = self.energy.terms(x, xd)
        h2 = None if self.geometry is None else self.geometry(x, xd)
        if Me.ndim == xd.ndim:  # a diagonal metric, (B, m)
            MJ, Mk = Me.unsqueeze(-1) * J, Me * Jdqd
            Mh = Mk if h2 is None else Me * h2 + Mk
        else:
            MJ, Mk = Me @ J, mv(Me, Jdqd)
            Mh = Mk if h2 is None else mv(Me, h2) + Mk
        return J, MJ, Mh, fe + Mk, He

    def pulled(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict) -> tuple[Tensor, ...]:
        """Root contributions M (B, n, n), f_h (B, n), f_e (B, n) and the energy He (B,)."""
        J, MJ, fh, fe, He = self.task_terms(q, qd, inputs, cache)
        return J.mT @ MJ, mv(J.mT, fh), mv(J.mT, fe), He


class Forcing(nn.Module):
    """A forcing potential psi(phi(q)) on a task space; the root force is J^T d_x psi (eq. 8)."""

    def __init__(self, map: TaskMap, potential: Potential):
        super().__init__()
        self.map, self.potential = map, potential

    def task_terms(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict, value: bool) -> tuple:
        """J (B, m, n), d_x psi (B, m) and, if ``value``, psi (B,) (else None)."""
        x, J, _ = self.map.evaluate(q, qd, inputs, cache)
        psi = None
        if value:
            psi = self.potential(x)
            psi = psi.sum(-1) if self.potential.elementwise else psi
        return J, self.potential.gradient(x), psi

    def pulled(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict, value: bool) -> tuple:
        """d_q psi (B, n) and, if ``value``, psi (B,) (else None)."""
        J, g, psi = self.task_terms(q, qd, inputs, cache, value)
        return mv(J.mT, g), psi


class Damping(nn.Module):
    """beta = minimum + gain * s(|x|), s = 0.5 (tanh(-rate (|x| - radius)) + 1) (eq. 118, 126).

    ``map`` is the space where the switch is measured (e.g. the attractor's goal offset); without a map
    beta = minimum + gain. ``minimum`` > 0 is what makes convergence strict.
    """

    def __init__(
        self,
        minimum: float = 0.01,
        gain: float = 6.5,
        map: TaskMap | None = None,
        rate: float = 0.5,
        radius: float = 1.5,
    ):
        super().__init__()
        self.minimum = check_positive(minimum, "minimum")
        self.gain = check_positive(gain, "gain", allow_zero=True)
        self.rate, self.radius, self.map = float(rate), float(radius), map

    @property
    def inputs(self) -> tuple[str, ...]:
        return () if self.map is None else self.map.inputs

    def forward(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict) -> Tensor:
        if self.map is None:
            return torch.full(q.shape[:1], self.minimum + self.gain, dtype=q.dtype, device=q.device)
        x = self.map.evaluate(q, qd, inputs, cache)[0]
        return self.minimum + self.gain * tanh_switch(norm(x), self.rate, self.radius)


class SpeedControl(nn.Module):
    """Execution energy regulation (Sec. 8) of Lex = 1/2 |qd|^2 toward Lex_d = 1/2 speed^2.

    eta = 0.5 (tanh(-rate (Lex - Lex_d) - shift) + 1) (eq. 127): near 1 lets the potential's energy in
    (below the target speed), near 0 keeps Lex constant (above it).
    """

    def __init__(self, speed: float = 2.0, rate: float = 2.0, shift: float = 0.0):
        super().__init__()
        self.speed = check_positive(speed, "speed")
        self.rate, self.shift = check_positive(rate, "rate"), float(shift)

    def eta(self, qd: Tensor) -> Tensor:
        """(B,) in [0, 1] at the velocities qd (B, n)."""
        return self.switch(0.5 * dot(qd, qd))

    def switch(self, lex: Tensor) -> Tensor:
        """eta (B,) from the execution energy Lex (B,) (eq. 127)."""
        return 0.5 * (torch.tanh(-self.rate * (lex - 0.5 * self.speed**2) - self.shift) + 1.0)


@dataclass(frozen=True)
class FabricInfo:
    """Diagnostics of one fabric evaluation (B = batch, n = configuration dim)."""

    M: Tensor  # (B, n, n) root metric
    h: Tensor  # (B, n) root geometry: the nominal acceleration is -h
    force: Tensor  # (B, n) d_q psi
    accel_forced: Tensor  # (B, n) -h - M^-1 d_q psi, before energization/damping terms
    energy: Tensor  # (B,) system energy He (sum of the leaves' Hamiltonians)
    potential: Tensor  # (B,) psi
    alpha_le: Tensor  # (B,) energization coefficient of the geometry
    alpha_ex: Tensor  # (B,) execution energy coefficient
    beta: Tensor  # (B,) total damping
    eta: Tensor | None  # (B,) speed-control switch (None without speed control)


class Fabric(nn.Module):
    """A geometric fabric on an n-dimensional configuration space.

    ``fabric(q, qd, **inputs) -> qdd`` (B, n); ``return_info=True`` also returns a ``FabricInfo``.
    Per-call inputs (goals, obstacles, ...) are keyword arguments; ``fabric.inputs`` lists them.

    Args:
        leaves: behaviours (``Leaf``); together their metrics must be positive definite (add a base
            inertia leaf).
        forcing: potentials (``Forcing``) that the fabric optimizes.
        damping: ``Damping`` (None: no damping beyond the speed-control bound, an energy-conserving system).
        speed: ``SpeedControl`` (None: the execution energy is the system energy, alpha_ex = alpha_Le).
    """

    def __init__(
        self,
        leaves: list[Leaf],
        forcing: list[Forcing] = (),
        damping: Damping | None = None,
        speed: SpeedControl | None = None,
    ):
        super().__init__()
        if not leaves:
            raise ValueError("leaves must hold at least one Leaf (e.g. a base inertia leaf)")
        for name, items, kind in (("leaves", leaves, Leaf), ("forcing", forcing, Forcing)):
            for i, item in enumerate(items):
                if not isinstance(item, kind):
                    raise TypeError(f"{name}[{i}] must be a {kind.__name__}; got {type(item).__name__}")
        self.leaves, self.forcing = nn.ModuleList(leaves), nn.ModuleList(forcing)
        self.damping, self.speed = damping, speed
        names = [m.map.inputs for m in [*leaves, *forcing]] + [() if damping is None else damping.inputs]
        self.inputs = tuple(sorted({k for ks in names for k in ks}))
        self._input_set = frozenset(self.inputs)

    def forward(self, q: Tensor, qd: Tensor, return_info: bool = False, **inputs: Tensor):
        q, qd = check_state(q, qd)
        check_inputs(inputs, self._input_set, "Fabric")
        cache: dict = {}
        M, fh, fe, He = self._pull_leaves(q, qd, inputs, cache, return_info)
        force, psi = self._pull_forcing(q, qd, inputs, cache, return_info)
        sol = solve(M, torch.cat([fh, force.unsqueeze(-1)], -1))  # (B, n, 2): h, M^-1 d_q psi
        h, accel = sol[..., 0], -sol[..., 0] - sol[..., 1]
        # qd . [M qd, f_h, f_e, h, M^-1 d_q psi, qd] in one product, (B, 6)
        column = qd.unsqueeze(-1)  # (B, n, 1)
        dots = (column.mT @ torch.cat([M @ column, fh, fe, sol, column], -1)).squeeze(-2)
        qMq, q_fh, q_fe, q_h, q_s, qq = dots.unbind(-1)
        alpha_le = safe_ratio(q_fh - q_fe, qMq)  # eq. 41 with M h = f_h
        eta, beta = None, torch.zeros_like(alpha_le)
        if self.speed is None:
            alpha_ex = alpha_le
        else:  # Euclidean execution energy (eq. 106): alpha_ex = -qd . (eta (-h) + (1 - eta) accel) / |qd|^2
            eta = self.speed.switch(0.5 * qq)
            alpha_ex = safe_ratio(q_h + (1 - eta) * q_s, qq)
            beta = torch.relu(alpha_ex - alpha_le)
        if self.damping is not None:
            beta = beta + self.damping(q, qd, inputs, cache)
        qdd = accel + (alpha_ex - beta).unsqueeze(-1) * qd
        if not return_info:
            return qdd
        return qdd, FabricInfo(M, h, force, accel, He, psi, alpha_le, alpha_ex, beta, eta)

    def geometry(self, q: Tensor, qd: Tensor, **inputs: Tensor) -> Tensor:
        """The unenergized, unforced root geometry's acceleration -h (B, n) (Prop. 6.2)."""
        q, qd = check_state(q, qd)
        check_inputs(inputs, self._input_set, "Fabric.geometry")
        M, fh, _, _ = self._pull_leaves(q, qd, inputs, {}, False)
        return -solve(M, fh[..., 0])

    def _pull_leaves(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict, energy: bool) -> tuple:
        """The root metric M (B, n, n), f_h and f_e as columns (B, n, 1) and, if ``energy``, He (B,) (else None).

        The leaves' task-space terms are stacked row-wise and pulled back with one product each.
        """
        terms = [leaf.task_terms(q, qd, inputs, cache) for leaf in self.leaves]
        J, MJ, fh, fe = (torch.cat(rows, 1) for rows in zip(*(t[:4] for t in terms), strict=True))
        Jt = J.mT  # (B, n, R)
        He = torch.stack([t[4] for t in terms], -1).sum(-1) if energy else None
        return Jt @ MJ, Jt @ fh.unsqueeze(-1), Jt @ fe.unsqueeze(-1), He

    def _pull_forcing(self, q: Tensor, qd: Tensor, inputs: dict, cache: dict, value: bool) -> tuple:
        """d_q psi (B, n) = sum J^T d_x psi and, if ``value``, psi (B,) (else None)."""
        if not self.forcing:
            return torch.zeros_like(q), torch.zeros_like(q[:, 0]) if value else None
        Js, gs, psis = zip(*(term.task_terms(q, qd, inputs, cache, value) for term in self.forcing), strict=True)
        force = mv(torch.cat(Js, 1).mT, torch.cat(gs, 1))
        return force, torch.stack(psis, -1).sum(-1) if value else None
