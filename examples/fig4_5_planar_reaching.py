"""Figs. 4-5 of the paper (Sec. 10.4): a 3-dof planar arm reaching 5 random goals in sequence, with and
without redundancy resolution.

The fabric: base inertia, joint-limit barriers (eq. 130-135), the attractor on the end effector (forcing
and priority, eq. 123-125), the attractor geometry (eq. 153-156), damping switched by the goal distance and
speed control; optionally the redundancy resolution geometry toward the ready configuration (eq. 161-163).
Each goal starts from the final state of the previous one; the first from an awkward configuration with the
hand where the ready configuration puts it (1.2 rad along the null space), at rest. With redundancy
resolution the arm works its way back toward the ready configuration while reaching.

    python examples/fig4_5_planar_reaching.py --out outputs/

writes ``fig5_planar_reaching.png`` (one row per goal, left with, right without redundancy resolution) and
prints per goal the final end-effector error, the final distance |q - q0| to the ready configuration and
the smallest joint-limit margin.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import (
    AttractorGeometry,
    BaseInertia,
    GoalOffset,
    JointLimits,
    RedundancyResolution,
    attractor,
)
from torchfabrics.robots import PlanarArm

LENGTHS = (1.0, 1.0, 1.0)
LOWER, UPPER = (-0.5 * torch.pi, -2.6, -2.6), (1.5 * torch.pi, 2.6, 2.6)  # rad
READY = (1.9, -1.0, -1.0)  # rad: elbow up, the hand forward
START = (2.286, -1.803, -0.197)  # rad: READY - 1.2 n (n: the unit null-space direction at READY), same hand
GOALS, GOAL_SEED = 5, 3  # goals uniform in the annulus 1 <= r <= 2.6 above the base (0 <= angle <= pi)
REDUNDANCY_LAM = 1.0  # priority of the posture geometry (the paper gives no value)
BASE_INERTIA = 1.0  # joint-space base inertia (Sec. 10.3.2)
# eq. 118, 126 on the end-effector goal distance; the switch is sharper and closer (rate 4, radius 0.75) than the
# point mass's (0.5, 1.5): with 1 m links the gentle switch damps the whole reach and the arm crawls
DAMPING = dict(minimum=0.01, gain=6.5, rate=4.0, radius=0.75)
DT, GOAL_DURATION = 0.01, 5.0  # RK4 step and time per goal (s)


def arm() -> PlanarArm:
    return PlanarArm(LENGTHS, LOWER, UPPER)


def random_goals(count: int = GOALS, seed: int = GOAL_SEED) -> Tensor:
    """(count, 2) goals, uniform by area in the annulus 1 <= r <= 2.6, 0 <= angle <= pi."""
    u = torch.rand(count, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(seed))
    r = torch.sqrt(1.0 + (2.6**2 - 1.0) * u[:, 0])
    return torch.stack([r * torch.cos(torch.pi * u[:, 1]), r * torch.sin(torch.pi * u[:, 1])], -1)


def reaching_fabric(robot: PlanarArm, redundancy: bool) -> tf.Fabric:
    """The reaching fabric; per-call input ``goal`` (B, 2)."""
    goal_map = GoalOffset() @ robot.end_effector()
    att_leaf, att_force = attractor(goal_map, k=5.0, a=10.0, m_hi=2.0, m_lo=0.3, a_m=0.75)
    leaves = [
        BaseInertia(scale=BASE_INERTIA),
        JointLimits(robot.lower, robot.upper, lam=0.25, metric="paper", rest=None),  # the paper's barrier
        att_leaf,
        AttractorGeometry(goal_map, gain=7.0, m_hi=1.0, m_lo=0.0, rate=25.0, radius=5.0, k=1.0, a=1.0),
    ]
    if redundancy:
        leaves.append(RedundancyResolution(READY, lam=REDUNDANCY_LAM))
    return tf.Fabric(leaves, [att_force], tf.Damping(map=goal_map, **DAMPING), tf.SpeedControl(speed=2.0))


def compute(goals: Tensor | None = None, duration: float = GOAL_DURATION, dt: float = DT) -> dict:
    """{"with" | "without": {"q": [(T+1, 3)] per goal, "ee": [(T+1, 2)] per goal, "goals": (G, 2)}}."""
    goals = random_goals() if goals is None else goals
    robot, steps = arm(), round(duration / dt)
    ee = robot.end_effector()
    out = {}
    with torch.no_grad():
        for name, redundancy in (("with", True), ("without", False)):
            fabric = reaching_fabric(robot, redundancy)
            q, qd = torch.tensor([START], dtype=torch.float64), torch.zeros(1, 3, dtype=torch.float64)
            qs_all, ee_all = [], []
            for goal in goals:
                qs, qds = tf.rollout(fabric, q, qd, dt, steps, method="rk4", goal=goal[None])
                q, qd = qs[:, -1], qds[:, -1]
                qs_all.append(qs[0])
                ee_all.append(ee(qs[0]))
            out[name] = {"q": qs_all, "ee": ee_all, "goals": goals}
    return out


def summary(results: dict) -> dict:
    """{name: per-goal lists of final error, final |q - q0| and the smallest limit margin on the way}."""
    ready, lower, upper = (torch.tensor(v, dtype=torch.float64) for v in (READY, LOWER, UPPER))
    out = {}
    for name, r in results.items():
        out[name] = {
            "error": [float((e[-1] - g).norm()) for e, g in zip(r["ee"], r["goals"], strict=True)],
            "posture": [float((q[-1] - ready).norm()) for q in r["q"]],
            "limit_margin": [float(torch.minimum(upper - q, q - lower).min()) for q in r["q"]],
        }
    return out


def draw_arm(ax, robot: PlanarArm, qs: Tensor, color: str, frames: int = 8) -> None:
    """The arm at ``frames`` instants of the trajectory qs (T, n), light (start) to dark (end)."""
    joints = robot.points(range(robot.n), robot.lengths.tolist())  # tips of every link
    instants = torch.linspace(0, qs.shape[0] - 1, frames).long().tolist()
    for k, alpha in zip(instants, torch.linspace(0.15, 1.0, frames).tolist(), strict=True):
        p = torch.cat([torch.zeros(1, 2, dtype=qs.dtype), joints(qs[k : k + 1]).view(-1, 2)])  # (n + 1, 2)
        ax.plot(p[:, 0], p[:, 1], "-o", color=color, alpha=alpha, lw=1.5, ms=2)
    ax.plot(*robot.base, "ks", ms=4)  # the base joint


def plot(results: dict, path: Path) -> None:
    """One row per goal; columns: with / without redundancy resolution (the paper's Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot, goals = arm(), results["with"]["goals"]
    fig, axes = plt.subplots(len(goals), 2, figsize=(6.0, 2.7 * len(goals)))
    for j, (name, color) in enumerate((("with", "tab:blue"), ("without", "tab:red"))):
        for i, goal in enumerate(goals):
            ax = axes[i, j]
            draw_arm(ax, robot, results[name]["q"][i], color)
            ee = results[name]["ee"][i]
            ax.plot(ee[:, 0], ee[:, 1], color="0.4", lw=0.8)
            ax.plot(goals[: i + 1, 0], goals[: i + 1, 1], "k*", ms=5, alpha=0.3)
            ax.plot(goal[0], goal[1], "k*", ms=8)
            ax.set(xlim=(-3.1, 3.1), ylim=(-1.3, 3.1), xticks=[], yticks=[], aspect="equal")
            ax.set_title(f"goal {i + 1}, {name} redundancy resolution", fontsize=7)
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
    for name, row in numbers.items():
        for key, values in row.items():
            print(f"{name:>7} redundancy resolution, {key:>12}: " + " ".join(f"{v:.3g}" for v in values))
    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, args.out / "fig5_planar_reaching.png")
    return numbers


if __name__ == "__main__":
    main()
