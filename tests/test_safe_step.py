"""Barriers that cannot be reached: in continuous time (the complete barrier metric, eq. 134 amended) and in
discrete time (the safe step of ``torchfabrics.integrate``), for every integrator and dt up to 0.1 s."""

import math

import pytest
import torch

import torchfabrics as tf
from torchfabrics.checks import unchecked
from torchfabrics.components import (
    BarrierPotential,
    BaseInertia,
    GoalOffset,
    JointLimits,
    SphereObstacles,
    Spheres,
    attractor,
)
from torchfabrics.integrate import INTEGRATORS, Safety, evaluate, safe_step
from torchfabrics.robots import Robot, chain_from_urdf

D = torch.float64
METHODS = sorted(INTEGRATORS)


def pull(goal: torch.Tensor) -> tf.Forcing:
    """psi = 0.1 |q - goal|^2: the issue's pull toward a goal outside the box."""
    return tf.Forcing(tf.Identity(), tf.FunctionPotential(lambda x: 0.1 * ((x - goal) ** 2).sum(-1)))


def box_fabric(goal: torch.Tensor, metric: str = "complete", rest=None) -> tf.Fabric:
    """The pull toward ``goal`` in [-1, 1]^2 against the limits' barriers, damping 0.5; ``rest`` None: the paper's
    barriers alone (what the metric and corner tests measure)."""
    limits = JointLimits([-1.0, -1.0], [1.0, 1.0], metric=metric, rest=rest)
    return tf.Fabric([BaseInertia(), limits], [pull(goal)], tf.Damping(minimum=0.5, gain=0.0)).double()


def plain_rk4_margins(fabric: tf.Fabric, q: torch.Tensor, dt: float, horizon: float):
    """Smallest limit margin per row over [0, horizon] and the first time it is <= 0 (None: never) of a plain RK4
    rollout (no safe step: the continuous-time behaviour, up to RK4's error)."""
    rk4, qd = INTEGRATORS["rk4"], torch.zeros_like(q)
    smallest, crossed = torch.ones(q.shape[0], dtype=D), [None] * q.shape[0]
    with unchecked():
        for k in range(round(horizon / dt)):
            q, qd = rk4(fabric, q, qd, dt, {}, fabric(q, qd))
            margin = torch.nan_to_num((1 - q.abs()).amin(-1), nan=-1.0)
            for i in torch.nonzero(margin <= 0).flatten().tolist():
                crossed[i] = crossed[i] if crossed[i] is not None else (k + 1) * dt
            smallest = torch.minimum(smallest, margin)
            if all(t is not None for t in crossed):
                break
    return smallest, crossed


def test_the_complete_metric_keeps_the_boundary_out_of_reach_and_the_papers_does_not():
    """Corner (goal (5, 5) from (0.5, -0.5)) and head-on (goal (5, 0) from (0, 0)) approaches from rest under the
    pull, damping 0.5, over 2.5 s, RK4 at dt = 4, 2, 1 ms. The complete metric g = lam (1/x + edge/x^2): the
    smallest margin converges to a positive limit (measured 0.030822 / 0.030834 / 0.030840 and 0.013482 / 0.013488
    / 0.013490). The paper's g = lam / x: both reach the boundary in finite time, at a time that converges as
    dt -> 0 (measured 2.29-2.37 s corner, 2.314-2.316 s head-on): the paper's behaviour, not an integrator's."""
    goal = torch.tensor([[5.0, 5.0], [5.0, 0.0]], dtype=D)
    q0 = torch.tensor([[0.5, -0.5], [0.0, 0.0]], dtype=D)
    complete = [plain_rk4_margins(box_fabric(goal), q0, dt, 2.5) for dt in (0.004, 0.002, 0.001)]
    margins = torch.stack([m for m, _ in complete])  # (3 dt, 2 rows)
    assert all(c == [None, None] for _, c in complete)
    assert bool((margins > 0.01).all())
    steps = (margins[1:] - margins[:-1]).abs()
    assert bool((steps < 2e-5).all()) and bool((steps[1] <= steps[0]).all())  # converging as dt halves
    paper = [plain_rk4_margins(box_fabric(goal, "paper"), q0, dt, 2.5)[1] for dt in (0.004, 0.002, 0.001)]
    assert all(t is not None and 2.2 < t < 2.45 for times in paper for t in times)


@pytest.mark.parametrize("method", METHODS)
def test_the_corner_case_stays_inside_and_ends_in_the_corner(method):
    """The issue's case (it crossed the limit with plain RK4 at dt 0.01 .. 0.0003): safe steps at dt 0.1 for 8 s
    and dt 0.05 for 4 s: inside, finite, no raise, ending within 0.05 of the corner (1, 1)."""
    fabric = box_fabric(torch.tensor([[5.0, 5.0]], dtype=D))
    for dt, horizon in ((0.1, 8.0), (0.05, 4.0)):
        qs, qds = tf.rollout(fabric, torch.tensor([[0.5, -0.5]], dtype=D), torch.zeros(1, 2, dtype=D), dt,
                             round(horizon / dt), method)
        assert bool(torch.isfinite(qs).all() and torch.isfinite(qds).all())
        assert float((1 - qs.abs()).min()) > 0
        if not (method == "rk4" and dt == 0.1):  # RK4 at 0.1 s slides along the wall first (in the corner by 10 s)
            assert bool((qs[0, -1] > 0.95).all()), qs[0, -1]


def random_problem(seed: int, batch: int = 48):
    """A random box, circles, attractor with a huge gain (up to 1e4), damping down to the paper's 0.01, and starts
    near a boundary (margins down to 1e-4) heading into it at up to 10 m/s."""
    g = torch.Generator().manual_seed(seed)
    u = lambda *s: torch.rand(*s, generator=g, dtype=D)  # noqa: E731
    half = 0.5 + 2 * u(2)
    goal_map = GoalOffset()
    leaf, forcing = attractor(goal_map, k=float(10 ** (4 * u(1))))
    obstacles = SphereObstacles(dim=2)
    fabric = tf.Fabric(
        [BaseInertia(), JointLimits(-half, half), obstacles, leaf],
        [forcing],
        tf.Damping(minimum=float(10 ** (-2 * u(1))), gain=float(5 * u(1)), map=goal_map),
        tf.SpeedControl() if bool(u(1) < 0.5) else None,
    ).double()
    K = 3
    centers = (2 * u(batch, K, 2) - 1) * half
    radii = 0.05 + 0.3 * u(batch, K)
    side = torch.where(u(batch, 2) < 0.5, -1.0, 1.0).to(D)
    q = side * half * (1 - 10 ** (-1 - 3 * u(batch, 2)))  # near a wall or a corner
    keep = (torch.linalg.vector_norm(q[:, None] - centers, dim=-1) - radii > 1e-3)  # start outside every circle
    qd = side * 10 * u(batch, 2)  # heading into it
    goal = (4 * u(batch, 2) - 2) * half  # inside or outside the box
    return fabric, q, qd, goal, Spheres(centers, radii, keep)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_safe_steps_of_random_fabrics_never_cross_and_never_gain_energy(method, dt):
    """Random fabrics x huge gains x starts near boundaries: every barrier distance of every row stays > 0, all
    finite, no raise, and He + psi never rises by more than (1 + exemption) x the stated tolerance per substep,
    besides the energy of barriers released from rest (rate 0 at the start) within it. (A small proposal budget
    makes the stiffest rows stall sooner, which keeps the test short; the properties hold for any budget.)"""
    safety = Safety(max_proposals=48)
    for seed in range(2):
        fabric, q, qd, goal, spheres = random_problem(seed)
        inputs = {"goal": goal, "obstacles": spheres}
        first = evaluate(fabric, q, qd, inputs)
        for _ in range(5):
            start = first
            q, qd, first, report = safe_step(fabric, q, qd, dt, method, safety, first, **inputs)
            assert bool(torch.isfinite(q).all() and torch.isfinite(qd).all())
            assert bool((first.barriers > 0).all())
            # rows that took the step whole passed exactly the stated energy test (module docstring)
            whole = report.substeps == 1
            released = (start.rates == 0) & (first.rates < 0)
            energy = first.energy - (first.barrier_energies * released).sum(-1)
            tol = (safety.energy_rate * dt + 1e3 * torch.finfo(D).eps) * (1 + start.energy.abs())
            assert bool((energy <= start.energy + (1 + safety.exemption) * tol)[whole].all())
            assert bool(((report.substeps >= 1) | report.stalled).all())  # advanced, or held at rest (reported)
            assert bool((qd[report.stalled] == 0).all())


def corner_with_rest(safety: Safety, steps: int = 200):
    """The pull 10 |q - (5, 5)|^2 held into the corner of the box with a rest potential 0.002 / x^2 on its limits
    (the PointMass env's), 2 rows from (0.5, -0.5) and (0.9, 0.0), semi-implicit safe steps of dt 0.05: stalled
    row-steps, the largest one-step rise of He + psi over 1 + |He + psi| and the final margins."""
    goal = torch.tensor([5.0, 5.0], dtype=D)
    limits = JointLimits([-1.0, -1.0], [1.0, 1.0], rest=BarrierPotential(a1=0.002, a2=0.0))
    strong = tf.Forcing(tf.Identity(), tf.FunctionPotential(lambda x: 10 * ((x - goal) ** 2).sum(-1)))
    fabric = tf.Fabric([BaseInertia(), limits], [strong], tf.Damping(0.5, 0.0)).double()
    q = torch.tensor([[0.5, -0.5], [0.9, 0.0]], dtype=D)
    qd, stalled, rise = torch.zeros_like(q), 0, 0.0
    first = evaluate(fabric, q, qd, {})
    for _ in range(steps):
        start = first
        q, qd, first, report = safe_step(fabric, q, qd, 0.05, "semi_implicit", safety, first)
        stalled += int(report.stalled.sum())
        rise = max(rise, float(((first.energy - start.energy) / (1 + start.energy.abs())).max()))
    return stalled, rise, (1 - q.abs()).amin(-1)


def test_a_turned_barriers_energy_is_left_out_only_up_to_the_exemption():
    """The bound on the turned barriers' exemption (Safety.exemption, default 1 x tol) against leaving all of it out
    (inf, the rule before it): in the corner held against a rest potential the unbounded rule chatters, gaining
    energy at each turn, and stalls; the bound rests at the same margins with a fraction of the stalls and rises
    (measured: 6 stalled row-steps and 0.0097 against 35 and 0.13; margins 0.042 against 0.029). Both stay inside."""
    bounded, unbounded = corner_with_rest(Safety()), corner_with_rest(Safety(exemption=math.inf))
    assert bounded[0] * 4 <= unbounded[0] and bounded[1] * 5 <= unbounded[1], (bounded, unbounded)
    assert bounded[1] <= 0.02 and bool((bounded[2] > 0.02).all()) and bool((unbounded[2] > 0).all())
    with pytest.raises(ValueError, match="exemption"):
        Safety(exemption=-1.0)
    with pytest.raises(ValueError, match="exemption"):
        Safety(exemption=float("nan"))


def test_only_rows_near_a_boundary_substep_and_a_stalled_row_is_at_rest():
    """Rows far from every boundary take the step whole; a row driven into a limit at 1e6 m/s is held (stalled,
    qd = 0) instead of crossing, and reported."""
    fabric = box_fabric(torch.tensor([[5.0, 5.0]], dtype=D))
    q = torch.tensor([[0.0, 0.0], [0.999, 0.0]], dtype=D)
    qd = torch.tensor([[0.1, 0.0], [1e6, 0.0]], dtype=D)
    q1, qd1, report = tf.step(fabric, q, qd, 0.05, "euler", return_report=True, safety=Safety(max_proposals=8))
    assert report.substeps[0] == 1 and report.rejected[0] == 0 and not report.stalled[0]
    assert bool(report.stalled[1]) and bool((qd1[1] == 0).all()) and float(q1[1, 0]) < 1.0


def test_plain_callables_take_the_plain_step_and_a_diverged_result_raises():
    q, qd = torch.zeros(2, 1, dtype=D), torch.ones(2, 1, dtype=D)
    q1, qd1 = tf.step(lambda q, qd: -q, q, qd, 0.1, "euler")
    assert torch.equal(q1, 0.1 * qd) and torch.equal(qd1, qd)
    with pytest.raises(ValueError, match="not finite at batch entries \\[0, 1\\]"):
        tf.step(lambda q, qd: torch.full_like(q, float("inf")), q, qd, 0.1, "euler")
    with pytest.raises(ValueError, match="fraction"):
        Safety(fraction=1.0)


IIWA_URDF = """<?xml version="1.0"?>
<robot name="iiwa_like">
  <link name="link_0"/> <link name="link_1"/> <link name="link_2"/> <link name="link_3"/> <link name="link_4"/>
  <link name="link_5"/> <link name="link_6"/> <link name="link_7"/> <link name="tool"/>
""" + "".join(
    f"""  <joint name="j{i + 1}" type="revolute"><parent link="link_{i}"/><child link="link_{i + 1}"/>
    <origin xyz="0 0 {z}" rpy="{rx} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-{lim}" upper="{lim}" effort="100" velocity="1.5"/></joint>
"""
    for i, (z, rx, lim) in enumerate(
        [(0.1575, 0, 2.967), (0.2025, 1.5708, 2.094), (0.2045, -1.5708, 2.967), (0.2155, 1.5708, 2.094),
         (0.1845, -1.5708, 2.967), (0.2155, 1.5708, 2.094), (0.081, -1.5708, 3.054)]
    )
) + """  <joint name="tool_joint" type="fixed"><parent link="link_7"/><child link="tool"/>
    <origin xyz="0 0 0.126"/></joint>
</robot>"""  # a KUKA iiwa 14-like arm from its published link offsets and joint limits


@pytest.mark.parametrize("method", METHODS)
def test_a_seven_dof_urdf_arm_never_leaves_its_limits_at_dt_005(method):
    """The issue's KUKA-class case (it raised "q is outside the limits" 11 s into a rollout at dt 0.03-0.05): library
    components only, goals out of reach, starts within 1e-3 rad of a limit, 12 s at dt 0.05: inside, finite.
    (Plain fixed steps of the same fabric: 6 of the 8 rows leave the limits or diverge, with every integrator.)
    Explicit Euler's rows stall where they start (measured: every step of every row makes its 256 proposals and is
    braked to rest, moving 2e-6 rad: Euler gains energy ~ (h w)^2 per step on the stiff barrier mode, so the energy
    test takes only tiny steps), so it runs 2 s: the 12 s took 324 s of CI and showed nothing more."""
    robot = chain_from_urdf(IIWA_URDF, end_link="tool")
    tcp = Robot(robot, "tool").end_effector()
    goal_map = GoalOffset() @ tcp
    leaf, forcing = attractor(goal_map, k=10.0)
    fabric = tf.Fabric([BaseInertia(), JointLimits(robot.lower, robot.upper), leaf], [forcing],
                       tf.Damping(minimum=0.01, map=goal_map), tf.SpeedControl()).double()
    g = torch.Generator().manual_seed(3)
    B = 8
    q = (2 * torch.rand(B, 7, generator=g, dtype=D) - 1) * robot.upper * 0.8
    q[:, 3] = robot.upper[3] - 1e-3  # the elbow at its limit
    goal = 2.0 * torch.nn.functional.normalize(torch.randn(B, 3, generator=g, dtype=D), dim=-1)  # 2 m: out of reach
    steps = 40 if method == "euler" else 240
    qs, qds = tf.rollout(fabric, q, torch.zeros_like(q), 0.05, steps, method, goal=goal)
    assert bool(torch.isfinite(qs).all() and torch.isfinite(qds).all())
    assert bool(((qs > robot.lower) & (qs < robot.upper)).all())


def test_a_state_that_overflows_float32_raises_instead_of_returning_nan():
    """|qd| = 1e17 is finite in float32, but the fabric's terms overflow: a clear error, not a NaN qdd."""
    goal_map = GoalOffset()
    leaf, forcing = attractor(goal_map)
    fabric = tf.Fabric([BaseInertia(), JointLimits([-1, -1], [1, 1]), leaf], [forcing], tf.Damping(map=goal_map),
                       tf.SpeedControl())
    q, qd, goal = torch.zeros(2, 2), torch.tensor([[1e17, 0.0], [1.0, 1.0]]), torch.zeros(2, 2)
    with pytest.raises(ValueError, match=r"qdd is not finite at batch entries \[0\].*float32"):
        fabric(q, qd, goal=goal)
    with pytest.raises(ValueError, match="qdd is not finite"):
        tf.step(fabric, q, qd, 0.05, goal=goal)
    assert bool(torch.isfinite(fabric(q[1:], qd[1:], goal=goal[1:])).all())
