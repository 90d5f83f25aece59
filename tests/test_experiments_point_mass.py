"""Fig. 3 (Sec. 10.3): the five layered point-mass fabrics. Every optimized row brings all 14 particles to
rest at the goal; no particle ever crosses a limit or enters the obstacle (checked at every RK4 step); the
baseline's nominal paths are straight lines."""

import pytest
import torch
from random_fabrics import load_example

import torchfabrics as tf

fig3 = load_example("fig3_point_mass_layers")
D = torch.float64
GOAL = torch.tensor(fig3.GOAL, dtype=D)


@pytest.fixture(scope="module")
def results():
    return fig3.compute(dt=0.02)  # 10 rollouts of 800 RK4 steps: twice the figure's dt, half its CI time


def test_baseline_nominal_paths_are_straight_lines_at_constant_speed():
    """Flat geometry (base inertia + the attractor's metric, both flat): q(t) = q0 + t qd0 exactly. The
    energized unforced fabric (energy includes the attractor metric, so its speed varies) keeps the lines."""
    q, qd = fig3.initial_state()
    nominal, _ = fig3.fabrics()["baseline"]
    goal = GOAL.expand(14, 2)
    qs, _ = tf.rollout(fig3.path_accel(nominal), q, qd, 0.01, 200, goal=goal)
    t = 0.01 * torch.arange(201, dtype=D)
    assert torch.allclose(qs, q[:, None] + t[:, None] * qd[:, None], atol=1e-12)
    qe, qde = tf.rollout(nominal, q, qd, 0.01, 400, goal=goal)  # energized
    offset = qe - q[:, None]  # (B, T, 2)
    cross = offset[..., 0] * qd[:, None, 1] - offset[..., 1] * qd[:, None, 0]  # distance off the line * |qd0|
    assert float(cross.abs().max()) < 1e-12
    speed = qde.norm(dim=-1)
    assert float(speed.max() - speed.min()) > 0.05  # the speed does change (energy 1/2 (1 + w(x)) |qd|^2)


@pytest.mark.slow
def test_every_optimized_row_reaches_the_goal_and_comes_to_rest(results):
    for name in fig3.ROWS:
        qs, qds = results[name]["optimized"]
        distance, speed = (qs[:, -1] - GOAL).norm(dim=-1), qds[:, -1].norm(dim=-1)
        assert float(distance.max()) < 1e-4, name  # measured <= 7.3e-6 (vortices), 0 (no vortices)
        assert float(speed.max()) < 1e-3, name  # measured <= 9.3e-5


@pytest.mark.slow
def test_no_particle_crosses_a_limit_or_enters_the_obstacle(results):
    center, radius = torch.tensor(fig3.OBSTACLE[0], dtype=D), fig3.OBSTACLE[1]
    for i, name in enumerate(fig3.ROWS):
        for column in ("nominal", "optimized"):
            qs = results[name][column][0]  # (B, T + 1, 2), every RK4 step
            if i >= 1:  # limits from row 2 on
                assert float((fig3.LIMIT - qs.abs()).min()) > 0.02, (name, column)  # measured >= 0.0547
            if i >= 2:  # the obstacle from row 3 on
                clearance = (qs - center).norm(dim=-1) - radius
                assert float(clearance.min()) > 0.02, (name, column)  # measured >= 0.0977


@pytest.mark.slow
def test_some_nominal_particle_heads_into_the_obstacle(results):
    """The obstacle is placed in the way: in the limits row (no obstacle yet) a nominal path crosses the
    unit circle; with the obstacle, none does."""
    qs = results["limits"]["nominal"][0]
    assert float(qs.norm(dim=-1).min()) < 0.5  # measured 0.10 (the particle launched at 237.9 degrees)
