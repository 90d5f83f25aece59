"""Barriers and joint limits (eq. 130-135): potential and energy terms, boundary limiting, the approach switch,
limit margins and their errors, a forced fabric that never crosses a limit, and the barriers' default rest potential
(a pull held into a corner comes to rest inside; a start next to a limit is pushed off, never frozen)."""

import pytest
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics.components import (
    BarrierEnergy,
    BarrierLeaf,
    BarrierPotential,
    BaseInertia,
    GoalOffset,
    JointLimits,
    LimitMargins,
    RestPotential,
    attractor,
)
from torchfabrics.energy import elementwise_lagrangian_terms
from torchfabrics.integrate import Safety, evaluate, safe_step

D = torch.float64
TIGHT = 1e-10  # float64 agreement of two exact formulas (relative, values up to ~1e6 near the boundary)


def close(a, b, tol=TIGHT):
    return float((a - b).abs().max()) <= tol * max(1.0, float(b.abs().max()))


def test_barrier_potential_gradient_matches_autograd_and_blows_up_at_zero():
    psi = BarrierPotential()  # paper: 0.4, 0.2, 20, 5
    x = torch.tensor([[1e-3, 0.05, 0.5, 2.0, 5.0, 12.0]], dtype=D)
    xg = x.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(psi(xg).sum(), xg)
    assert close(psi.gradient(x), grad)
    assert bool((psi.gradient(x) < 0).all())  # repulsive everywhere: psi decreases away from the boundary
    assert float(psi(x)[0, 0]) > 1e5  # 0.4 / x^2 = 4e5 at x = 1e-3
    # far from the boundary only the SmoothReLU slope is left: psi' -> -a2 a3 = -4 for x << a4, -> 0 for x >> a4
    assert abs(float(psi.gradient(torch.tensor([[2.0]], dtype=D))) + 4.0) < 0.11  # 2 a1 / 8 = 0.1 from 1/x^2
    assert abs(float(psi.gradient(torch.tensor([[12.0]], dtype=D)))) < 1e-3


METRICS = {"complete": lambda x: 0.25 * (1 / x + 0.1 / x**2), "paper": lambda x: 0.25 / x}  # g(x), lam 0.25


@pytest.mark.parametrize("metric", sorted(METRICS))
def test_barrier_energy_terms_match_autograd_and_switch_off_when_receding(metric):
    energy = BarrierEnergy(lam=0.25, metric=metric)
    x = torch.tensor([[0.1, 0.5, 2.0, 0.3]], dtype=D)
    xd = torch.tensor([[-1.0, -0.3, 0.7, 0.0]], dtype=D)  # approaching, approaching, receding, still
    M, f, H = energy(x, xd)
    g = METRICS[metric]
    Ma, fa, Ha = elementwise_lagrangian_terms(lambda x_, v: 0.5 * (v < 0) * g(x_) * v * v, x, xd)
    assert close(M, Ma) and close(f, fa) and close(H, Ha)
    assert torch.equal(M[0, 2:], torch.zeros(2, dtype=D))  # the switch (eq. 135): no priority unless approaching
    assert bool((M[0, :2] > 0).all())


def test_barrier_energy_is_unbounded_approaching_the_boundary():
    """Boundary limiting (Def. 4.14): at a fixed approach speed He = g(x) / 2 grows without bound as x -> 0, as
    lam / (2 x) with the paper's metric and as lam edge / (2 x^2) with the complete one; far from the boundary
    (x >> edge) the two agree."""
    x = torch.logspace(-1, -7, 7, dtype=D)[:, None]
    _, _, H = BarrierEnergy(lam=0.25, metric="paper")(x, -torch.ones_like(x))
    assert close(H, 0.125 / x[:, 0])
    assert bool((H[1:] / H[:-1] > 9.99).all())  # x / 10 -> He * 10
    _, _, H = BarrierEnergy(lam=0.25)(x, -torch.ones_like(x))
    assert close(H, 0.125 * (1 / x[:, 0] + 0.1 / x[:, 0] ** 2))
    assert bool((H[3:] / H[2:-1] > 99).all())  # x / 10 -> He * 100 once x << edge
    far = torch.tensor([[20.0]], dtype=D)
    ratio = BarrierEnergy(lam=0.25)(far, -torch.ones_like(far))[2] / BarrierEnergy(0.25, "paper")(far, -far / 20)[2]
    assert abs(float(ratio) - 1.005) < 1e-12  # 1 + edge / x


def test_barrier_leaf_geometry_repels_and_is_homogeneous():
    leaf = BarrierLeaf(tf.Identity(), gain=0.25)
    x = torch.tensor([[0.2, 1.0, 3.0]], dtype=D)
    xd = torch.tensor([[-0.5, 0.4, -2.0]], dtype=D)
    h2 = leaf.geometry(x, xd)
    assert bool((h2 < 0).all())  # xdd = -h2 > 0: pushed away from x = 0 whichever way it moves
    for a in (0.5, 3.0):
        assert close(leaf.geometry(x, a * xd), a * a * h2)


def test_limit_margins_values_and_errors():
    margins = LimitMargins([-1.0, 0.0], [2.0, 1.0])
    q = torch.tensor([[0.5, 0.25]], dtype=D)
    assert torch.equal(margins(q), torch.tensor([[1.5, 0.75, 1.5, 0.25]], dtype=D))  # [upper - q, q - lower]
    with pytest.raises(ValueError, match="lower < upper"):
        LimitMargins([0.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="lower < upper"):
        JointLimits([2.0], [1.0])
    with pytest.raises(ValueError, match="equal shapes"):
        LimitMargins([0.0, 0.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        LimitMargins([float("-inf")], [1.0])
    one_sided = LimitMargins([-1.0, float("-inf")], [2.0, 1.0], skip_infinite=True)
    assert torch.equal(one_sided(q), torch.tensor([[1.5, 0.75, 1.5]], dtype=D))  # q_2 - lower left out
    with pytest.raises(ValueError, match="at least one must be finite"):
        LimitMargins([float("-inf")], [float("inf")], skip_infinite=True)
    with pytest.raises(ValueError, match="q is outside the limits"):
        margins(torch.tensor([[0.5, 0.25], [2.5, 0.5]], dtype=D))
    with pytest.raises(ValueError, match=r"q must have shape \(B, 2\)"):
        jacobians(margins, torch.zeros(1, 3, dtype=D), torch.zeros(1, 3, dtype=D))


def test_a_start_state_outside_the_limits_is_rejected_by_the_fabric():
    fab = tf.Fabric([BaseInertia(), JointLimits([-1.0, -1.0], [1.0, 1.0])])
    with pytest.raises(ValueError, match="q is outside the limits"):
        fab(torch.tensor([[0.0, 1.0]], dtype=D), torch.zeros(1, 2, dtype=D))  # on the boundary: not interior


@pytest.mark.parametrize("rest", ["default", None])
def test_joint_limits_hold_against_a_goal_outside_them(rest):
    """The attractor pulls toward (3, 0.2), outside the box [-1, 1]^2: the particles stop inside it.
    With the default rest potential (``RestPotential``) they come to rest across the limit where it balances the
    pull (the x parts of qd and of the total potential's gradient d_q psi -> 0), at a margin inside its range (0.1;
    y still slides along the wall). Without one (``rest=None``, the
    paper's barriers) they are pressed against x = 1 and creep toward it (the forcing is finite, the barrier
    unbounded). (A goal that drives particles into a corner of the box is the stiff case: see the fig. 3 example.)"""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    limits = JointLimits([-1.0, -1.0], [1.0, 1.0], rest=rest)
    fab = tf.Fabric([BaseInertia(), limits, leaf], [force], tf.Damping(minimum=1.0, gain=0.0))
    B = 6
    angles = torch.arange(B, dtype=D) * (2 * torch.pi / B) + 0.3
    q, qd = torch.zeros(B, 2, dtype=D), 0.5 * torch.stack([angles.cos(), angles.sin()], -1)
    goal = torch.tensor([3.0, 0.2], dtype=D).expand(B, 2)
    qs, qds = tf.rollout(fab, q, qd, dt=0.01, steps=1000, goal=goal)
    margin = (1.0 - qs.abs()).amin((1, 2))
    assert bool((margin > 0.005).all())  # measured 0.0135 .. 0.0150 over every step without a rest potential
    assert float(qds[:, -1, 0].abs().max()) < 0.01  # no longer moving across the limit (measured < 2e-3)
    if rest is None:
        # pressed against the limit nearest the goal (measured 0.9768 .. 0.9787: the complete metric's edge / x^2
        # term slows the last approach, x decays at most exponentially; 0.985 with the paper's lam / x)
        assert bool((qs[:, -1, 0] > 0.975).all())
        return
    # across the limit at rest where the pull and the rest potential balance (measured: margin 0.078, the x part of
    # d_q psi within 0.005 of 0 against a pull of 2.2; y still slides toward 0.2 along the wall)
    _, info = fab(qs[:, -1], qds[:, -1], return_info=True, goal=goal)
    assert bool(((1 - qs[:, -1, 0] > 0.01) & (1 - qs[:, -1, 0] < 0.1)).all())
    assert float(info.force[:, 0].abs().max()) < 0.02


def test_rest_potential_is_bounded_c2_at_its_range_and_rests_every_pull_inside():
    """``RestPotential(energy, range)``, psi = energy (1 - sqrt(x / range))^3: its gradient is autograd's; 0 <= psi
    <= energy (so at most ``energy`` of work pushes a row off a boundary however close it starts) while the force
    grows without bound toward the boundary; psi and psi' are exactly 0 at and beyond the range and psi'' tends to 0
    there (C^2: central differences, O(delta) below it); -psi' decreases strictly on (0, range), so a pull F > 0 has
    exactly one resting margin, positive, where -psi' = F (bisection, against the docstring's 2.25 energy^2 /
    (range F^2) for strong pulls)."""
    psi = RestPotential(energy=10.0, range=0.1)
    x = torch.logspace(-12, 0.5, 400, dtype=D).reshape(4, 100)
    xg = x.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(psi(xg).sum(), xg)
    assert close(psi.gradient(x), grad)
    assert bool((psi(x) >= 0).all() and (psi(x) <= 10).all()) and float(psi(x).max()) > 9.999
    assert float(-psi.gradient(torch.tensor([[1e-12]], dtype=D))) > 1e6
    beyond = x >= 0.1
    assert int(beyond.sum()) > 10
    assert bool((psi(x)[beyond] == 0).all() and (psi.gradient(x)[beyond] == 0).all())
    inside = x[~beyond].flatten()
    assert bool((-psi.gradient(inside[None]).diff() < 0).all())  # strictly decreasing force
    h = 1e-9
    seconds = []
    for delta in (1e-3, 1e-4, 1e-5):
        at = torch.tensor([[0.1 - delta]], dtype=D)
        seconds.append(float((psi.gradient(at + h) - psi.gradient(at - h)) / (2 * h)))
    assert seconds[0] > 0 and seconds[1] < 0.2 * seconds[0] and seconds[2] < 0.2 * seconds[1]  # -> 0 like delta
    for force in (0.8, 8.0, 80.0, 800.0, 8000.0):
        lo, hi = torch.tensor([[1e-15]], dtype=D), torch.tensor([[0.1]], dtype=D)
        for _ in range(200):
            mid = (lo * hi).sqrt()
            pushes = -psi.gradient(mid) > force
            lo, hi = torch.where(pushes, mid, lo), torch.where(pushes, hi, mid)
        margin = float(lo)
        assert 0 < margin < 0.1
        if force >= 8000:  # F >> energy / range = 100: the docstring's estimate within 10 % (measured 3.4e-5, 4 %)
            assert abs(margin / (2.25 * 10.0**2 / (0.1 * force**2)) - 1) < 0.1, (force, margin)


def corner(rest, gains, steps: int):
    """The corner case (issue 20): the pull g |q - (5, 5)|^2 past the corner of [-1, 1]^2, ``BaseInertia`` +
    ``JointLimits(rest=rest)``, damping 0.5, one row per gain from (0.5, -0.5) at rest, semi-implicit safe steps of
    dt 0.05: the final state, its velocity, the stalled row-steps and the smallest margin over the second half, per
    row."""
    goal = torch.tensor([5.0, 5.0], dtype=D)
    pull = tf.Forcing(tf.Identity(), tf.FunctionPotential(lambda x: ((x - goal) ** 2).sum(-1)), gain_input="gain")
    fabric = tf.Fabric([BaseInertia(), JointLimits([-1.0, -1.0], [1.0, 1.0], rest=rest)], [pull],
                       tf.Damping(0.5, 0.0)).double()  # fmt: skip
    gain = torch.tensor(gains, dtype=D)
    q = torch.tensor([[0.5, -0.5]] * len(gains), dtype=D)
    qd, stalled = torch.zeros_like(q), torch.zeros(len(gains), dtype=torch.long)
    smallest = torch.ones(len(gains), dtype=D)
    first = evaluate(fabric, q, qd, {"gain": gain})
    for k in range(steps):
        q, qd, first, report = safe_step(fabric, q, qd, 0.05, "semi_implicit", Safety(), first, gain=gain)
        stalled += report.stalled.long()
        if k >= steps // 2:
            smallest = torch.minimum(smallest, (1 - q.abs()).amin(-1))
    return fabric, q, qd, stalled, smallest


def test_a_pull_held_into_a_corner_stays_off_it_by_default():
    """Issue 20's corner case, gains 1 and 10 (pulls of ~8 and ~80 per coordinate), 120 steps (6 s): with the
    limits' default rest potential each row settles around its resting margins (where -psi' = the pull: 0.062 and
    0.024) and no longer nears the corner: over the last 3 s every margin stays > 1e-3 (measured >= 2e-3), stalling
    at most on arrival (measured 1 and 3 row-steps); with the paper's barriers alone (``rest=None``) the same rows
    creep into the corner (margins < 1e-6 after 60 steps, measured 2e-8 and 1e-9) and stall at almost every step."""
    _, _, _, stalled, smallest = corner("default", [1.0, 10.0], 120)
    assert bool((smallest > 1e-3).all()) and bool((stalled <= 5).all()), (smallest, stalled)
    _, q, _, stalled, _ = corner(None, [1.0, 10.0], 60)
    assert bool(((1 - q.abs()).amin(-1) < 1e-6).all()) and bool((stalled >= 30).all()), (q, stalled)


@pytest.mark.parametrize("margin", [1e-4, 1e-9])
def test_a_row_started_next_to_a_limit_is_pushed_off_by_the_default_rest_potential(margin):
    """Starts at rest ``margin`` from a limit (the pull 0.1 |q|^2 toward the box's center lets them leave), 10
    semi-implicit safe steps of dt 0.05: with the default rest potential every step advances (>= 1 accepted
    substep: never frozen) and the rows end > 0.1 from the limit (measured 0.21-0.66); an unbounded rest potential
    (0.002 / x^2, the envs' shape) releases 0.002 / x^2 at the start (2e15 at 1e-9): those rows stall, and at 1e-9
    never move at all (no substep the safe step can take: frozen)."""
    pull = tf.Forcing(tf.Identity(), tf.FunctionPotential(lambda x: 0.1 * (x**2).sum(-1)))
    runs = {}
    for name, rest in (("default", "default"), ("inverse-square", BarrierPotential(a1=0.002, a2=0.0))):
        limits = JointLimits([-1.0, -1.0], [1.0, 1.0], rest=rest)
        fabric = tf.Fabric([BaseInertia(), limits], [pull], tf.Damping(0.5, 0.0)).double()
        q = torch.tensor([[1 - margin, 0.0], [0.0, -1 + margin]], dtype=D)
        qd, frozen = torch.zeros_like(q), 0
        first = evaluate(fabric, q, qd, {})
        for _ in range(10):
            q, qd, first, report = safe_step(fabric, q, qd, 0.05, "semi_implicit", Safety(), first)
            frozen += int((report.substeps == 0).sum())
        runs[name] = (frozen, float((1 - q.abs()).amin()))
    assert runs["default"][0] == 0 and runs["default"][1] > 0.1, runs
    if margin <= 1e-9:
        assert runs["inverse-square"][0] == 20 and runs["inverse-square"][1] == pytest.approx(margin, rel=1e-3), runs
