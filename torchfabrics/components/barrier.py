"""The barrier behaviour shared by limit and obstacle avoidance (Sec. 10.3.3-10.3.4).

On a group of 1-D distance spaces x > 0 (one coordinate per limit / per point-obstacle pair):
geometry h2 = gain xd^2 psi'(x) (eq. 132, 140) with the barrier psi of eq. 133, and priority from the
switched energy Le = 1/2 s(xd) g(x) xd^2 (eq. 134-135), active only while approaching (xd < 0).

The metric g. The paper's g = lam / x (eq. 134, ``metric="paper"``) is boundary limiting (Def. 4.14), but
the boundary lies at a *finite* metric distance, int_0 sqrt(lam / x) dx < inf, so an energized approach
reaches it in finite time. The default ``metric="complete"`` is g = lam (1 / x + edge / x^2): the paper's
for x >> edge, and int_0 sqrt(g) dx = inf. Why that keeps the state interior: while the fabric's total
energy He + psi does not rise (Prop. 8.1: damping >= 0) and psi is bounded below on the interior (a finite
potential, Def. 4.3: psi >= psi_min), every leaf energy is >= 0, so 1/2 g(x) xd^2 <= He <= E :=
He(0) + psi(0) - psi_min while approaching. Then |xd| <= x sqrt(2 E / (lam edge)) and
x(t) >= x(0) exp(-t sqrt(2 E / (lam edge))) > 0 for every finite t (with the paper's g, |xd| <=
sqrt(2 E x / lam) lets x reach 0 by t = sqrt(2 lam x(0) / E)). Receding phases (s = 0) only raise x.

What is near, not what exists (``activation``, metres). A barrier on a ``DistanceMap`` (x = d / length, d the surface
distance in metres) may take an activation distance a: its energy, geometry force and rest potential are multiplied
by a switch w(d) that is 1 for d <= a / 2, 0 for d >= a and a quintic blend between (C^2). Le_k = 1/2 w s g xd^2 is a
(switched) energy like eq. 135's; near contact (d <= a / 2) it is the complete barrier unchanged, so the argument
above holds as it stands: the boundary still lies at infinite metric distance. Beyond a every row is exactly zero, so
the map evaluates only the rows within a (``ObstacleDistance``, ``SelfCollisionDistance``): the result equals the
dense evaluation to rounding, and far obstacles neither cost nor push.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from ..checks import check_positive
from ..energy import DiagonalRiemannian
from ..fabric import ForcingTerms, Leaf, LeafTerms
from ..geometry import PotentialGeometry
from ..maps import Context, TaskMap
from ..ops import approach_switch
from ..potential import Potential


class BarrierPotential(Potential):
    """psi(x) = a1 / x^2 + a2 log(exp(-a3 (x - a4)) + 1) per coordinate (eq. 133; paper: 0.4, 0.2, 20, 5)."""

    elementwise = True

    def __init__(self, a1: float = 0.4, a2: float = 0.2, a3: float = 20.0, a4: float = 5.0):
        super().__init__()
        self.a1, self.a2 = check_positive(a1, "a1"), check_positive(a2, "a2", allow_zero=True)
        self.a3, self.a4 = check_positive(a3, "a3"), check_positive(a4, "a4", allow_zero=True)

    def forward(self, x: Tensor) -> Tensor:
        return self.a1 / (x * x) + self.a2 * F.softplus(-self.a3 * (x - self.a4))

    def gradient(self, x: Tensor) -> Tensor:
        return -2 * self.a1 / (x * x * x) - self.a2 * self.a3 * torch.sigmoid(-self.a3 * (x - self.a4))


class RestPotential(Potential):
    """psi(x) = energy (1 - sqrt(x / range))^3 for 0 < x < range, 0 beyond, per coordinate: the rest potential a
    barrier leaf forces with by default (``BarrierLeaf(rest=...)``).

    Why: the barrier's geometry and energy act on motion only (eq. 132-135), so a pull held into a boundary has no
    resting point inside: the state creeps toward it for ever (a margin of 1e-14 after 200 steps of a pull into a
    corner) and every step there is stiff. This term gives the pull's potential a minimum inside: a pull of force F
    (in x's units) rests where |psi'| = 3 energy (1 - u)^2 / (2 u range) = F, u = sqrt(x / range), a margin > 0 for
    every finite F (about 2.25 energy^2 / (range F^2) once F >> energy / range). Its shape: the force grows without
    bound at the boundary (as 1 / sqrt(x)) but the potential does not (psi <= ``energy``), so a start next to a
    boundary (1e-9 away) is pushed off with at most ``energy`` of work, where an unbounded a1 / x^2 would release
    a1 / x^2 (a row launched at km/s that the safe step cannot follow: frozen); it is exactly zero, with its first
    two derivatives, at and beyond ``range``, so a fabric's minima farther than ``range`` from every boundary are the
    forcing potential's own. Bounded below (by 0) and with a gradient bounded wherever x >= any x0 > 0, it keeps
    the theorems' conditions on the interior (a finite potential, Def. 4.3, on every set away from the boundary,
    which the barriers keep the state in).
    """

    elementwise = True

    def __init__(self, energy: float = 10.0, range: float = 0.1):
        super().__init__()
        self.energy, self.range = check_positive(energy, "energy"), check_positive(range, "range")

    def _u(self, x: Tensor) -> Tensor:
        return torch.sqrt((x / self.range).clamp(0.0, 1.0))

    def forward(self, x: Tensor) -> Tensor:
        return self.energy * (1 - self._u(x)) ** 3

    def gradient(self, x: Tensor) -> Tensor:
        u = self._u(x)
        return -1.5 * self.energy / self.range * (1 - u) ** 2 / torch.where(u > 0, u, torch.ones_like(u))


BARRIER_METRICS = ("complete", "paper")


class BarrierEnergy(DiagonalRiemannian):
    """Le_k = 1/2 s(xd_k) g(x_k) xd_k^2 with s = [xd_k < 0] (eq. 134-135), analytic terms.

    ``metric="complete"`` (default): g = lam (1 / x + edge / x^2), the boundary at infinite metric distance (never
    reached in continuous time, see the module docstring); ``metric="paper"``: g = lam / x (eq. 134; reachable in
    finite time, for reproducing the paper's figures). ``edge`` (> 0, x's units) is where the two differ.
    """

    learnable = ("lam",)  # barrier metric scale (eq. 134); see torchfabrics.parameters

    def __init__(self, lam: float = 0.25, metric: str = "complete", edge: float = 0.1):
        lam = check_positive(lam, "lam")
        if metric not in BARRIER_METRICS:
            raise ValueError(f"metric must be one of {list(BARRIER_METRICS)}; got {metric!r}")
        super().__init__(self._metric, approach_switch)
        self.lam, self.metric_form = lam, metric  # self.lam: it may become learnable
        self.edge = check_positive(edge, "edge") if metric == "complete" else 0.0

    def _metric(self, x: Tensor) -> Tensor:
        return self.lam * (1 + self.edge / x) / x

    def forward(self, x: Tensor, xd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        s = approach_switch(x, xd)
        inv = 1 / x
        g = s * self.lam * (1 + self.edge * inv) * inv
        dg = -s * self.lam * (1 + 2 * self.edge * inv) * inv * inv  # d g / dx
        return g, 0.5 * dg * xd * xd, (0.5 * g * xd * xd).sum(-1)


def activation_switch(d: Tensor, activation: float) -> tuple[Tensor, Tensor]:
    """w(d) and dw/dd (...) for distances d (m): 1 for d <= a / 2, 0 for d >= a, 1 - (10 t^3 - 15 t^4 + 6 t^5) with
    t = (d - a / 2) / (a / 2) between (C^2)."""
    half = 0.5 * activation
    t = ((d - half) / half).clamp(0.0, 1.0)
    t2 = t * t
    w = 1 - t2 * t * (10 - 15 * t + 6 * t2)
    dw = -30 * t2 * (1 - t) * (1 - t) / half
    return w, dw


class DistanceMap(TaskMap):
    """A task map to scaled surface distances x = d / length (d in metres, > 0 while apart): what barrier leaves with
    an activation distance act on. ``activation`` (m; None: no activation, every row, as the paper's barriers).

    Subclasses implement ``rows(ctx) -> DistanceRows`` (once per context: ``ctx.shared``); ``linearize`` returns its
    rows: with an activation distance, only those that may lie within it, so their number varies per call. The
    fixed-layout ``report`` (distances, rates and row energies of every slot) is what the safe step compares between
    states."""

    activation: float | None = None

    def rows(self, ctx: Context) -> DistanceRows:
        raise NotImplementedError

    def linearize(self, ctx: Context):
        return self.rows(ctx).linearization

    def lengths(self, ctx: Context) -> Tensor:
        """(B, m) metres per unit x of ``linearize``'s rows."""
        return self.rows(ctx).lengths

    def weights(self, ctx: Context) -> Tensor | None:
        """(B, m) priority factors of the rows (e.g. heavier for moving obstacles), or None (all 1)."""
        return self.rows(ctx).weights

    def report(self, ctx: Context, energies: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """The barrier distances, rates and energies in this map's fixed layout, (B, R) each, from the rows'
        energies (B, m)."""
        return self.rows(ctx).report(energies)


class DistanceRows:
    """A ``DistanceMap``'s evaluation: its ``linearization`` (the rows it evaluates), their ``lengths`` (B, m) (m per
    unit x), optional ``weights`` (B, m) (priority factors the barrier multiplies its terms by; None: 1) and
    ``report(energies)``: the fixed layout. The default layout is the rows themselves."""

    def __init__(self, linearization, lengths: Tensor, report=None, weights: Tensor | None = None):
        self.linearization, self.lengths, self.weights = linearization, lengths, weights
        self._report = report

    def report(self, energies: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if self._report is not None:
            return self._report(energies)
        return self.linearization.x, self.linearization.xd, energies


class BarrierLeaf(Leaf):
    """A leaf group of barriers on the distances ``map`` (B, m) produces; all must stay > 0.

    ``rest``: a potential on the same distances that the leaf adds to the fabric's forcing, so that a pull into the
    boundary comes to rest at a positive margin (default ``RestPotential()``: energy 10, range 0.1, exactly zero
    beyond it; ``None``: none, the paper's barrier, eq. 132-135, which a held pull creeps into for ever). On a
    ``DistanceMap`` with an ``activation`` distance the leaf, its rest potential included, is switched off beyond it
    (module docstring)."""

    barrier = True

    def __init__(
        self,
        map: TaskMap,
        lam: float = 0.25,
        gain: float = 0.25,
        a1: float = 0.4,
        a2: float = 0.2,
        a3: float = 20.0,
        a4: float = 5.0,
        metric: str = "complete",
        edge: float = 0.1,
        rest: Potential | None | str = "default",
    ):
        potential = BarrierPotential(a1, a2, a3, a4)
        energy = BarrierEnergy(lam, metric, edge)
        super().__init__(map, energy, PotentialGeometry(potential, check_positive(gain, "gain")))
        if isinstance(rest, str) and rest == "default":
            rest = RestPotential()
        if rest is not None and not (isinstance(rest, Potential) and rest.elementwise):
            raise TypeError(f"rest must be None or an elementwise Potential (e.g. RestPotential()); got {rest!r}")
        self.rest = rest

    @property
    def activation(self) -> float | None:
        """The map's activation distance (m), or None."""
        return getattr(self.map, "activation", None)

    def switch(self, ctx: Context) -> tuple[Tensor, Tensor] | None:
        """The rows' factor w (B, m) and dw/dx: the activation switch times the map's row weights, or None (1); once
        per context (the leaf's terms and its rest potential share it)."""
        if not isinstance(self.map, DistanceMap):
            return None
        return ctx.shared(self, lambda: self._switch(ctx), "switch")

    def _switch(self, ctx: Context) -> tuple[Tensor, Tensor] | None:
        x = ctx(self.map).x
        weights = self.map.weights(ctx)
        if self.activation is None:
            return None if weights is None else (weights, torch.zeros_like(weights))
        lengths = self.map.lengths(ctx)
        w, dw = activation_switch(x * lengths, self.activation)
        dw = dw * lengths
        return (w, dw) if weights is None else (w * weights, dw * weights)

    def terms(self, ctx: Context) -> LeafTerms:
        x, xd, Jdqd, J = ctx(self.map)
        switch = self.switch(ctx)
        if switch is None:
            return super().terms(ctx)
        w, dw = switch
        g, fe, _ = self.energy.terms(x, xd)  # s g, 1/2 s g' xd^2
        # Le = 1/2 w s g xd^2: metric w s g, force 1/2 (w s g)' xd^2, energy w Le
        Me = w * g
        fe = w * fe + 0.5 * dw * g * xd * xd
        He = (0.5 * Me * xd * xd).sum(-1)
        h2 = self.geometry(x, xd)
        Mk = Me * Jdqd
        return LeafTerms(J, Me, Me * h2 + Mk, fe + Mk, He)

    def forcing(self, ctx: Context, value: bool = False) -> ForcingTerms | None:
        """The rest potential's J, d_x psi (B, m) and, if ``value``, psi (B,), switched as the leaf is; None without
        one."""
        if self.rest is None:
            return None
        x, _, _, J = ctx(self.map)
        grad, psi = self.rest.gradient(x), self.rest(x) if value else None
        switch = self.switch(ctx)
        if switch is not None:
            w, dw = switch
            grad = w * grad + dw * (self.rest(x) if psi is None else psi)
            psi = None if psi is None else w * psi
        return ForcingTerms(J, grad, None if psi is None else psi.sum(-1))

    def report(self, ctx: Context, metric: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if not isinstance(self.map, DistanceMap):
            return super().report(ctx, metric)
        lin = ctx(self.map)
        return self.map.report(ctx, 0.5 * lin.xd * metric * lin.xd)
