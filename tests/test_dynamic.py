"""Dynamic fabrics (Spahn et al., "Dynamic Optimization Fabrics", T-RO 2023): leaves relative to moving goals and
obstacles (``torchfabrics.fabric``), the safe step with moving inputs (``torchfabrics.integrate``). Energy conservation
relative to a moving goal (Prop. IV.4), convergence to a moving goal (Lemma IV.11), a robot at rest that moves away
from an obstacle coming at it, overrun rows, and rollouts that move their inputs. float64."""

from __future__ import annotations

import pytest
import torch

import torchfabrics as tf
from torchfabrics.components import (
    AttractorGeometry,
    BaseInertia,
    Goal,
    GoalOffset,
    JointLimits,
    ObstacleAvoidance,
    Planes,
    Spheres,
    attractor,
)
from torchfabrics.integrate import Safety, evaluate, later, propose, safe_step
from torchfabrics.presets import PointMassFabric, ReachingFabric, point_mass_fabric, reaching_fabric
from torchfabrics.robots import load_panda

D = torch.float64
V = torch.tensor([[0.4, -0.3]], dtype=D)  # m/s: the moving frame's velocity
GOAL0 = torch.tensor([[2.0, 1.0]], dtype=D)


def relative_fabric(goal_map: GoalOffset, barrier: bool, forcing: bool = False, damping: float | None = None):
    """Every leaf on the goal offset x = q - goal(t): a base inertia there (Le = 1/2 |xd|^2, xd = qd - goal velocity),
    the attractor's metric leaf (Le = 1/2 w(x) |xd|^2) and the attractor geometry (a curved geometry with a switched
    metric); optionally a barrier against the input ``obstacles``, the attractor's potential and damping."""
    leaf, force = attractor(goal_map)
    leaves = [tf.Leaf(goal_map, tf.Euclidean()), leaf, AttractorGeometry(goal_map)]
    if barrier:
        leaves.append(ObstacleAvoidance(dim=2))
    damp = None if damping is None else tf.Damping(minimum=damping, gain=6.5, map=goal_map, rate=5.0, radius=0.15)
    return tf.Fabric(leaves, [force] if forcing else [], damp)


def energies(fabric, qs, qds, inputs: dict, dt: float):
    """FabricInfo.energy (He, the leaves' energies in their relative rates) and the barriers' share along a rollout
    (B, steps + 1), each state with the inputs at its time."""
    He, shares = [], []
    for k in range(qs.shape[1]):
        _, info = fabric(qs[:, k], qds[:, k], return_info=True, **later(inputs, k * dt))
        He.append(info.energy)
        shares.append(info.barrier_energies.sum(-1))
    return torch.stack(He, 1), torch.stack(shares, 1)


@pytest.mark.parametrize(("barrier", "bound"), [(False, 1e-10), (True, 5e-7)],
                         ids=["goal-relative", "with-a-static-barrier"])
def test_energy_is_conserved_relative_to_a_moving_goal(barrier, bound):
    """Spahn et al. Prop. IV.4: no forcing, no damping, no speed control (energized geometry only), the goal moving
    at 0.5 m/s. He = FabricInfo.energy = sum of the leaves' energies in their relative rates (1/2 |qd - v|^2 + 1/2
    w(x) |qd - v|^2 + the switched attractor-geometry metric's [+ the barrier's 1/2 g xd^2, approaching a static
    circle over the whole horizon: its share >= 28% of He at every state]) is conserved along the safe RK4 rollout:
    the drift over 0.8 s shrinks ~16x per halving of dt 0.04 -> 0.02 -> 0.01, the integrator's order (measured
    ratios 16.0, 16.0 without the barrier, 18.2, 17.1 with it), to below ``bound`` of He at dt = 0.01 (measured
    5.6e-12 and 1.1e-7 of He). He at the start is that of the same relative state with the goal standing still
    (1e-12), not that of the absolute velocity; the same start with the goal standing still is a different motion."""
    goal_map = GoalOffset()
    fabric = relative_fabric(goal_map, barrier)
    inputs = {"goal": Goal(GOAL0, V)}
    if barrier:
        inputs["obstacles"] = Spheres(torch.tensor([[[1.0, 0.0]]], dtype=D), torch.tensor([[0.5]], dtype=D))
    q0, qd0 = torch.tensor([[-0.5, 0.0]], dtype=D), V + torch.tensor([[1.0, 0.4]], dtype=D)
    drifts = []
    for dt in (0.04, 0.02, 0.01):
        qs, qds = tf.rollout(fabric, q0, qd0, dt, round(0.8 / dt), "rk4", **inputs)
        He, share = energies(fabric, qs, qds, inputs, dt)
        drifts.append(float((He - He[:, :1]).abs().max()))
        if barrier:
            assert float(share.min()) > 0.25 * float(He[0, 0])  # the barrier acts all along
    assert 13.0 <= drifts[0] / drifts[1] <= 19.0 and 13.0 <= drifts[1] / drifts[2] <= 19.0, drifts
    assert drifts[2] <= bound * float(He[0, 0]), drifts
    if not barrier:  # He is in the relative rates: that of the same relative state with the goal standing still
        _, info = fabric(q0, qd0 - V, return_info=True, goal=GOAL0)
        assert abs(float(info.energy[0]) - float(He[0, 0])) <= 1e-12
        _, info = fabric(q0, qd0, return_info=True, goal=GOAL0)
        assert abs(float(info.energy[0]) - float(He[0, 0])) > 0.1  # not in the absolute ones
    if not barrier:  # the goal's velocity matters: standing still it is another motion
        qs_still, _ = tf.rollout(fabric, q0, qd0, 0.01, 80, "rk4", goal=GOAL0)
        assert float((qs_still - qs).abs().max()) > 0.1


def test_a_goal_relative_fabric_moves_in_the_goals_frame_as_the_static_one():
    """Every leaf and the potential on the goal offset, forced and damped: with the goal moving at constant velocity
    V the motion relative to it, q(t) - goal(t) with qd - V, equals (1e-12) that of the same start relative to a goal
    that stands still (Galilean invariance: the safe RK4 steps see the same relative states). With a constant
    acceleration A on top (each leaf's curvature carries -A, the accelerating frame's fictitious force) the two agree
    to the integrator's error: RK4's stage predictor q + h qd / 2 misses the goal's A h^2 / 8, so the difference
    over 1.5 s shrinks 16x per halving of dt (measured 3.0e-7 at 0.05 s, 1.8e-8 at 0.025 s)."""
    goal_map = GoalOffset()
    fabric = relative_fabric(goal_map, barrier=False, forcing=True, damping=0.5)
    q0, w0 = torch.tensor([[-0.5, 0.3], [1.0, -2.0]], dtype=D), torch.tensor([[1.0, 0.4], [0.0, 0.0]], dtype=D)
    start, A = GOAL0.expand(2, 2), torch.tensor([[0.3, -0.6]], dtype=D)
    errors = []
    for dt in (0.05, 0.025):
        steps = round(1.5 / dt)
        t = (torch.arange(steps + 1, dtype=D) * dt)[None, :, None]
        qs_still, qds_still = tf.rollout(fabric, q0, w0, dt, steps, "rk4", goal=start)
        assert float((qs_still[:, -1] - qs_still[:, 0]).abs().max()) > 0.5  # it moved
        if dt == 0.05:
            qs, qds = tf.rollout(fabric, q0, w0 + V, dt, steps, "rk4", goal=Goal(start, V.expand(2, 2)))
            assert float((qs - V * t - qs_still).abs().max()) <= 1e-12
            assert float((qds - V - qds_still).abs().max()) <= 1e-12
        qs, qds = tf.rollout(fabric, q0, w0 + V, dt, steps, "rk4", goal=Goal(start, V.expand(2, 2), A.expand(2, 2)))
        errors.append(float((qs - V * t - 0.5 * A * t**2 - qs_still).abs().max()))
        assert float((qds - V - A * t - qds_still).abs().max()) <= 5 * errors[-1] + 1e-12
    assert errors[0] <= 6e-7 and 13.0 <= errors[0] / errors[1] <= 19.0, errors


@pytest.mark.parametrize(("acceleration", "horizon", "reach"), [(None, 12.0, 1e-10), ((0.1, -0.05), 6.0, 1e-4)],
                         ids=["constant-velocity", "constant-acceleration"])
def test_the_attractor_reaches_a_moving_goal(acceleration, horizon, reach):
    """Spahn et al. Lemma IV.11: the potential depends on q - goal(t) only and the damping is positive (0.5, 7 near
    the goal), so the robot converges to the moving goal: from rest 2.2 m from a goal moving at 0.5 m/s,
    |q - goal(t)| and the relative velocity |qd - goal velocity| are below 1e-10 after 12 s (measured 1.9e-13 and
    6.9e-13); with a constant acceleration (0.11 m/s^2) on top, below 1e-4 after 6 s (measured 1.3e-5 and 2.1e-5)
    while the goal has gone 5 m and reached 1.2 m/s."""
    goal_map = GoalOffset()
    fabric = relative_fabric(goal_map, barrier=False, forcing=True, damping=0.5)
    a = None if acceleration is None else torch.tensor([acceleration], dtype=D)
    goal = Goal(GOAL0, V, a)
    dt = 0.05
    steps = round(horizon / dt)
    qs, qds = tf.rollout(fabric, torch.zeros(1, 2, dtype=D), torch.zeros(1, 2, dtype=D), dt, steps, "rk4", goal=goal)
    end = goal.at(horizon)
    offset = float((qs[0, -1] - end.position[0]).norm())
    relative_speed = float((qds[0, -1] - end.velocity[0]).norm())
    assert offset <= reach and relative_speed <= reach, (offset, relative_speed)
    assert float((qs[0, 0] - GOAL0[0]).norm()) > 2.2
    mid = goal.at(horizon / 2)
    assert float((qs[0, steps // 2] - mid.position[0]).norm()) > 1e3 * offset  # converging, not starting there


# ---------------------------------------------------------------------------------------------------------------------
# a robot at rest and an obstacle coming at it (0.25 m/s)

SPEED = 0.25  # m/s


def told_still(fabric, q, qd, dt, steps, goal, start: Spheres, velocity, clearance):
    """Step with the obstacle advanced by the caller each step but given no velocity (the fabric sees a still
    obstacle that jumps): (the time it is entered or None, the smallest clearance before, the largest |q - q0|)."""
    q0, smallest, moved = q, float("inf"), 0.0
    for k in range(steps):
        now = Spheres(start.centers + velocity * k * dt, start.radii)
        gap = float(clearance(q, now))
        smallest = min(smallest, gap)
        if gap <= 0:
            return k * dt, smallest, moved
        q, qd = tf.step(fabric, q, qd, dt, goal=goal, obstacles=now)
        moved = max(moved, float((q - q0).abs().max()))
    return None, smallest, moved


def test_a_point_at_rest_at_its_goal_moves_away_from_an_approaching_circle():
    """The point-mass preset at rest at its goal; a circle (r 0.3) 0.7 m away comes at it at 0.25 m/s, 3 cm off
    axis, and passes on. Given the circle's velocity, the barrier sees the approach: over 6 s the point moves away
    (> 0.3 m; measured 0.47 - 4.9 m on recent versions of the library) and is never entered (smallest clearance
    > 1 cm; measured 1.8 - 2.9 cm). Told the circle stands still (its position advanced by the test each step, no
    velocity), the point does not move at all (a barrier at rest feels nothing: xd = 0) and is entered at t = 2.85 s
    (the circle's surface reaches the goal at 2.81 s)."""
    fabric = point_mass_fabric().double()
    q, qd, goal = torch.zeros(1, 2, dtype=D), torch.zeros(1, 2, dtype=D), torch.zeros(1, 2, dtype=D)
    start = Spheres(torch.tensor([[[1.0, 0.03]]], dtype=D), torch.tensor([[0.3]], dtype=D))
    velocity = torch.tensor([[[-SPEED, 0.0]]], dtype=D)
    dt, steps = 0.05, 120
    coming = Spheres(start.centers, start.radii, velocities=velocity)
    qs, _ = tf.rollout(fabric, q, qd, dt, steps, "rk4", goal=goal, obstacles=coming)
    t = (torch.arange(steps + 1, dtype=D) * dt)[:, None]
    clearance = (qs[0] - (start.centers[0] + velocity[0] * t)).norm(dim=-1) - 0.3
    assert float(clearance.min()) > 0.01, float(clearance.min())
    assert float(qs[0].norm(dim=-1).max()) > 0.3

    def gap(q, obstacles):
        return obstacles.signed_distance(q[:, None]).min()

    paper = point_mass_fabric(PointMassFabric(rest_barrier=None)).double()
    entered, smallest, moved = told_still(paper, q, qd, dt, steps, goal, start, velocity, gap)
    assert entered is not None and abs(entered - 2.85) < 1e-9 and moved == 0.0, (entered, smallest, moved)
    assert told_still(fabric, q, qd, dt, steps, goal, start, velocity, gap)[2] > 0.1


def test_a_panda_at_rest_at_its_goal_moves_away_from_an_approaching_sphere(panda):
    """The Panda's reaching fabric (activation 0.3 m) at rest at ready, its goal its own TCP; a sphere (r 0.05)
    0.45 m beside the TCP comes at the hand at 0.25 m/s and passes through where the hand was. Given the sphere's
    velocity the arm moves away (the TCP by > 5 cm; measured 11 - 50 cm on recent versions of the library) and no
    collision sphere is ever entered over 3.6 s (smallest clearance > 2 mm; measured 5.8 - 7.3 mm; the safe steps
    never report an overrun). Told the sphere stands still (advanced by the test each step), with the paper's
    barriers alone (``rest=None``) the arm does not move at all and is entered at t = 1.2 s; the default rest
    potential moves it (the TCP by > 5 cm; measured 39 cm)."""
    robot, fabric = panda
    points, radii = robot.collision_points(), robot.sphere_radii
    q, qd = robot.ready[None].clone(), torch.zeros(1, 7, dtype=D)
    goal = robot.end_effector()(q).view(1, 3)
    start = Spheres(goal[:, None] + torch.tensor([[[0.0, 0.45, 0.02]]], dtype=D), torch.tensor([[0.05]], dtype=D))
    velocity = torch.tensor([[[0.0, -SPEED, 0.0]]], dtype=D)
    dt, steps = 0.05, 72

    def gap(q, obstacles):  # (B,) the smallest surface distance of the arm's spheres to the sphere (m)
        return obstacles.signed_distance(points(q).view(q.shape[0], -1, 3), radii).flatten(1).amin(-1)

    coming = {"goal": goal, "obstacles": Spheres(start.centers, start.radii, velocities=velocity)}
    smallest, tcp, first, overrun = float("inf"), 0.0, None, False
    for k in range(steps):
        q, qd, first, report = safe_step(fabric, q, qd, dt, first=first, **later(coming, k * dt))
        smallest = min(smallest, float(gap(q, later(coming, (k + 1) * dt)["obstacles"])))
        tcp = max(tcp, float((robot.end_effector()(q).view(1, 3) - goal).norm()))
        overrun = overrun or bool(report.overrun.any())
    assert smallest > 0.002 and tcp > 0.05 and not overrun, (smallest, tcp)
    still = (robot.ready[None].clone(), torch.zeros(1, 7, dtype=D), dt, steps, goal, start, velocity, gap)
    entered, _, moved = told_still(reaching_fabric(robot, ReachingFabric(rest_barrier=None)).double(), *still)
    assert entered is not None and abs(entered - 1.2) < 1e-9 and moved == 0.0, (entered, moved)
    assert told_still(fabric, *still)[2] > 0.05


def test_with_moving_inputs_a_proposal_is_speed_limited_by_one_factor():
    """With moving inputs a speed-controlled fabric's proposal whose |qd'| would rise above max(|qd|, speed_cap x the
    speed target) is scaled back, displacement and velocity by one factor, onto that bound (to 1e-12); below it the
    proposal is the integrator's. The point-mass preset at rest, a circle coming at it at 2 m/s."""
    fabric = point_mass_fabric().double()
    q, qd = torch.tensor([[0.0, 0.0], [0.0, 0.0]], dtype=D), torch.tensor([[0.0, 0.0], [0.3, 0.0]], dtype=D)
    circle = Spheres(torch.tensor([[[0.5, 0.02]]], dtype=D).expand(2, 1, 2), torch.tensor([[0.3], [0.3]], dtype=D),
                     velocities=torch.tensor([[[-2.0, 0.0]]], dtype=D).expand(2, 1, 2))
    inputs = {"goal": q.clone(), "obstacles": circle}
    start = evaluate(fabric, q, qd, inputs)
    h = torch.full((2,), 0.05, dtype=D)
    free = propose(fabric, q, qd, h, "semi_implicit", start, inputs, Safety(speed_cap=1e12))
    cap = 0.01 * float(fabric.speed.speed)
    limited = propose(fabric, q, qd, h, "semi_implicit", start, inputs, Safety(speed_cap=0.01))
    bound = torch.clamp(qd.norm(dim=-1), min=cap)
    assert bool((free.qd.norm(dim=-1) > bound).all())  # the limit acts on both rows (row 1: |qd| = 0.3 > cap)
    scale = bound / free.qd.norm(dim=-1)
    torch.testing.assert_close(limited.qd, scale[:, None] * free.qd, rtol=1e-12, atol=0)
    torch.testing.assert_close(limited.q, q + scale[:, None] * (free.q - q), rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(limited.qd.norm(dim=-1), bound, rtol=1e-12, atol=0)
    loose = propose(fabric, q, qd, h, "semi_implicit", start, inputs, Safety(speed_cap=1e6))
    assert torch.equal(loose.q, free.q) and torch.equal(loose.qd, free.qd)


# three cases drawn by ``bench_scenes``' moving section (0.5 m/s, seed 1, cases 376 / 639 / 755), inputs rounded: the
# Panda at rest at q, a ball of radius r sent from direction u at one of its link spheres (index). Rejecting proposals
# above the speed cap, the arm stalled into the ball in the original three (256 proposals in one step)
DODGES = [([-0.1758, -0.6654, -0.0948, -2.1514, 0.0954, 1.4246, 1.0826], 22, [0.8381, 0.5342, 0.1106], 0.0979),
          ([-0.2103, -0.9442, -0.0871, -2.1556, -0.1234, 1.3246, 0.6958], 28, [-0.1266, -0.7845, 0.6071], 0.0511),
          ([0.2856, -0.4855, -0.2244, -2.4788, 0.2303, 1.8238, 1.0825], 22, [-0.1270, 0.0583, -0.9902], 0.0594)]


def test_a_panda_dodges_a_ball_at_half_a_metre_per_second_in_a_few_proposals_per_step(panda):
    """The three ``DODGES`` and 3 more near each (q moved by 1e-3 rad, seeded): the ball comes at 0.5 m/s until it
    stops where the sphere was. Over 1.6 s of safe steps no row stalls or is overrun, no sphere of the arm is entered
    and no step takes more than 32 proposals (measured: at most 11 on 30 such rows; rejecting proposals above the cap
    instead, 43 here, and on those 30 rows up to 256, one of them stalling into the ball)."""
    robot, fabric = panda
    points, radii = robot.collision_points(), robot.sphere_radii
    copies = 4
    q = torch.tensor([c[0] for c in DODGES], dtype=D).repeat_interleave(copies, 0)
    nudge = 1e-3 * torch.randn(q.shape, generator=torch.Generator().manual_seed(0), dtype=D)
    q = q + nudge * (torch.arange(len(q)) % copies != 0)[:, None]
    target = torch.tensor([c[1] for c in DODGES]).repeat_interleave(copies)
    u = torch.nn.functional.normalize(torch.tensor([c[2] for c in DODGES], dtype=D), dim=-1).repeat_interleave(
        copies, 0)
    r = torch.tensor([c[3] for c in DODGES], dtype=D).repeat_interleave(copies)
    B, speed, dt = len(q), 0.5, 0.05
    stop = torch.ceil((radii[target] + r + 0.6) / speed / dt) * dt  # a step's end
    start = points(q).view(B, -1, 3)[torch.arange(B), target] + u * (speed * stop)[:, None]
    goal, qd, first = robot.end_effector()(q).view(B, 3), torch.zeros_like(q), None
    for k in range(32):
        t = torch.tensor(k * dt, dtype=D)
        moving = torch.where((t < stop)[:, None], -u * speed, 0.0)
        ball = Spheres((start - u * speed * torch.clamp(t, max=stop)[:, None])[:, None], r[:, None],
                       velocities=moving[:, None])
        q, qd, first, report = safe_step(fabric, q, qd, dt, "semi_implicit", first=first, goal=goal, obstacles=ball)
        assert not bool((report.stalled | report.overrun).any()), k
        assert int((report.substeps + report.rejected).max()) <= 32, k
        after = start - u * speed * torch.clamp(t + dt, max=stop)[:, None]
        gap = (points(q).view(B, -1, 3) - after[:, None]).norm(dim=-1) - radii - r[:, None]
        assert float(gap.min()) > 0, (k, float(gap.min()))


@pytest.fixture(scope="module")
def panda():
    robot = load_panda()
    return robot, reaching_fabric(robot).double()


def test_a_robot_at_rest_feels_an_approaching_obstacle_continuously_at_the_activation_distance(panda):
    """A robot at rest (qd = 0) at its goal, a sphere (r 0.05) approaching at 0.25 m/s, activation distance
    a = 0.3 m: as the sphere's surface distance d tends to a from below, qdd tends to 0, its value at and beyond a:
    the vector field is continuous across the activation distance (the switch is C^2: |qdd| falls like (a - d)^3,
    1000x from a - d = 1 cm to 1 mm; measured 2.0e-5 -> 1.9e-8 m/s^2 for the point mass, 3.3e-4 -> 3.5e-7 rad/s^2
    for the Panda's reaching fabric (the moving obstacle's weight changes these on recent versions, not the ratio);
    < 1e-12 at d = a (rounding), exactly 0 beyond). Energizing the barrier's
    relative rate instead divides its power by a metric the switch takes to 0 (qdd ~ 1 / (a - d); measured on the
    committed version 951a8ad: 9.2 and 94 m/s^2 at 1 cm and 1 mm for the point mass)."""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    point = tf.Fabric([BaseInertia(), ObstacleAvoidance(dim=2, activation=0.3), leaf], [force],
                      tf.Damping(map=goal_map), tf.SpeedControl())
    robot, arm = panda
    q_arm = robot.ready[None]
    tcp = robot.end_effector()(q_arm).view(1, 3)
    cases = [(point, torch.zeros(1, 2, dtype=D), torch.zeros(1, 1, 2, dtype=D), torch.zeros(1, dtype=D),
              torch.tensor([[1.0, 0.0]], dtype=D), torch.zeros(1, 2, dtype=D)),
             (arm, q_arm, robot.collision_points()(q_arm).view(1, 32, 3), robot.sphere_radii,
              torch.tensor([[0.0, 1.0, 0.0]], dtype=D), tcp)]
    for fabric, q, y, r, direction, goal in cases:
        peak = []
        for h in (1e-2, 1e-3, 0.0, -1e-3):
            s = torch.tensor(0.5, dtype=D)  # the obstacle at goal + s direction, its surface a - h from the robot
            for _ in range(60):  # signed distances are 1-Lipschitz and grow ~1:1 along the ray: a fixed point
                ball = Spheres((goal + s * direction)[:, None], torch.tensor([[0.05]], dtype=D),
                               velocities=-SPEED * direction[:, None])
                s = s + (0.3 - h) - ball.signed_distance(y, r).min()
            assert abs(float(ball.signed_distance(y, r).min()) - (0.3 - h)) <= 1e-12
            qdd = fabric(q, torch.zeros_like(q), goal=goal, obstacles=ball)
            peak.append(float(qdd.abs().max()))
        assert peak[2] <= 1e-12 and peak[3] == 0.0, peak  # at a (to rounding) and beyond it: nothing
        assert peak[1] <= 1e-4 and peak[0] >= 100 * peak[1], peak


# ---------------------------------------------------------------------------------------------------------------------
# the safe step with moving obstacles: overrun rows


def box_point_fabric() -> tf.Fabric:
    """A point in the box [-1, 1]^2 (limit barriers), obstacle barriers, an attractor, damping, speed control."""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    return tf.Fabric([BaseInertia(), JointLimits([-1.0, -1.0], [1.0, 1.0]), ObstacleAvoidance(dim=2), leaf], [force],
                     tf.Damping(map=goal_map), tf.SpeedControl())


FAR = 1e3  # m: where a row's unused obstacle sits


def pinning_scene():
    """4 points at rest at their goals. Row 0: a circle (r 0.4) coming head-on at 1 m/s pins it against the limit
    x = -1 (no sideways force: the approach is symmetric about y = 0). Row 1: a wall (a plane, free side x <= 0) moving
    at 0.3 m/s pushes it into the limit x = -1. Row 2: a circle (r 0.2) passing 0.3 m beside it at 0.25 m/s. Row 3: a
    still circle 0.4 m away."""
    q = torch.tensor([[-0.5, 0.0], [-0.5, 0.0], [0.0, -0.5], [0.5, 0.5]], dtype=D)
    circles = Spheres(torch.tensor([[[1.0, 0.0]], [[0.0, FAR]], [[0.6, 0.0]], [[0.0, 0.0]]], dtype=D),
                      torch.tensor([[0.4], [0.1], [0.2], [0.3]], dtype=D),
                      velocities=torch.tensor([[[-1.0, 0.0]], [[0.0, 0.0]], [[-SPEED, 0.0]], [[0.0, 0.0]]], dtype=D))
    walls = Planes(torch.tensor([[[-1.0, 0.0]]], dtype=D).expand(4, 1, 2).clone(),
                   torch.tensor([[-FAR], [0.0], [-FAR], [-FAR]], dtype=D),
                   velocities=torch.tensor([[[0.0, 0.0]], [[-0.3, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]]], dtype=D))
    return q, {"goal": q.clone(), "obstacles": (circles, walls)}


def clearance(q: torch.Tensor, obstacles) -> torch.Tensor:
    """(B,) the smallest signed distance of the points q (B, 2) to every obstacle (m)."""
    return torch.cat([s.signed_distance(q[:, None]) for s in obstacles], -1).flatten(1).amin(-1)


def test_an_obstacle_that_pins_a_row_overruns_it_and_only_it():
    """80 safe steps of 0.05 s (``safe_step`` with the previous step's evaluation, as ``rollout`` does; the inputs
    moved to each step's start): nothing raises. The two pinned rows are overrun (measured: in the steps ending at
    t = 1.15 s and 1.95 - 3.35 s on recent versions of the library; bounded by when the circle's surface reaches the
    limit, 1.6 s, and the wall does, 3.33 s); at the first overrun ``step(..., return_report=True)`` from the same
    state gives the same report (and the other rows' states to 1e-9) without raising. While a row is overrun it is
    held at rest where it was (q unchanged, qd = 0). The other rows are never overrun and every state they return is
    outside every obstacle at its time (smallest clearance 0.30 m and 0.41 m, measured) and inside the limits; so is
    every state of the pinned rows before (0.5 - 1.7 cm, measured)."""
    fabric = box_point_fabric().double()
    q, inputs = pinning_scene()
    qd, first, dt = torch.zeros_like(q), None, 0.05
    overrun_at, held = [None] * 4, torch.zeros(4, dtype=torch.bool)
    for k in range(80):
        now = later(inputs, k * dt)
        q1, qd1, first1, report = safe_step(fabric, q, qd, dt, first=first, **now)
        if bool(report.overrun.any()) and not bool(held.any()):  # the step that overruns, from an interior start
            q2, qd2, report2 = tf.step(fabric, q, qd, dt, return_report=True, **now)
            assert torch.equal(report2.overrun, report.overrun)
            calm = ~report.overrun  # (where the overrun row stalls hangs on rejections at rounding level)
            assert float((q2 - q1)[calm].abs().max()) <= 1e-9 and float((qd2 - qd1)[calm].abs().max()) <= 1e-9
        end = clearance(q1, later(inputs, (k + 1) * dt)["obstacles"])
        fresh = report.overrun & held  # overrun at the start too: held
        assert torch.equal(q1[fresh], q[fresh]) and bool((qd1[report.overrun] == 0).all())
        for i in range(4):
            if bool(report.overrun[i]) and overrun_at[i] is None:
                overrun_at[i] = k
        ok = ~report.overrun
        assert bool((end[ok] > 0).all()) and bool((q1.abs()[ok] < 1).all()), (k, end)
        held = report.overrun.clone()
        q, qd, first = q1, qd1, first1
    assert overrun_at[0] is not None and overrun_at[1] is not None, overrun_at
    assert overrun_at[2] is None and overrun_at[3] is None, overrun_at
    assert 15 <= overrun_at[0] <= 32 and 30 <= overrun_at[1] <= 67, overrun_at  # pinned by 1.6 s and 3.33 s



def test_step_after_an_overrun_holds_the_row_instead_of_raising():
    """After a row has been overrun, the next ``step(..., return_report=True)`` holds it (overrun reported again,
    q unchanged, qd = 0) and steps the other rows, instead of raising for the whole batch."""
    fabric = box_point_fabric().double()
    q, inputs = pinning_scene()
    qd, first, dt, k = torch.zeros_like(q), None, 0.05, 0
    while True:
        q, qd, first, report = safe_step(fabric, q, qd, dt, first=first, **later(inputs, k * dt))
        k += 1
        if bool(report.overrun[0]):
            break
        assert k < 40
    q1, qd1, report = tf.step(fabric, q, qd, dt, return_report=True, **later(inputs, k * dt))
    assert bool(report.overrun[0]) and not bool(report.overrun[2:].any())
    assert torch.equal(q1[0], q[0]) and bool((qd1[0] == 0).all())


# ---------------------------------------------------------------------------------------------------------------------
# rollouts move their inputs


def test_later_moves_goals_and_obstacles_and_leaves_the_rest():
    """``later(inputs, dt)``: a ``Goal`` and every moving obstacle set in a tuple ``dt`` later (p + v t + a t^2 / 2,
    v + a t; to 1e-15), a (B,) tensor of times moving each row by its own; a still set and a plain goal tensor are the
    same objects; inputs with nothing moving are returned as they are."""
    p, v, a = (torch.tensor([[1.0, 2.0], [3.0, 4.0]], dtype=D), torch.tensor([[0.5, -1.0], [0.0, 2.0]], dtype=D),
               torch.tensor([[0.2, 0.1], [-0.4, 0.0]], dtype=D))
    goal = Goal(p, v, a)
    moving = Spheres(p[:, None], torch.ones(2, 1, dtype=D), velocities=v[:, None], accelerations=a[:, None])
    still = Spheres(p[:, None] + 5, torch.ones(2, 1, dtype=D))
    inputs = {"goal": goal, "obstacles": (moving, still), "target": p}
    for t in (0.3, torch.tensor([0.3, 1.7], dtype=D)):
        tt = torch.as_tensor(t, dtype=D).reshape(-1, 1) * torch.ones(2, 1, dtype=D)
        out = later(inputs, t)
        assert float((out["goal"].position - (p + v * tt + 0.5 * a * tt**2)).abs().max()) <= 1e-15
        assert float((out["goal"].velocity - (v + a * tt)).abs().max()) <= 1e-15
        assert float((out["obstacles"][0].centers[:, 0] - (p + v * tt + 0.5 * a * tt**2)).abs().max()) <= 1e-15
        assert out["obstacles"][1] is still and out["target"] is p
    static = {"goal": p, "obstacles": still}
    assert later(static, 0.5) is static


def test_rollout_moves_the_inputs_by_dt_every_step():
    """``rollout`` with a moving goal (velocity and acceleration) and moving obstacles equals stepping by hand with
    the inputs moved forward by dt after each step (``later`` of the previous step's inputs; to 1e-12: the times
    are summed differently); stepping with inputs that never move gives a different path (> 0.1 m apart)."""
    goal_map = GoalOffset()
    leaf, force = attractor(goal_map)
    fabric = tf.Fabric([BaseInertia(), leaf, ObstacleAvoidance(dim=2)], [force], tf.Damping(map=goal_map))
    q0 = torch.tensor([[0.0, 0.0], [-1.0, 0.5]], dtype=D)
    inputs = {"goal": Goal(torch.tensor([[1.5, 0.0], [0.0, 1.0]], dtype=D), torch.tensor([[0.0, 0.5], [0.4, 0.0]],
                                                                                          dtype=D),
                           torch.tensor([[0.1, 0.0], [0.0, -0.1]], dtype=D)),
              "obstacles": Spheres(torch.tensor([[[0.8, -0.8]], [[-1.0, -1.0]]], dtype=D),
                                   torch.full((2, 1), 0.2, dtype=D),
                                   velocities=torch.tensor([[[0.0, 0.3]], [[0.1, 0.3]]], dtype=D))}
    dt, steps = 0.05, 40
    qs, qds = tf.rollout(fabric, q0, torch.zeros_like(q0), dt, steps, "rk4", **inputs)
    q, qd, now = q0, torch.zeros_like(q0), inputs
    frozen_q, frozen_qd = q0, torch.zeros_like(q0)
    for k in range(steps):
        q, qd = tf.step(fabric, q, qd, dt, "rk4", **now)
        now = later(now, dt)
        assert float((q - qs[:, k + 1]).abs().max()) <= 1e-12 and float((qd - qds[:, k + 1]).abs().max()) <= 1e-12
        frozen_q, frozen_qd = tf.step(fabric, frozen_q, frozen_qd, dt, "rk4", **inputs)
    assert float((frozen_q - qs[:, -1]).abs().max()) > 0.1


def test_inputs_that_move_at_zero_velocity_change_nothing(panda):
    """The dynamic path with nothing actually moving (a ``Goal`` and spheres with zero velocities and accelerations)
    gives the static qdd and FabricInfo (1e-12 relative) on the Panda's reaching fabric: the relative velocity it
    energizes and damps is qd itself."""
    robot, fabric = panda
    g = torch.Generator().manual_seed(7)
    q = robot.ready + 0.2 * torch.randn(3, 7, generator=g, dtype=D)
    qd = 0.5 * torch.randn(3, 7, generator=g, dtype=D)
    goal = torch.tensor([[0.4, 0.2, 0.4]], dtype=D).expand(3, 3)
    centers = robot.end_effector()(q).view(3, 1, 3) + torch.tensor([[[0.0, 0.15, 0.1]]], dtype=D)
    still = Spheres(centers, torch.full((3, 1), 0.05, dtype=D))
    zero = torch.zeros(3, 1, 3, dtype=D)
    stopped = Spheres(centers, still.radii, velocities=zero, accelerations=zero)
    a, info_a = fabric(q, qd, return_info=True, goal=goal, obstacles=still)
    b, info_b = fabric(q, qd, return_info=True, goal=Goal(goal, torch.zeros_like(goal)), obstacles=stopped)
    assert float(info_a.barrier_energies[:, 14:15].abs().max()) > 0  # the sphere is near: its barrier acts
    scale = float(a.abs().max())
    assert float((a - b).abs().max()) <= 1e-12 * scale
    for name in ("energy", "alpha_le", "alpha_ex", "beta", "h"):
        x, y = getattr(info_a, name), getattr(info_b, name)
        assert float((x - y).abs().max()) <= 1e-12 * max(1.0, float(x.abs().max())), name
