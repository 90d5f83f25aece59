"""Figs. 4-7 (Sec. 10.4-10.5): the 3-dof planar arm reaching 5 goals in sequence, with and without
redundancy resolution, and with the floor-lifting / gated-goal behaviour shaping."""

import pytest
import torch
from random_fabrics import load_example

reaching = load_example("fig4_5_planar_reaching")
shaping = load_example("fig6_7_floor_shaping")


@pytest.fixture(scope="module")
def reached():
    return reaching.summary(reaching.compute())  # 2 x 5 goals x 500 RK4 steps


@pytest.fixture(scope="module")
def shaped():
    return shaping.summary(shaping.compute())  # 5 goals x 800 RK4 steps


@pytest.mark.slow
def test_every_goal_is_reached_and_no_joint_limit_is_crossed(reached):
    for name in ("with", "without"):
        assert max(reached[name]["error"]) < 1e-3, name  # measured <= 3.6e-4 after 5 s per goal (arm reach: 3)
        assert min(reached[name]["limit_margin"]) > 0.1, name  # measured >= 0.386 rad


@pytest.mark.slow
def test_redundancy_resolution_keeps_the_arm_closer_to_its_ready_configuration(reached):
    """|q_final - q0| per goal, measured: with 1.67 1.13 1.42 1.61 2.04, without 1.68 1.26 1.63 1.89 2.30."""
    with_rr, without = torch.tensor(reached["with"]["posture"]), torch.tensor(reached["without"]["posture"])
    assert bool((with_rr < without).all())
    assert float(without.mean() - with_rr.mean()) > 0.1  # measured 1.75 - 1.57 = 0.18


@pytest.mark.slow
def test_floor_shaping_reaches_every_goal_from_above_without_touching_the_floor(shaped):
    assert max(shaped["error"]) < 0.01  # measured <= 5.3e-3 after 8 s per goal
    assert min(shaped["lowest"]) > 0.04  # the floor is at 0, the goals at 0.05; measured >= 0.0489
    assert min(shaped["limit_margin"]) > 0.1  # measured >= 0.32 rad
    # goals 2-5 start on the previous goal (0.05 above the floor): the hand lifts en route
    assert min(shaped["highest"][1:]) > 0.2  # measured 0.26 0.41 0.72 0.41
