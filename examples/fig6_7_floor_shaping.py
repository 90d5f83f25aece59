"""Figs. 6-7 of the paper (Sec. 10.5): shaping the end effector's path with a floor-lifting and a gated goal
geometry, a 3-dof planar arm reaching 5 random goals on the floor.

The fabric: base inertia, joint-limit barriers, redundancy resolution toward the ready configuration
(eq. 161-163), a floor barrier on the end effector (eq. 132-135 on its height), floor lifting on it
(xdd = gain |xd|^2 n, G = lam exp(-h / sigma) I, eq. 164-166), the gated goal geometry
(xdd = |xd|^2 (x_g - x), G = lam exp(-s^2 / (2 sigma^2)) I, eq. 167-169), the attractor on the end
effector (forcing and priority, eq. 123-125), damping and speed control. The arm stands on the floor
y = 0 at the origin; each goal starts from the final state of the previous one (the first from the ready
configuration, at rest). The end effector lifts off the floor, travels above it and descends onto the
goal from above.

    python examples/fig6_7_floor_shaping.py --out outputs/

writes ``fig7_floor_shaping.png`` (one panel per goal) and prints per goal the final end-effector error,
the lowest and the highest end-effector height on the way, and the smallest joint-limit margin.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import (
    BaseInertia,
    FloorAvoidance,
    FloorLifting,
    GoalOffset,
    GoalShaping,
    JointLimits,
    RedundancyResolution,
    attractor,
)
from torchfabrics.robots import PlanarArm

LENGTHS = (1.0, 1.0, 1.0)
LOWER, UPPER = (0.15, -2.6, -2.6), (torch.pi - 0.15, 2.6, 2.6)  # rad: the first link stays above the floor
READY = (1.9, -1.0, -1.0)  # rad: elbow up, the hand forward and 1.63 above the floor
# floor lifting and gated goal geometry (the paper gives no values). gain 3 (paper: 1) bends the hand's path up
# with radius 1/3: with gain 1 the attractor, which pulls along the floor, wins on these short (< 1.6) trips
FLOOR = dict(lam=5.0, sigma=0.3, gain=3.0)
GATE = dict(lam=2.0, sigma=0.3)
# 5 goals on top of small objects (0.05 high) lying on the floor, alternately near and far in front of the arm
GOALS, GOAL_SEED, GOAL_HEIGHT, NEAR, FAR = 5, 0, 0.05, (0.9, 1.5), (1.9, 2.5)
DAMPING = dict(minimum=0.01, gain=6.5, rate=8.0, radius=0.4)  # eq. 118, 126 on the hand's goal distance
SPEED = 4.0  # speed control target (joint space, rad/s)
ATTRACTOR = dict(k=5.0, a=10.0, m_hi=2.0, m_lo=0.3, a_m=0.75)  # eq. 124-125 (Sec. 10.3.1 values)
DT, GOAL_DURATION = 0.01, 8.0  # RK4 step and time per goal (s)


def arm() -> PlanarArm:
    return PlanarArm(LENGTHS, LOWER, UPPER)


def random_goals(count: int = GOALS, seed: int = GOAL_SEED) -> Tensor:
    """(count, 2) goals at height GOAL_HEIGHT in front of the arm, alternately near (NEAR) and far (FAR) in x."""
    u = torch.rand(count, dtype=torch.float64, generator=torch.Generator().manual_seed(seed))
    near = torch.arange(count) % 2 == 0
    x = torch.where(near, NEAR[0] + (NEAR[1] - NEAR[0]) * u, FAR[0] + (FAR[1] - FAR[0]) * u)
    return torch.stack([x, torch.full_like(x, GOAL_HEIGHT)], -1)


def shaping_fabric(robot: PlanarArm) -> tf.Fabric:
    """The behaviour-shaping fabric; per-call input ``goal`` (B, 2)."""
    hand = robot.end_effector()
    goal_map = GoalOffset() @ hand
    att_leaf, att_force = attractor(goal_map, **ATTRACTOR)
    leaves = [
        BaseInertia(scale=1.0),
        JointLimits(robot.lower, robot.upper, lam=0.25, metric="paper", rest=None),  # the paper's barrier
        RedundancyResolution(READY, lam=1.0),
        FloorAvoidance(hand, metric="paper", rest=None),  # a barrier (the paper's): the hand never crosses the floor
        FloorLifting(hand, **FLOOR),
        GoalShaping(hand, **GATE),
        att_leaf,
    ]
    return tf.Fabric(leaves, [att_force], tf.Damping(map=goal_map, **DAMPING), tf.SpeedControl(speed=SPEED))


def compute(goals: Tensor | None = None, duration: float = GOAL_DURATION, dt: float = DT) -> dict:
    """{"q": [(T+1, 3)] per goal, "ee": [(T+1, 2)] per goal, "goals": (G, 2)}."""
    goals = random_goals() if goals is None else goals
    robot, steps = arm(), round(duration / dt)
    fabric, hand = shaping_fabric(robot), robot.end_effector()
    q, qd = torch.tensor([READY], dtype=torch.float64), torch.zeros(1, 3, dtype=torch.float64)
    qs_all, ee_all = [], []
    with torch.no_grad():
        for goal in goals:
            qs, qds = tf.rollout(fabric, q, qd, dt, steps, method="rk4", goal=goal[None])
            q, qd = qs[:, -1], qds[:, -1]
            qs_all.append(qs[0])
            ee_all.append(hand(qs[0]))
    return {"q": qs_all, "ee": ee_all, "goals": goals}


def summary(results: dict) -> dict:
    """Per-goal lists: final error, lowest and highest end-effector height, smallest joint-limit margin."""
    lower, upper = torch.tensor(LOWER, dtype=torch.float64), torch.tensor(UPPER, dtype=torch.float64)
    ee, goals = results["ee"], results["goals"]
    return {
        "error": [float((e[-1] - g).norm()) for e, g in zip(ee, goals, strict=True)],
        "lowest": [float(e[:, 1].min()) for e in ee],
        "highest": [float(e[:, 1].max()) for e in ee],
        "limit_margin": [float(torch.minimum(upper - q, q - lower).min()) for q in results["q"]],
    }


def plot(results: dict, path: Path) -> None:
    """One panel per goal: the arm (light to dark along the way), the hand's path and the goals (Fig. 7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from fig4_5_planar_reaching import draw_arm

    robot, goals = arm(), results["goals"]
    fig, axes = plt.subplots(len(goals), 1, figsize=(4.4, 1.75 * len(goals)))
    for i, (ax, goal) in enumerate(zip(axes, goals, strict=True)):
        qs, ee = results["q"][i], results["ee"][i]
        ax.axhline(0.0, color="0.3", lw=1.5)
        draw_arm(ax, robot, qs, "tab:green")
        ax.plot(ee[:, 0], ee[:, 1], color="0.3", lw=0.9)
        ax.plot(goals[:, 0], goals[:, 1], "k*", ms=5, alpha=0.3)
        ax.plot(goal[0], goal[1], "k*", ms=9)
        ax.set(xlim=(-0.6, 3.1), ylim=(-0.15, 2.0), xticks=[], yticks=[], aspect="equal")
        ax.set_title(f"goal {i + 1}", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=60)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs"), help="folder for the PNG (default: outputs/)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # small batched linear algebra stalls with 2 threads on a loaded 2-core box
    results = compute()
    numbers = summary(results)
    for key, values in numbers.items():
        print(f"{key:>12}: " + " ".join(f"{v:.3g}" for v in values))
    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, args.out / "fig7_floor_shaping.png")
    return numbers


if __name__ == "__main__":
    main()
