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

Dynamic fabrics (Spahn et al., "Dynamic Optimization Fabrics", 2023). An input that moves (an obstacle set with
velocities, a ``Goal`` with a velocity) makes a map time dependent, x = phi(q, t): its rate xd = J qd + d_t phi is the
*relative* rate and its curvature term carries the reference's acceleration (the pulled-back force gains -M x~dd),
so each leaf's metric, geometry and forces act in relative coordinates. The root energizes and damps the relative
velocity v = M^-1 u, u = sum J_i^T Me_i xd_i~, where xd_i~ is a leaf's relative rate, except for barrier leaves,
whose rate counts as the robot's own J_i qd (v = qd when no goal moves): with dHe/dt = u . qdd + sum_i xd_i~ . f_e,i,
alpha_Le makes qdd = -h + alpha_Le v conserve He = sum_i He_i(x_i, xd_i~), and qdd = -h - M^-1 d_q psi +
(alpha_ex - beta) v. So when every leaf and the potential are relative to one moving goal, He + psi decreases at
-(beta - alpha_ex + alpha_Le) v^T M v in its frame (Spahn et al., Prop. IV.4 and Lemma IV.11: convergence to a moving
goal). A moving obstacle is a moving boundary: its barrier's metric switch, geometry and curvature see the approach
(a robot at rest moves away from an obstacle coming at it), but the energy it brings is not conserved: it does
work on the fabric (energizing relative to it would divide its power by a metric that its activation switch takes to
0: unbounded accelerations at the activation distance).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple

import torch
from torch import Tensor, nn

from . import tree
from .checks import (
    check_inputs,
    check_instance,
    check_positive,
    check_real,
    check_state,
    check_tensor,
    data_checks,
)
from .energy import Energy
from .geometry import Geometry
from .jacobian import Jacobian, add_metrics, assemble
from .maps import Context, TaskMap
from .ops import norm, tanh_switch
from .potential import Potential
from .spec import alpha_of, dot, mv, solve


class LeafTerms(NamedTuple):
    """A leaf's spec in its task space (m coordinates); pulled back along ``J`` the forces give the root M, f_h and
    f_e (eq. 4, 7)."""

    J: Jacobian  # the map's structured Jacobian (B, m, n)
    metric: Tensor  # Me: (B, m) diagonal or (B, m, m)
    f_h: Tensor  # (B, m) Me (h2 + Jdot qd): the geometry's force
    f_e: Tensor  # (B, m) fe + Me Jdot qd: the energy's force
    energy: Tensor  # (B,) He


class ForcingTerms(NamedTuple):
    """A forcing term in its task space: the root force is J^T ``gradient`` (eq. 8)."""

    J: Jacobian  # (B, m, n)
    gradient: Tensor  # (B, m) d_x psi
    potential: Tensor | None  # (B,) psi (None when not asked for)


class Leaf(nn.Module):
    """A behaviour on a task space: ``map`` x = phi(q), ``energy`` (its metric is the priority) and
    ``geometry`` h2 (None: flat). With an elementwise energy the m coordinates form a leaf group.

    ``barrier = True`` (class attribute) marks a leaf whose task coordinates are distances that must stay > 0
    (limits, obstacles, floor, self-collision): the safe step (``torchfabrics.integrate``) keeps them positive."""

    barrier: bool = False

    def __init__(self, map: TaskMap, energy: Energy, geometry: Geometry | None = None):
        super().__init__()
        check_instance(map, "map", TaskMap)
        check_instance(energy, "energy", Energy)
        check_instance(geometry, "geometry", Geometry, optional=True)
        self.map, self.energy, self.geometry = map, energy, geometry

    def terms(self, ctx: Context) -> LeafTerms:
        """The leaf's spec at ``ctx``'s state (its map evaluated once per context)."""
        x, xd, Jdqd, J = ctx(self.map)  # (B, m) each and the Jacobian
        Me, fe, He = self.energy.terms(x, xd)
        h2 = None if self.geometry is None else self.geometry(x, xd)
        Mk = _times(Me, Jdqd)
        return LeafTerms(J, Me, Mk if h2 is None else _times(Me, h2) + Mk, fe + Mk, He)

    @property
    def inputs(self) -> tuple[str, ...]:
        """The per-call inputs the leaf takes: its map's."""
        return self.map.inputs

    def forcing(self, ctx: Context, value: bool = False) -> ForcingTerms | None:
        """A forcing term the leaf brings on its own task space (a barrier's rest potential), or None (the default)."""
        return None

    def report(self, ctx: Context, metric: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """A barrier leaf's distances x, rates xd and energies 1/2 xd_i (Me xd)_i (B, m) each, in a layout that is the
        same at every state (what the safe step compares); ``metric``: the leaf's Me at ``ctx``."""
        lin = ctx(self.map)
        return lin.x, lin.xd, 0.5 * lin.xd * _times(metric, lin.xd)


class Weighted(Leaf):
    """``leaf`` with its metric, forces and energy scaled by a per-call input w (B,) >= 0 named ``weight_input``
    (e.g. an agent's weight of the posture term). For every fixed w it is a leaf whose metric is the original
    times a non-negative constant, so the fabric stays one (the theorems hold; w = 0 removes the leaf). A barrier
    leaf is refused: its weight 0 would switch its boundary off."""

    def __init__(self, leaf: Leaf, weight_input: str):
        nn.Module.__init__(self)
        check_instance(leaf, "leaf", Leaf)
        if leaf.barrier:
            raise ValueError(f"leaf must not be a barrier leaf (a weight 0 would remove its boundary); got "
                             f"{type(leaf).__name__}")  # fmt: skip
        if not isinstance(weight_input, str) or not weight_input.isidentifier():
            raise TypeError(f"weight_input must be an input name (a Python identifier); got {weight_input!r}")
        self.leaf, self.map, self.weight_input = leaf, leaf.map, weight_input

    @property
    def inputs(self) -> tuple[str, ...]:
        return self.map.inputs + (self.weight_input,)

    def terms(self, ctx: Context) -> LeafTerms:
        J, Me, fh, fe, He = self.leaf.terms(ctx)
        w = check_tensor(ctx.inputs[self.weight_input], self.weight_input, (fh.shape[0],), like=fh)  # (B,)
        if data_checks() and not bool((w >= 0).all()):  # compiled fabrics check it at their edges
            raise ValueError(f"{self.weight_input} (a leaf's weight) must be >= 0")
        wm = w.reshape(-1, *([1] * (Me.dim() - 1)))
        return LeafTerms(J, wm * Me, w[:, None] * fh, w[:, None] * fe, w * He)


class Forcing(nn.Module):
    """A forcing potential psi(phi(q)) on a task space; the root force is J^T d_x psi (eq. 8).

    ``gain_input`` names an optional per-call input g (B,) >= 0 that scales the potential, psi -> g psi (e.g.
    set by a network; keep it bounded so the potential stays finite, Def. 4.3). ``inputs``: the map's and it.
    """

    def __init__(self, map: TaskMap, potential: Potential, gain_input: str | None = None):
        super().__init__()
        check_instance(map, "map", TaskMap)
        check_instance(potential, "potential", Potential)
        if gain_input is not None and (not isinstance(gain_input, str) or not gain_input.isidentifier()):
            raise TypeError(f"gain_input must be None or an input name (a Python identifier); got {gain_input!r}")
        self.map, self.potential, self.gain_input = map, potential, gain_input
        self.inputs = map.inputs + (() if gain_input is None else (gain_input,))

    def terms(self, ctx: Context, value: bool = False) -> ForcingTerms:
        """J, d_x psi and, if ``value``, psi at ``ctx``'s state."""
        x, _, _, J = ctx(self.map)
        psi = None
        if value:
            psi = self.potential(x)
            psi = psi.sum(-1) if self.potential.elementwise else psi
        grad = self.potential.gradient(x)
        if self.gain_input is None:
            return ForcingTerms(J, grad, psi)
        g = check_tensor(ctx.inputs[self.gain_input], self.gain_input, (x.shape[0],), like=x)  # (B,)
        if data_checks() and not bool((g >= 0).all()):  # compiled fabrics check it at their edges
            raise ValueError(f"{self.gain_input} (a potential's gain) must be >= 0")
        return ForcingTerms(J, g.unsqueeze(-1) * grad, None if psi is None else g * psi)


class Damping(nn.Module):
    """beta = minimum + gain * s(|x|), s = 0.5 (tanh(-rate (|x| - radius)) + 1) (eq. 118, 126).

    ``map`` is the space where the switch is measured (e.g. the attractor's goal offset); without a map
    beta = minimum + gain. ``minimum`` > 0 is what makes convergence strict.
    """

    learnable = ("minimum", "gain")  # damping (eq. 118); see torchfabrics.parameters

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
        self.rate, self.radius = check_positive(rate, "rate"), check_positive(radius, "radius", allow_zero=True)
        self.map = check_instance(map, "map", TaskMap, optional=True)

    @property
    def inputs(self) -> tuple[str, ...]:
        return () if self.map is None else self.map.inputs

    def forward(self, ctx: Context) -> Tensor:
        """beta (B,) at ``ctx``'s state."""
        if self.map is None:
            return (self.minimum + self.gain) * torch.ones_like(ctx.q[:, 0])  # constants may be learnable tensors
        x = ctx(self.map).x  # shares the leaves' evaluation of the map
        return self.minimum + self.gain * tanh_switch(norm(x), self.rate, self.radius)


class SpeedControl(nn.Module):
    """Execution energy regulation (Sec. 8) of Lex = 1/2 |qd|^2 toward Lex_d = 1/2 speed^2.

    eta = 0.5 (tanh(-rate (Lex - Lex_d) - shift) + 1) (eq. 127): near 1 lets the potential's energy in
    (below the target speed), near 0 keeps Lex constant (above it).
    """

    learnable = ("speed",)  # target execution speed (eq. 127); see torchfabrics.parameters

    def __init__(self, speed: float = 2.0, rate: float = 2.0, shift: float = 0.0):
        super().__init__()
        self.speed = check_positive(speed, "speed")
        self.rate, self.shift = check_positive(rate, "rate"), check_real(shift, "shift")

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
    barriers: Tensor  # (B, m) every barrier leaf's distances x, concatenated (m = 0 without barrier leaves)
    barrier_rates: Tensor  # (B, m) their rates xd
    barrier_energies: Tensor  # (B, m) their share of He, 1/2 xd_i (Me xd)_i (0 while receding: eq. 135's switch)


class Fabric(nn.Module):
    """A geometric fabric on an n-dimensional configuration space.

    ``fabric(q, qd, **inputs) -> qdd`` (B, n); ``return_info=True`` also returns a ``FabricInfo``.
    Per-call inputs (goals, obstacles, ...) are keyword arguments; ``fabric.inputs`` lists them and
    ``fabric.defaults`` holds those a call may leave out, with the value they take (``obstacles``: ``()``, none).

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
        for name, items in (("leaves", leaves), ("forcing", forcing)):
            if not isinstance(items, list | tuple | nn.ModuleList):
                raise TypeError(f"{name} must be a list; got {type(items).__name__} (wrap a single term: [term])")
        if not leaves:
            raise ValueError("leaves must hold at least one Leaf (e.g. a base inertia leaf)")
        check_instance(damping, "damping", Damping, optional=True)
        check_instance(speed, "speed", SpeedControl, optional=True)
        for name, items, kind in (("leaves", leaves, Leaf), ("forcing", forcing, Forcing)):
            for i, item in enumerate(items):
                if not isinstance(item, kind):
                    raise TypeError(f"{name}[{i}] must be a {kind.__name__}; got {type(item).__name__}")
        self.leaves, self.forcing = nn.ModuleList(leaves), nn.ModuleList(forcing)
        self.damping, self.speed = damping, speed
        names = [leaf.inputs for leaf in leaves] + [term.inputs for term in forcing]
        names.append(() if damping is None else damping.inputs)
        self.inputs = tuple(sorted({k for ks in names for k in ks}))
        self._input_set = frozenset(self.inputs)
        # inputs a call may leave out (e.g. obstacles: none), unless a term that takes it has no default
        maps = [leaf.map for leaf in leaves] + [term.map for term in forcing]
        given = {k: v for m in maps for k, v in m.defaults.items()}
        needed = {k for m in maps for k in m.inputs if k not in m.defaults}
        needed |= set(() if damping is None else damping.inputs) | set(self.scales)
        self.defaults = MappingProxyType({k: v for k, v in given.items() if k not in needed})

    @property
    def scales(self) -> tuple[str, ...]:
        """The inputs that scale a term (forcing gains, leaf weights): each (B,) and >= 0."""
        gains = [t.gain_input for t in self.forcing if t.gain_input is not None]
        return tuple(gains + [leaf.weight_input for leaf in self.leaves if isinstance(leaf, Weighted)])

    def with_defaults(self, inputs: dict) -> dict:
        """``inputs`` with the ``defaults`` of those left out."""
        return inputs if self.defaults.keys() <= inputs.keys() else {**self.defaults, **inputs}

    def forward(self, q: Tensor, qd: Tensor, return_info: bool = False, **inputs):
        """qdd (B, n) at the states q, qd (B, n); with ``return_info`` also a ``FabricInfo``.

        ``inputs``: the per-call inputs ``self.inputs`` by name, each with the batch B first (batch 1 is broadcast).
        """
        q, qd = check_state(q, qd)
        inputs = self.with_defaults(inputs)
        check_inputs(inputs, self._input_set, "Fabric")
        if _THREADS["check"]:
            _warn_threads(q.shape[0])
        ctx = Context(q, qd, broadcast_inputs(inputs, q.shape[0]))
        moving = tree.moving(ctx.inputs)
        # (B, n, n), (B, n, 3) = [f_h, f_e, d_q psi] (+ the momentum u with moving inputs); with return_info He, psi
        # (B,) and the barrier terms (B, m)
        M, F, He, psi, barriers, work = self._pull(ctx, return_info, moving)
        sol = solve(M, F[..., [0, 2, 3]] if moving else F[..., ::2])  # (B, n, 2 or 3): h, M^-1 d_q psi (, v = M^-1 u)
        h, accel, force = sol[..., 0], -sol[..., 0] - sol[..., 1], F[..., 2]
        # the velocity the fabric energizes and damps: qd, or with moving inputs the relative velocity v
        vel = sol[..., 2] if moving else qd
        # vel . [M vel, f_h, f_e, h, M^-1 d_q psi, vel] in one product, (B, 6)
        column = vel.unsqueeze(-1)  # (B, n, 1)
        momentum = F[..., 3:] if moving else M @ column  # M v = u
        dots = (column.mT @ torch.cat([momentum, F[..., :2], sol[..., :2], column], -1)).squeeze(-2)
        qMq, q_fh, q_fe, q_h, q_s, qq = dots.unbind(-1)
        if moving:  # the leaves' power sum_i xd_i . f_e,i (xd_i relative): qd . f_e for static maps
            q_fe = work
        alpha_le = alpha_of(q_fe - q_fh, qMq)  # eq. 41: qd . (M (-h) + f_e) with M h = f_h
        eta, beta = None, torch.zeros_like(alpha_le)
        if self.speed is None:
            alpha_ex = alpha_le
        else:  # Euclidean execution energy (eq. 106): alpha_ex = -qd . (eta (-h) + (1 - eta) accel) / |qd|^2
            eta = self.speed.switch(0.5 * qq)
            alpha_ex = alpha_of(-(q_h + (1 - eta) * q_s), qq)
            beta = torch.relu(alpha_ex - alpha_le)
        if self.damping is not None:
            beta = beta + self.damping(ctx)
        qdd = accel + (alpha_ex - beta).unsqueeze(-1) * vel
        if data_checks() and not bool(torch.isfinite(qdd).all()):
            bad = torch.nonzero(~torch.isfinite(qdd).all(-1)).flatten()[:8].tolist()
            raise ValueError(
                f"qdd is not finite at batch entries {bad}: the state's terms overflow {q.dtype} (|qd| = "
                f"{float(qd[bad[0]].abs().max()):.3g}); use float64 or smaller velocities"
            )
        if not return_info:
            return qdd
        return qdd, FabricInfo(M, h, force, accel, He, psi, alpha_le, alpha_ex, beta, eta, *barriers)

    def geometry(self, q: Tensor, qd: Tensor, **inputs: Tensor) -> Tensor:
        """The unenergized, unforced root geometry's acceleration -h (B, n) (Prop. 6.2)."""
        q, qd = check_state(q, qd)
        inputs = self.with_defaults(inputs)
        check_inputs(inputs, self._input_set, "Fabric.geometry")
        M, F, *_ = self._pull(Context(q, qd, broadcast_inputs(inputs, q.shape[0])), False, False)
        return -solve(M, F[..., 0])

    def _pull(self, ctx: Context, value: bool, moving: bool = False) -> tuple:
        """The root metric M (B, n, n), the root forces F = [f_h, f_e, d_q psi] (B, n, 3) and, if ``value``, He and
        psi (B,) and the barrier leaves' distances, rates and energies 1/2 xd_i (Me xd)_i (B, m) each (else None).
        With ``moving`` inputs F has a fourth column, the momentum u = sum J_i^T Me_i xd_i, and the last result is the
        leaves' power sum_i xd_i . f_e,i (B,) (xd_i the relative rates; else None).

        The transform tree: leaves and forcing terms on one task map (one instance) are summed in its task space,
        then each task space is pulled back once along its structured Jacobian (``torchfabrics.jacobian``), the
        dense ones stacked into one product.
        """
        q = ctx.q
        spaces: dict[int, list] = {}  # id(map) -> [J, metric, f_h, f_e, d_x psi(, Me xd)]
        energies, potentials, work = [], [], None
        barriers = [[q[:, :0]], [q[:, :0]], [q[:, :0]]]  # distances, rates, energies (m = 0 without barrier leaves)
        empty = [None] * (5 if moving else 4)
        for leaf in self.leaves:
            J, Me, fh, fe, He = leaf.terms(ctx)
            space = spaces.setdefault(id(leaf.map), [J, *empty])
            space[1:4] = add_metrics(space[1], Me), _add(space[2], fh), _add(space[3], fe)
            energies.append(He)
            if moving:  # the rates the energization counts: relative, except a barrier's (the robot's own)
                xd = J.apply(ctx.qd) if leaf.barrier else ctx(leaf.map).xd  # memoised: the evaluation terms() used
                space[5] = _add(space[5], _times(Me, xd))
                work = _add(work, (xd * fe).sum(-1))
            if value and leaf.barrier:
                for parts, v in zip(barriers, leaf.report(ctx, Me), strict=True):
                    parts.append(v)
            own = leaf.forcing(ctx, value)
            if own is not None:
                space[4] = _add(space[4], own.gradient)
                potentials.append(own.potential)
        for term in self.forcing:
            J, grad, psi = term.terms(ctx, value)
            space = spaces.setdefault(id(term.map), [J, *empty])
            space[4] = _add(space[4], grad)
            potentials.append(psi)
        specs: list[tuple[Jacobian, Tensor | None, Tensor]] = []
        for J, metric, *forces in spaces.values():
            like = next(f for f in forces if f is not None)
            specs.append((J, metric, torch.stack([torch.zeros_like(like) if f is None else f for f in forces], -1)))
        M, F = assemble(specs, q.shape[-1])
        if not value:
            return M, F, None, None, None, work
        psi = torch.stack(potentials, -1).sum(-1) if potentials else torch.zeros_like(q[:, 0])
        return M, F, torch.stack(energies, -1).sum(-1), psi, [torch.cat(parts, -1) for parts in barriers], work


def _times(Me: Tensor, v: Tensor) -> Tensor:
    """Me v (B, m) for a task metric Me that is a (B, m) diagonal or (B, m, m)."""
    return Me * v if Me.ndim == v.ndim else mv(Me, v)


def _add(a: Tensor | None, b: Tensor) -> Tensor:
    return b if a is None else a + b


_THREADS = {"check": True}  # until the thread warning is given (once per process) or found unneeded
SMALL_BATCH = 16384  # below it, more than one torch thread slows a fabric call down (bench/bench_threads.py)


def _warn_threads(batch: int) -> None:
    """Warn once when torch runs several intra-op threads and the batch is small: a fabric's batched small-matrix
    products and factorizations (MKL bmm, LU) then spend their time synchronizing threads, 5-20x slower."""
    if torch.compiler.is_compiling() or batch >= SMALL_BATCH:
        return
    _THREADS["check"] = False
    threads = torch.get_num_threads()
    if threads > 1:
        warnings.warn(
            f"torch uses {threads} threads: a fabric call on a batch of {batch} runs several times faster with "
            "torch.set_num_threads(1) (5-20x measured on small batches; bench/bench_threads.py). torchfabrics "
            "never changes torch's settings itself; its CLIs, examples and benchmarks set one thread.",
            stacklevel=3,
        )


def broadcast_inputs(inputs: dict, batch: int) -> dict:
    """``inputs`` with every batch-1 tensor (alone or in a dataclass, e.g. ``Spheres``, or a tuple of them) expanded
    to ``batch`` rows."""
    return tree.broadcast(inputs, batch)
