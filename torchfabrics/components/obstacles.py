"""Obstacle avoidance: the distances of P body points (with radii) to the input obstacles, of any shapes, as one
barrier group.

Obstacles are per-call data (input ``"obstacles"``): one obstacle set of ``torchfabrics.components.shapes``
(``Spheres``, ``Capsules``, ``Boxes``, ``Planes``, ``Points``) or a tuple of sets of different kinds, each padded to K
slots with a mask, so every batch entry may hold a different number of obstacles; sets may move (velocities,
accelerations: a dynamic fabric, see ``torchfabrics.fabric``).
"""

from __future__ import annotations

from types import MappingProxyType

import torch
from torch import Tensor

from ..checks import check_array, check_instance, check_int, check_positive, data_checks
from ..jacobian import Linearization, PointRows, chain
from ..maps import Context, Identity, TaskMap, linearize
from .barrier import BarrierLeaf, DistanceMap, DistanceRows
from .shapes import Obstacles, _dot, _major, as_obstacle_sets

EMPTY = 1.0  # the reported distance of an empty slot (any constant keeps the safe step's fraction)
SCREEN = 8  # sets of more slots are screened (fewer: every slot is evaluated, the switch zeroes the far rows)
ONE_BALL = 64  # sets of more slots are screened by one ball around all the points first


class ObstacleDistance(DistanceMap):
    """x_pk = (dist(y_p, core_k) - size_k - r_p) / l_pk for the P points y = points(q) (B, P d) with radii r (P,)
    (default 0) and every slot k of the input ``obstacles`` (one set or a tuple of sets, ``shapes``): the surface
    distance in units of l_pk = size_k + r_p (eq. 139's scaling for spheres: x = |y - c| / (r + r_p) - 1), or of
    ``length`` (m) where that sum is 0 (a bare point against a plane or a box). Rows (B, P K) in (p, k) order, the
    sets' slots one after another.

    Analytic J and Jdot qd through the points map, in relative coordinates for moving sets: xd = n . (yd - v_k) / l,
    Jdot qd = (n . (Jdot qd)_p + w^T H w - n . a_k) / l with w = yd - v_k (the pulled-back force gains -M x~dd).
    Empty (masked) slots give x = 1 (with ``activation``: beyond it), J = 0, so they contribute nothing; so do the
    ``fixed`` points (that no joint moves, e.g. a robot's base) against static sets: they cannot leave them (a robot
    mounted on a table just works). Raises if a point is inside an obstacle (x <= 0), naming which and how deep.

    ``activation`` (m): only what is near. Per set of more than ``SCREEN`` slots (fewer are all evaluated: the switch
    zeroes the far rows), each slot's distance is first bounded below from the points' ``groups`` (P,) (points that
    move together, e.g. a link's spheres: default the points map's frames if it has them, else every point alone):
    a ball around each group's points, and signed distances are 1-Lipschitz (more than ``ONE_BALL`` slots, e.g. a
    point cloud: one ball around all the points first, then the groups' balls for the candidates it leaves). The
    slots within the activation distance of some group are taken (per state: as many as the most crowded row needs;
    when compiling, every slot unless a ``capacity`` per set is given, and a row with more than it reports NaN so the
    compiled edge check runs it eagerly), and only their rows are evaluated: the rest are exactly zero in the switched
    barrier
    (``BarrierLeaf``), so the result equals the dense evaluation to rounding. The safe step's report is then per
    slot (B, K): the smallest surface distance (m) of the points to the obstacle, capped at the activation distance
    (what every slot beyond it reports, taken or not: the same layout and values however the slots were selected,
    and never more than the true distance), the most negative rate and the summed row energies.

    Moving obstacles weigh more: a slot moving at |v| (m/s) multiplies its barrier's metric, forces and rest potential
    by 1 + ``moving_weight`` |v| / (|v| + ``moving_speed``) (about 1 + moving_weight beyond a few cm/s): the barrier
    must move a robot at rest out of the way before the obstacle is on it, not only stop the robot's own approach
    (a metric scaled by a constant is still boundary limiting, so the guarantee's argument is unchanged).

    A node of the transform tree: the rows act on single points (``PointRows``), so a fabric pulls the spec to the
    points (3 x 3 blocks per point) and then once through the points' Jacobian.
    """

    inputs = ("obstacles",)

    def __init__(
        self,
        points: TaskMap | None = None,
        dim: int = 2,
        radii=None,
        activation: float | None = None,
        groups=None,
        fixed=None,
        length: float = 1.0,
        capacity: int | None = None,
        moving_weight: float = 25.0,
        moving_speed: float = 0.05,
    ):
        super().__init__()
        check_instance(points, "points", TaskMap, optional=True)
        self.moving_weight = check_positive(moving_weight, "moving_weight", allow_zero=True)
        self.moving_speed = check_positive(moving_speed, "moving_speed")
        self.points, self.dim = Identity() if points is None else points, check_int(dim, "dim", 1)
        if radii is not None:
            radii = check_array(radii, "radii", None).flatten()
            if not bool((radii >= 0).all()):
                raise ValueError("radii of the points must be >= 0")
        self.register_buffer("radii", radii)
        self.activation = None if activation is None else check_positive(activation, "activation")
        self.length = check_positive(length, "length")
        self.capacity = None if capacity is None else check_int(capacity, "capacity", 1)
        frames = getattr(self.points, "frames", None)
        groups = frames if groups is None else groups
        fixed = (frames == 0) if fixed is None and frames is not None else fixed
        groups = None if groups is None else _index(groups, "groups")
        self.register_buffer("groups", groups)
        members = None if groups is None else torch.nn.functional.one_hot(groups).to(torch.float64)  # (P, G)
        self.register_buffer("members", members)
        self.register_buffer("fixed", None if fixed is None else _flags(fixed, "fixed"))
        self.inputs = tuple(dict.fromkeys(("obstacles", *self.points.inputs)))
        self.defaults = MappingProxyType({**self.points.defaults, "obstacles": ()})  # a call without obstacles: none

    def forward(self, q: Tensor, obstacles=(), **inputs) -> Tensor:
        """x (B, m) at q (B, n) for the ``obstacles`` (one set or a tuple of sets; none: no row)."""
        return linearize(self, q, torch.zeros_like(q), obstacles=obstacles, **inputs).x

    def rows(self, ctx: Context) -> DistanceRows:
        return ctx.shared(self, lambda: self._rows(ctx), "rows")

    def _rows(self, ctx: Context) -> DistanceRows:
        sets = as_obstacle_sets(ctx.inputs["obstacles"])
        y, yd, Jydqd, Jy = ctx(self.points)  # (B, P*d) each and the points' Jacobian
        B, d = y.shape[0], self.dim
        if y.shape[-1] % d:
            raise ValueError(f"points must map to (B, P*{d}); got {tuple(y.shape)}")
        P = y.shape[-1] // d
        if self.radii is not None and self.radii.numel() != P:
            raise ValueError(f"radii must hold one radius per point ({P}); got {self.radii.numel()}")
        for name, t in (("groups", self.groups), ("fixed", self.fixed)):
            if t is not None and t.numel() != P:
                raise ValueError(f"{name} must hold one entry per point ({P}); got {t.numel()}")
        comp = lambda v: v.view(B, P, d).permute(2, 0, 1).unsqueeze(1)  # noqa: E731  (B, P d) -> (d, 1, B, P)
        Y, V, A = comp(y), comp(yd), comp(Jydqd)
        r = torch.zeros(P, dtype=y.dtype, device=y.device) if self.radii is None else self.radii.to(y)
        parts = []
        for i, s in enumerate(sets):
            where = "obstacles" if len(sets) == 1 else f"obstacles[{i}]"
            if s.dim != d or s.batch != B:
                field = s.positions[0] if s.positions else "normals"
                shape = tuple(s._first.shape)
                raise ValueError(f"{where}.{field} must have shape ({B}, K, {d}); got {shape}")
            if s._first.dtype != y.dtype or s._first.device != y.device:
                raise TypeError(f"{where} must have dtype {y.dtype} on {y.device} (like q)")
            parts.append(self._set(s, Y, V, A, r, where))
        cat = lambda k: torch.cat([p[k] for p in parts]) if parts else Y.new_zeros((0, B, P))  # noqa: E731
        x, xd, curv, lengths = cat(0), cat(1), cat(2), cat(3)  # (K, B, P) each
        u = torch.cat([p[4] for p in parts], 1) if parts else Y.new_zeros((d, 0, B, P))  # (d, K, B, P)
        flat = lambda v: v.permute(1, 2, 0).reshape(B, P * v.shape[0])  # noqa: E731  (K, B, P) -> (B, P*K)
        lin = Linearization(flat(x), flat(xd), flat(curv), chain(PointRows(u), Jy))
        weights = None
        if any(p[5] is not None for p in parts):  # moving sets weigh more
            weights = flat(torch.cat([torch.ones_like(p[0]) if p[5] is None else p[5].expand_as(p[0]) for p in parts]))
        near = self.activation
        report = None if near is None else (lambda energies: _report(parts, energies, B, P, near))
        return DistanceRows(lin, flat(lengths), report, weights)

    def _set(self, s: Obstacles, Y: Tensor, V: Tensor, A: Tensor, r: Tensor, where: str):
        """One set's rows (K', B, P) (its slots, or those taken), their directions (d, K', B, P) and its report."""
        static = not s.moving
        exclude = self.fixed if static and self.fixed is not None else None  # (P,) bool
        taken, index, near, bound, overflow = s, None, s.active, None, None
        compiling = torch.compiler.is_compiling()
        screen = s.count > (SCREEN if not compiling or self.capacity is not None else s.count)
        if self.activation is not None and screen:  # else every slot: the switch zeroes the far rows
            bound = self._bound(s, Y, r, exclude)  # (B, K)
            near = bound < self.activation
            K, count = s.count, near.sum(-1)
            if compiling:  # a fixed capacity (screening only with one)
                C = min(self.capacity, K)
                overflow = count > C  # (B,): reported as NaN, so the compiled edge check runs the row eagerly
            else:
                C = int(count.max()) if near.numel() else 0
            if C < K:
                index = torch.topk(-bound, C, dim=-1).indices  # (B, C): the nearest slots of each row
                taken = s.take(index)
                near = near.gather(1, index)
        valid = near.T.unsqueeze(-1)  # (K', B, 1)
        if exclude is not None:
            valid = valid & ~exclude
        w = V if taken.velocities is None else V - _major(taken.velocities)  # (d, K', B, P) relative velocity
        dist, n, quad = taken.core(Y, w)  # (K', B, P), (d, K', B, P), (K', B, P)
        size = taken.sizes.T.unsqueeze(-1)  # (K', B, 1)
        ell = size + r
        ell = torch.where(ell > 0, ell, self.length)
        gap = dist - size - r  # (K', B, P) m
        far = EMPTY if self.activation is None else 2 * self.activation / ell
        x = torch.where(valid, gap / ell, far)
        if data_checks() and not bool((x > 0).all()):
            _inside(x, gap, where, index)
        inv = valid / ell  # 1 / l, 0 where the pair contributes nothing
        rate = _dot(n, w) * inv
        curv = _dot(n, A) + quad
        if taken.accelerations is not None:
            curv = curv - _dot(n, _major(taken.accelerations))
        curv = torch.where(valid, curv, 0.0) * inv
        report = None
        if self.activation is not None:
            report = (gap, rate, valid, index, s.active, overflow)
        weight = None
        if taken.velocities is not None and self.moving_weight > 0:  # 1 + moving_weight |v| / (|v| + v0), (K', B, 1)
            speed = torch.sqrt((taken.velocities * taken.velocities).sum(-1))
            weight = (1 + self.moving_weight * speed / (speed + self.moving_speed)).T.unsqueeze(-1)
        return x, rate, curv, ell.expand_as(x), n * inv, weight, report

    def _bound(self, s: Obstacles, Y: Tensor, r: Tensor, exclude: Tensor | None) -> Tensor:
        """A lower bound (B, K) on each slot's smallest surface distance to the points (not ``exclude``d): a ball
        around each group of points; +inf for empty slots. Many slots (a point cloud) are first bounded by one ball
        around all the points, and only those it leaves within the activation distance by the groups' balls."""
        d, _, B, P = Y.shape
        keep = torch.ones(P, dtype=torch.bool, device=Y.device) if exclude is None else ~exclude
        if s.count > ONE_BALL and not torch.compiler.is_compiling() and bool(keep.any()):
            center = Y[..., keep].mean(-1, keepdim=True)  # (d, 1, B, 1)
            spread = Y[..., keep] - center
            reach = (torch.sqrt(_dot(spread, spread))[0] + r[keep]).amax(-1, keepdim=True)  # (B, 1)
            first = (s.distance(center[:, 0].permute(1, 2, 0)) - s.sizes[:, None] - reach.unsqueeze(-1))[:, 0]
            first = torch.where(s.active, first, torch.inf)  # (B, K)
            count = int((first < self.activation).sum(-1).max()) if first.numel() else 0
            if count < s.count:  # bound the candidates tighter, the rest by the one ball
                index = torch.topk(-first, count, dim=-1).indices  # (B, C)
                return first.scatter(1, index, self._groups_bound(s.take(index), Y, r, keep))
        return self._groups_bound(s, Y, r, keep)

    def _groups_bound(self, s: Obstacles, Y: Tensor, r: Tensor, keep: Tensor) -> Tensor:
        """``_bound`` by the groups' balls, (B, K)."""
        d, _, B, P = Y.shape
        if self.groups is None:  # every point alone: the exact smallest distance
            centers, reach, live = Y, r, keep
        else:
            G = self.members.shape[1]
            member = self.members.to(Y.dtype) * keep[:, None]  # (P, G)
            count = member.sum(0)  # (G,)
            centers = (Y @ member) / count.clamp_min(1)  # (d, 1, B, G): the mean of each group's points
            spread = Y - centers[..., self.groups]  # (d, 1, B, P)
            extent = torch.sqrt(_dot(spread, spread))[0] + r  # (B, P)
            extent = torch.where(keep, extent, -torch.inf)
            reach = torch.full((B, G), -torch.inf, dtype=Y.dtype, device=Y.device)
            reach = reach.scatter_reduce(1, self.groups.expand(B, P), extent, "amax")  # (B, G)
            live = count > 0
        dist = s.distance(centers[:, 0].permute(1, 2, 0))  # (B, G, K): the slots contiguous
        b = dist - s.sizes[:, None] - reach.unsqueeze(-1)  # (B, G, K)
        b = torch.where(live[..., None], b, torch.inf).amin(1)  # (B, K)
        return torch.where(s.active, b, torch.inf)


def _report(parts: list, energies: Tensor, B: int, P: int, activation: float) -> tuple[Tensor, Tensor, Tensor]:
    """Per slot of every set (B, K): the smallest surface distance (m), at most the ``activation`` distance (what
    every slot beyond it, evaluated or not, reports), the most negative rate and the summed row energies
    (``ObstacleDistance`` with an activation distance)."""
    per_row = energies.view(B, P, -1).sum(1)  # (B, K' of all sets): each evaluated slot's energy
    xs, rates, es, start = [], [], [], 0
    for *_, (gap, rate, valid, index, active, overflow) in parts:
        k = gap.shape[0]
        e = per_row[:, start : start + k]
        start += k
        nearest = torch.where(valid, gap, torch.inf).amin(-1).T  # (B, K') m; inf where no pair counts
        fastest = torch.where(valid, rate, 0.0).amin(-1).T  # (B, K')
        nearest = nearest.clamp_max(activation)  # beyond the activation distance every slot reports it
        if index is None:  # every slot evaluated (or taken)
            slots, slot_rates, slot_energies = torch.where(torch.isfinite(nearest), nearest, activation), fastest, e
        else:
            full = torch.full_like(active, activation, dtype=e.dtype)  # the slots not taken: beyond it
            slots = full.scatter(1, index, nearest)
            slot_rates = torch.zeros_like(full).scatter(1, index, fastest)
            slot_energies = torch.zeros_like(full).scatter_add(1, index, e)
        slots = torch.where(active, slots, EMPTY)
        if overflow is not None:
            slots = torch.where(overflow[:, None], torch.nan, slots)
        xs.append(slots)
        rates.append(slot_rates)
        es.append(slot_energies)
    if not xs:
        return energies.new_zeros(B, 0), energies.new_zeros(B, 0), energies.new_zeros(B, 0)
    return torch.cat(xs, -1), torch.cat(rates, -1), torch.cat(es, -1)


def _inside(x: Tensor, gap: Tensor, where: str, index: Tensor | None) -> None:
    """Raise: a point is inside an obstacle (x (K, B, P) <= 0), naming the rows, the deepest slot and its depth."""
    K, B, P = x.shape
    rows = torch.nonzero((x <= 0).any(0).any(-1)).flatten()[:8].tolist()
    depth = torch.where(x <= 0, gap, torch.inf)
    flat = int(depth.argmin())
    k, b, p = flat // (B * P), (flat // P) % B, flat % P
    slot = k if index is None else int(index[b, k])
    raise ValueError(
        f"a point is inside an obstacle at batch entries {rows}: point {p} of batch entry {b} is "
        f"{-float(depth.min()):.4g} m inside slot {slot} of {where}"
    )


def _index(value, name: str) -> Tensor:
    t = torch.as_tensor(value)
    if t.dtype in (torch.bool,) or t.is_floating_point() or t.ndim != 1 or (t.numel() and int(t.min()) < 0):
        raise ValueError(f"{name} must be a 1-D array of non-negative integer group ids; got {value!r}")
    return t.to(torch.long)


def _flags(value, name: str) -> Tensor:
    t = torch.as_tensor(value)
    if t.dtype != torch.bool or t.ndim != 1:
        raise ValueError(f"{name} must be a 1-D bool array (one flag per point); got {value!r}")
    return t


class ObstacleAvoidance(BarrierLeaf):
    """Obstacle avoidance for P points (``points`` map, default: q itself; ``radii`` (P,)) against the input
    obstacles of any shapes (``ObstacleDistance``, with its ``activation``, ``groups``, ``fixed``, ``length`` and
    ``capacity``). Barrier parameters as ``BarrierLeaf`` (paper Sec. 10.3.4: the same as the limits)."""

    def __init__(
        self,
        points: TaskMap | None = None,
        dim: int = 2,
        radii=None,
        activation: float | None = None,
        groups=None,
        fixed=None,
        length: float = 1.0,
        capacity: int | None = None,
        moving_weight: float = 25.0,
        moving_speed: float = 0.05,
        **barrier,
    ):
        options = (length, capacity, moving_weight, moving_speed)
        distance = ObstacleDistance(points, dim, radii, activation, groups, fixed, *options)
        super().__init__(distance, **barrier)


SphereDistance, SphereObstacles = ObstacleDistance, ObstacleAvoidance  # their names before obstacles had shapes
