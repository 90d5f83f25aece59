"""Integrators and differentiable rollouts of second-order systems qdd = accel(q, qd, **inputs).

A ``Fabric`` is integrated with a *safe step* (``safe_step``): every step keeps every barrier distance of every
row strictly positive and the fabric's total energy He + psi from rising beyond a stated tolerance, for any dt
and any finite forcing; other callables get the plain integrator step, with its result checked.

The safe step. Per row, propose (q', qd') with the chosen integrator and step h, evaluate the fabric there (the
next step's first evaluation) and accept iff everything is finite and

    x_i(q') >= fraction * x_i(q)          for every barrier distance x_i (fraction to the boundary, in (0, 1))
    E(q', qd') <= E(q, qd) + tol           E = He + psi, tol = (energy_rate h + 1e3 eps) (1 + |E(q, qd)|)

less, in E(q', qd'), the energy of barriers that were not approaching at (q, qd) and are at (q', qd'): their metric
switched on within the step (eq. 135) and weighs a velocity that the unswitched, finite acceleration made. Of a
barrier at rest at (q, qd) (rate exactly 0: a row released from rest or from a stall) all of it is left out: without
that a row at rest against a wall, or launched from next to one, could never move. Of a barrier that was receding
(rate > 0) and turned within the step, at most ``Safety.exemption`` tol (default 1) is: so He + psi rises by at most
(1 + exemption) tol per substep besides the energy of barriers released from rest. Measured (``bench/bench_corner``:
a pull held into a corner, 4 rows x 200 steps of dt 0.05): with a rest potential (psi = 0.002 / x^2, ``presets.rest``)
leaving all of a turned barrier's energy out let the row chatter between receding and approaching, gaining energy at
each turn: 206 stalled row-steps of 800 and one-step rises of He + psi up to 0.043 (1 + |E|) with semi-implicit Euler,
7 and 0.0033 with the bound (euler 380 and 0.049, 334 and 0.0015; rk4 108 and 0.066, 4 and 0.00087). Without a
rest potential the rows stall against the wall and what rises is the energy of barriers released from rest: up to
1.5 (semi-implicit) and 15 (euler) x (1 + |E|) in one step, the same with either rule.

else halve that row's h and retry; after two accepted proposals in a row h doubles again (up to what is left of dt).
Why x stays positive: x(q) > 0 at the start (checked), and every accepted state has x >= fraction x(previous)
> 0, so by induction every state a step returns is interior. Why it ends: x is continuous and the proposal
tends to (q, qd) as h -> 0 (x(q') = x(q) + O(h) >= fraction x(q) once h <~ (1 - fraction) x / |xd|, and
E(q', qd') - E(q, qd) = -h beta qd^T M qd + O(h^2) <= tol once h is small), so about
log2(h |xd| / ((1 - fraction) x)) halvings suffice. Finitely many, but a stiff row could need a step too small
to be worth taking: a row whose h falls below dt / 2**max_halvings, or that has made ``max_proposals``
proposals in one step, is *stalled*: it is held at its last accepted position with qd = 0. That keeps it
interior and cannot raise the energy (He(q, 0) = 0 <= He(q, qd), psi unchanged); the caller learns it per row
from the ``StepReport`` (``return_report=True``; the envs put it in ``info``). No row ever raises.
Only rows that need it substep: each retry gathers the rows still running (masks and index_select, no Python
loop over rows), so the cost grows with the rows near a boundary, not with B.

Moving obstacles and goals (inputs with velocities: a dynamic fabric, ``torchfabrics.fabric``). The inputs are those
at the step's start; each proposal is evaluated with them moved to its own time (``tree.advance``: each obstacle
predicted from its velocity and acceleration), and accepted iff it is finite and every barrier distance to the
*moved* obstacles keeps its fraction. For a fabric with speed control a proposal is first *speed limited*: where
|qd'| would rise above the larger of |qd| and ``Safety.speed_cap`` times the target speed, its displacement and
velocity are scaled back by one factor (in continuous time speed control keeps d|qd|^2/dt <= 0 above the target,
``torchfabrics.fabric``), so a stiff barrier's reaction to an obstacle coming at a robot at rest is neither taken in
one explosive step nor split into ever smaller ones at the cap (rejecting such proposals instead, a Panda dodging a
ball at 0.5 m/s needed up to 1,413 proposals in one 0.05 s step, and stalled into it at the 256 allowed). The limit
only removes speed and the positions are tested after it, so the induction below is unchanged. The energy test is
left out: a moving obstacle or goal does work on the fabric, so He + psi may rise. What holds: every state a step
returns is outside every obstacle where it is at that time, by the same induction, as long as the robot can get away.
What does not: an obstacle faster than the robot can retreat, or one that pins it against a limit or another obstacle,
can reach it; the row's proposals then fail until it stalls, and if at the step's end (obstacles moved by dt) a barrier
distance is <= 0 the row is *overrun*: held at rest where it was, reported per row (``StepReport.overrun``; the envs end
the episode with its own reason), never raised; later steps hold it while the obstacle is on it. Only states at step
ends are tested: an obstacle small and fast enough to cross a robot point within one step is not seen. ``rollout`` moves
the inputs by dt after every step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor
from torch.utils.checkpoint import checkpoint

from . import tree
from .checks import check_int, check_positive, check_state, unchecked
from .fabric import Fabric

Accel = Callable[..., Tensor]  # accel(q (B, n), qd (B, n), **inputs) -> qdd (B, n)


def _euler(accel: Accel, q: Tensor, qd: Tensor, dt, inputs: dict, qdd: Tensor) -> tuple[Tensor, Tensor]:
    return q + dt * qd, qd + dt * qdd


def _semi_implicit(accel: Accel, q: Tensor, qd: Tensor, dt, inputs: dict, qdd: Tensor) -> tuple[Tensor, Tensor]:
    qd_next = qd + dt * qdd
    return q + dt * qd_next, qd_next


def _rk4(accel: Accel, q: Tensor, qd: Tensor, dt, inputs: dict, qdd: Tensor) -> tuple[Tensor, Tensor]:
    k1q, k1v = qd, qdd
    mid, end = later(inputs, 0.5 * dt), later(inputs, dt)  # moving inputs at each stage's time
    k2q, k2v = qd + 0.5 * dt * k1v, accel(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, **mid)
    k3q, k3v = qd + 0.5 * dt * k2v, accel(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, **mid)
    k4q, k4v = qd + dt * k3v, accel(q + dt * k3q, qd + dt * k3v, **end)
    return (
        q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
        qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v),
    )


def later(inputs: dict, dt) -> dict:
    """The per-call ``inputs`` ``dt`` later (a float or a (B, 1) or (B,) tensor): moving obstacles and goals
    advanced (``tree.advance``), the rest as they are."""
    if not tree.moving(inputs):
        return inputs
    return tree.advance(inputs, dt.reshape(-1) if isinstance(dt, Tensor) else dt)


# each takes the acceleration at (q, qd) (the step's first evaluation) and ``dt`` as a float or a (B, 1) tensor
INTEGRATORS = {"euler": _euler, "semi_implicit": _semi_implicit, "rk4": _rk4}
DEFAULT_METHOD = "rk4"  # of step, rollout and FabricLayer: 4 evaluations per step, the most accurate


def _integrator(method: str):
    if method not in INTEGRATORS:
        raise ValueError(f"unknown integrator method {method!r}; valid: {sorted(INTEGRATORS)}")
    return INTEGRATORS[method]


def _count(value: object, name: str) -> int:
    """A non-negative int (an integral float such as 3.0 is refused too: counts are ints)."""
    try:
        return check_int(value, name)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a non-negative integer; got {value!r}") from None


MAX_HALVINGS = 52  # a substep below dt / 2**52 is below float64 resolution of dt
MAX_PROPOSALS = 4096  # the largest per-row work a Safety may allow in one step


@dataclass(frozen=True)
class Safety:
    """The safe step's constants (see the module docstring); the defaults keep the guarantee for every dt.

    fraction: each barrier distance keeps at least this share of itself per step, in (0, 1).
    energy_rate: allowed relative rise of He + psi per second of a step (the integrator's error), >= 0.
    speed_cap: with moving inputs (whose work may raise the energy), a proposal's |qd| is limited to the larger of the
        start's and ``speed_cap`` times the fabric's speed-control target, > 0 (no limit without speed control).
    max_halvings: a row whose step would fall below dt / 2**max_halvings stalls, in [1, 52] (a float64 mantissa);
        the default 40 lets a row at rest 1e-6 from a barrier (its stiff time scale ~ x^2) get away instead of stall.
    max_proposals: a row that has made this many proposals within one step stalls, in [1, 4096] (the bound on a
        step's work per row).
    exemption: the most energy of barriers that turn from receding to approaching within a substep that its energy
        test leaves out, in units of its tolerance, >= 0 (inf: all of it, the rule before this bound); module docstring.
    """

    fraction: float = 0.5
    energy_rate: float = 0.01
    speed_cap: float = 10.0
    max_halvings: int = 40
    max_proposals: int = 256
    exemption: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 < float(self.fraction) < 1.0:
            raise ValueError(f"fraction must be in (0, 1); got {self.fraction!r}")
        check_positive(self.energy_rate, "energy_rate", allow_zero=True)
        check_positive(self.speed_cap, "speed_cap")
        if isinstance(self.exemption, bool) or not (isinstance(self.exemption, int | float) and self.exemption >= 0):
            raise ValueError(f"exemption must be a number >= 0 (inf: unbounded); got {self.exemption!r}")
        for name, most in (("max_halvings", MAX_HALVINGS), ("max_proposals", MAX_PROPOSALS)):
            v = check_int(getattr(self, name), name, 1)
            if v > most:
                raise ValueError(f"{name} must be an integer in [1, {most}]; got {v}")


@dataclass(frozen=True)
class StepReport:
    """Per row (B,) of a safe step: accepted substeps (int64), rejected proposals (int64), stalled (bool) and
    overrun (bool: a moving obstacle reached the row, see the module docstring; None: nothing moved)."""

    substeps: Tensor
    rejected: Tensor
    stalled: Tensor
    overrun: Tensor | None = None


@dataclass(frozen=True)
class Evaluation:
    """The fabric at a state: qdd (B, n), energy He + psi (B,), and its barrier distances, rates and energies
    (B, m) each (m = 0: no barrier leaf)."""

    qdd: Tensor
    energy: Tensor
    barriers: Tensor
    rates: Tensor
    barrier_energies: Tensor

    def fields(self) -> tuple[Tensor, ...]:
        return tuple(getattr(self, f.name) for f in dataclasses.fields(self))


class Proposal(NamedTuple):
    """What ``propose`` returns."""

    q: Tensor  # (B, n) the proposed state
    qd: Tensor  # (B, n)
    evaluation: Evaluation  # the fabric there
    accepted: Tensor  # (B,) bool: it passes the safe step's tests


class SafeStep(NamedTuple):
    """What ``safe_step`` returns."""

    q: Tensor  # (B, n) at t + dt
    qd: Tensor  # (B, n)
    evaluation: Evaluation  # the fabric there: the next step's first evaluation
    report: StepReport


def evaluate(fabric, q: Tensor, qd: Tensor, inputs: dict) -> Evaluation:
    """The ``Evaluation`` of ``fabric`` at (q, qd) (B, n) with per-call ``inputs``."""
    qdd, info = fabric(q, qd, return_info=True, **inputs)
    return Evaluation(qdd, info.energy + info.potential, info.barriers, info.barrier_rates, info.barrier_energies)


def take_rows(value, index: Tensor, batch: int):
    """Rows ``index`` of a per-call input (``tree.take``): tensors with a leading batch dim ``batch``, dataclasses of
    them (e.g. ``Spheres``) and tuples; anything else (a batch-1 or 0-d tensor, a constant) is shared by every row."""
    return tree.take(value, index, batch)


def propose(
    fabric: Fabric, q: Tensor, qd: Tensor, h: Tensor, method: str, start: Evaluation, inputs: dict, safety: Safety
) -> Proposal:
    """One integrator step of per-row size h (B,) from (q, qd) with its evaluation ``start`` (the integrator's
    first stage: no second evaluation at (q, qd)): the proposal, the fabric's evaluation there and whether it
    passes the safe step's tests. Pure tensor code without value checks (a proposal may lie outside: it is
    tested, not raised on), so it compiles."""
    moving = tree.moving(inputs)
    with unchecked():
        q1, qd1 = _integrator(method)(fabric, q, qd, h[:, None], inputs, start.qdd)
        if moving and fabric.speed is not None:  # the speed limit (module docstring)
            q1, qd1 = _limit(q, qd, q1, qd1, safety.speed_cap * float(fabric.speed.speed))
        new = evaluate(fabric, q1, qd1, later(inputs, h))
    return Proposal(q1, qd1, new, _accept(start, new, q1, qd1, h, safety, moving))


def _limit(q: Tensor, qd: Tensor, q1: Tensor, qd1: Tensor, cap: float) -> tuple[Tensor, Tensor]:
    """The proposal (q1, qd1) from (q, qd) scaled back, displacement and velocity by one factor per row, so that
    |qd1| <= max(|qd|, cap) (a non-finite proposal is left to the finiteness test)."""
    most, speed = torch.clamp(_norm(qd), min=cap), _norm(qd1)
    scale = torch.where(speed > most, most / speed, torch.ones_like(most))[:, None]
    return q + scale * (q1 - q), scale * qd1


def _accept(
    start: Evaluation,
    new: Evaluation,
    q: Tensor,
    qd: Tensor,
    h: Tensor,
    safety: Safety,
    moving: bool = False,
) -> Tensor:
    """(B,) bool: the proposal (q, qd) with its evaluation ``new`` passes the safe step's tests against ``start``;
    with moving inputs (``moving``) the energy test is left out (module docstring)."""
    eps = torch.finfo(q.dtype).eps
    finite = torch.isfinite(torch.cat([q, qd, new.qdd, new.energy[:, None], new.barriers], -1)).all(-1)
    inside = (new.barriers >= safety.fraction * start.barriers).all(-1)
    if moving:
        return finite & inside
    tol = (safety.energy_rate * h + 1e3 * eps) * (1 + start.energy.abs())
    # a barrier that starts approaching within the step switches its metric on (eq. 135): the step's velocity came
    # from the unswitched (finite) acceleration, and its energy weighted by the new metric is not a rise
    # (from rest, rate 0: all of it; from receding, rate > 0: up to exemption x tol)
    approaching = new.rates < 0
    released = (new.barrier_energies * ((start.rates == 0) & approaching)).sum(-1)
    turned = (new.barrier_energies * ((start.rates > 0) & approaching)).sum(-1)
    exempt = released + torch.clamp_max(turned, safety.exemption * tol)
    return finite & inside & (new.energy - exempt <= start.energy + tol)


def _norm(v: Tensor) -> Tensor:
    return torch.sqrt((v * v).sum(-1))


def _pick(ok: Tensor, a: Tensor, b: Tensor) -> Tensor:
    """Rows of ``a`` where ``ok`` (B,), else of ``b``."""
    return torch.where(ok.view(-1, *(1,) * (a.ndim - 1)), a, b)


def safe_step(
    fabric: Fabric,
    q: Tensor,
    qd: Tensor,
    dt: float,
    method: str = DEFAULT_METHOD,
    safety: Safety = Safety(),
    first: Evaluation | None = None,
    **inputs,
) -> SafeStep:
    """One safe step of ``fabric`` over ``dt`` (module docstring): (q, qd) at t + dt (B, n), the fabric's
    ``Evaluation`` there and the per-row ``StepReport``. ``first``: the evaluation at (q, qd) if known, e.g. the
    previous step's ``evaluation`` (checked otherwise: the start must be strictly inside every barrier; with moving
    inputs a row that an obstacle has reached is held and reported as overrun instead)."""
    B, moving = q.shape[0], tree.moving(inputs)
    if first is None:  # checked, except where a moving obstacle may have reached a row (held and reported)
        with unchecked() if moving else _nothing():
            first = evaluate(fabric, q, qd, inputs)
    start = first
    left = torch.full((B,), float(dt), dtype=q.dtype, device=q.device)  # time still to integrate
    h = left.clone()
    substeps = torch.zeros(B, dtype=torch.int64, device=q.device)
    rejected, proposals = torch.zeros_like(substeps), torch.zeros_like(substeps)
    stalled = torch.zeros(B, dtype=torch.bool, device=q.device)
    streak = torch.ones_like(stalled)  # the last proposal was accepted
    smallest = float(dt) / 2**safety.max_halvings
    overrun = None
    if moving:  # a row that a moving obstacle reached in an earlier step is held where it is
        overrun = ~(torch.isfinite(start.barriers) & (start.barriers > 0)).all(-1)
        left = torch.where(overrun, torch.zeros_like(left), left)
        qd = torch.where(overrun[:, None], torch.zeros_like(qd), qd)
    state = (q, qd, *start.fields())
    while True:
        running = left > 0
        if not bool(running.any()):
            break
        every = bool(running.all())
        idx = torch.arange(B, device=q.device) if every else torch.nonzero(running).flatten()
        rows = [v if every else v[idx] for v in state]
        sub = inputs if every else {k: take_rows(v, idx, B) for k, v in inputs.items()}
        if moving:  # each row's inputs at the time it has reached
            sub = later(sub, float(dt) - left[idx])
        hh = h[idx]
        q1, qd1, new, ok = propose(fabric, rows[0], rows[1], hh, method, Evaluation(*rows[2:]), sub, safety)
        proposals = proposals.index_add(0, idx, torch.ones_like(idx))
        proposed = (q1, qd1, *new.fields())
        state = tuple(s.index_copy(0, idx, _pick(ok, a, r)) for s, a, r in zip(state, proposed, rows, strict=True))
        rest = torch.where(ok, left[idx] - hh, left[idx])
        left = left.index_copy(0, idx, torch.where(rest < 0.5 * smallest, torch.zeros_like(rest), rest))
        substeps = substeps.index_add(0, idx, ok.long())
        rejected = rejected.index_add(0, idx, (~ok).long())
        # halve on a rejection; grow again only after two accepted proposals in a row (no accept/reject ping-pong)
        grown = torch.where(ok, torch.where(streak[idx], (2 * hh).clamp_max(float(dt)), hh), 0.5 * hh)
        h, streak = h.index_copy(0, idx, torch.minimum(grown, left[idx])), streak.index_copy(0, idx, ok)
        stuck = (left > 0) & ((h < smallest) | (proposals >= safety.max_proposals))
        if bool(stuck.any()):
            stalled, left = stalled | stuck, torch.where(stuck, torch.zeros_like(left), left)
            state = (state[0], torch.where(stuck[:, None], torch.zeros_like(state[1]), state[1]), *state[2:])
    q, qd = state[0], state[1]
    end = Evaluation(*state[2:])
    held = stalled if overrun is None else stalled | overrun
    if bool(held.any()):  # the held rows' evaluation at rest (interior, unless a moving obstacle reached them)
        idx = torch.nonzero(held).flatten()
        with unchecked() if moving else _nothing():
            sub = later({k: take_rows(v, idx, B) for k, v in inputs.items()}, float(dt))
            rest = evaluate(fabric, q[idx], qd[idx], sub)
        end = Evaluation(*(a.index_copy(0, idx, b) for a, b in zip(end.fields(), rest.fields(), strict=True)))
        if moving:
            overrun = overrun | ~(torch.isfinite(end.barriers) & (end.barriers > 0)).all(-1)
    return SafeStep(q, qd, end, StepReport(substeps, rejected, stalled, overrun))


@contextmanager
def _nothing():
    yield


def _plain_step(accel: Accel, q: Tensor, qd: Tensor, dt: float, method: str, inputs: dict) -> tuple[Tensor, Tensor]:
    q1, qd1 = _integrator(method)(accel, q, qd, dt, inputs, accel(q, qd, **inputs))
    _check_result(q1, qd1)
    return q1, qd1


def _check_result(q: Tensor, qd: Tensor) -> None:
    finite = torch.isfinite(torch.cat([q, qd], -1)).all(-1)
    if not bool(finite.all()):
        bad = torch.nonzero(~finite).flatten()[:8].tolist()
        raise ValueError(f"the step's result is not finite at batch entries {bad} (accel diverged; try a smaller dt)")


def step(
    accel: Accel,
    q: Tensor,
    qd: Tensor,
    dt: float,
    method: str = DEFAULT_METHOD,
    return_report: bool = False,
    safety: Safety = Safety(),
    **inputs,
):
    """One integration step of qdd = accel(q, qd, **inputs); returns (q, qd) at t + dt, each (B, n).

    ``method``: "euler" (explicit), "semi_implicit" (symplectic Euler) or "rk4". A ``Fabric`` takes the safe step
    (module docstring: every barrier distance stays positive, He + psi rises at most by the stated tolerance and the
    energy of barriers switched on within the step, any dt); ``return_report=True``
    also returns its ``StepReport``. Other callables take the plain step (a non-finite result raises ValueError).
    """
    q, qd = check_state(q, qd)
    dt = check_positive(dt, "dt")
    if not isinstance(accel, Fabric):
        if return_report:
            raise ValueError("return_report needs a Fabric (a plain accel function takes the plain step)")
        return _plain_step(accel, q, qd, dt, method, inputs)
    q, qd, _, report = safe_step(accel, q, qd, dt, method, safety, **inputs)
    return (q, qd, report) if return_report else (q, qd)


@dataclass(frozen=True)
class RolloutReport:
    """Per row (B,) of a rollout: ``converged`` (bool: at rest within the ``tolerance`` at the last state, |qd| and
    |qdd| <= tolerance in the max norm; None without one), ``stalled`` (bool: a safe step held the row at rest),
    ``substeps`` and ``rejected`` (int64: accepted integration steps and rejected proposals, summed); ``steps``: how
    many steps were taken (fewer than asked when every row converged first)."""

    converged: Tensor | None
    stalled: Tensor
    substeps: Tensor
    rejected: Tensor
    steps: int


def at_rest(qd: Tensor, qdd: Tensor, tolerance: float) -> Tensor:
    """(B,) bool: |qd| and |qdd| (B, n) within ``tolerance`` (max norm): the fabric at rest, at a minimum of its
    potential where the theorems apply."""
    return (qd.abs().amax(-1) <= tolerance) & (qdd.abs().amax(-1) <= tolerance)


def rollout(
    accel: Accel,
    q: Tensor,
    qd: Tensor,
    dt: float,
    steps: int,
    method: str = DEFAULT_METHOD,
    checkpoint_every: int = 0,
    safety: Safety = Safety(),
    tolerance: float | None = None,
    return_report: bool = False,
    **inputs,
):
    """Integrate ``steps`` steps (safe steps for a ``Fabric``, see ``step``); returns positions and velocities
    (B, steps + 1, n), start included (and a ``RolloutReport`` with ``return_report``). Moving ``inputs``
    (obstacles, goals with velocities) are those at the start: step k sees them k dt later.

    ``tolerance``: stop once every row is at rest within it (``at_rest``: |qd|, |qdd| <= tolerance), so the result
    may hold fewer than steps + 1 states; the report's ``converged`` says which rows are at the end.

    Differentiable end to end. Backprop memory grows with ``steps`` (every stage of every step is kept);
    ``checkpoint_every=k`` recomputes each block of k steps in the backward pass instead, storing
    only the block boundaries (about steps/k states) at the cost of one extra forward pass.
    """
    q, qd = check_state(q, qd)
    steps, checkpoint_every = _count(steps, "steps"), _count(checkpoint_every, "checkpoint_every")
    _integrator(method)
    dt, safe = check_positive(dt, "dt"), isinstance(accel, Fabric)
    if tolerance is not None:
        tolerance = check_positive(tolerance, "tolerance")

    def rest(q: Tensor, qd: Tensor, first: Evaluation | None, time: float) -> Tensor:
        if tolerance is None:
            return torch.zeros(q.shape[0], dtype=torch.bool, device=q.device)
        qdd = first.qdd if first is not None else accel(q, qd, **later(inputs, time))
        return at_rest(qd, qdd, tolerance)

    def block(q: Tensor, qd: Tensor, k: int, start: int) -> tuple[Tensor, ...]:
        qs, qds, first = [], [], None
        stalled = torch.zeros(q.shape[0], dtype=torch.bool, device=q.device)
        substeps, rejected = torch.zeros_like(stalled, dtype=torch.int64), torch.zeros_like(stalled, dtype=torch.int64)
        converged = stalled
        for i in range(start, start + k):
            now = later(inputs, i * dt)  # moving obstacles and goals at the step's start
            if safe:
                q, qd, first, report = safe_step(accel, q, qd, dt, method, safety, first, **now)
                stalled, rejected = stalled | report.stalled, rejected + report.rejected
                substeps = substeps + report.substeps
            else:
                q, qd = _plain_step(accel, q, qd, dt, method, now)
                substeps = substeps + 1
            qs.append(q)
            qds.append(qd)
            converged = rest(q, qd, first, (i + 1) * dt)
            if tolerance is not None and bool(converged.all()):
                break
        return torch.stack(qs, 1), torch.stack(qds, 1), stalled, substeps, rejected, converged

    qs, qds, done = [q[:, None]], [qd[:, None]], 0
    stalled = torch.zeros(q.shape[0], dtype=torch.bool, device=q.device)
    substeps, rejected = torch.zeros_like(stalled, dtype=torch.int64), torch.zeros_like(stalled, dtype=torch.int64)
    converged = rest(q, qd, None, 0.0) if tolerance is not None and steps else stalled
    while done < steps and not (tolerance is not None and bool(converged.all())):
        k = steps - done if checkpoint_every == 0 else min(checkpoint_every, steps - done)
        if checkpoint_every and torch.is_grad_enabled():
            bq, bqd, *flags = checkpoint(block, q, qd, k, done, use_reentrant=False)
        else:
            bq, bqd, *flags = block(q, qd, k, done)
        qs.append(bq)
        qds.append(bqd)
        stalled, substeps, rejected = stalled | flags[0], substeps + flags[1], rejected + flags[2]
        converged = flags[3]
        q, qd, done = bq[:, -1], bqd[:, -1], done + bq.shape[1]
    qs, qds = torch.cat(qs, 1), torch.cat(qds, 1)
    if not return_report:
        return qs, qds
    report = RolloutReport(converged if tolerance is not None else None, stalled, substeps, rejected, done)
    return qs, qds, report
