"""A Franka Panda fabric reaching a sequence of targets among sphere obstacles.

The fabric (``torchfabrics.presets.reaching_fabric``, its defaults: the Panda's): base inertia, the 14 joint-limit
margins as one barrier group, redundancy resolution toward the ready configuration (eq. 161-163), an attractor on the
TCP (eq. 123-125), the link spheres (they cover the real links) against K obstacle spheres as one barrier group, a
self-collision barrier on the listed sphere pairs, damping switched by the goal distance and speed control. Each
target starts from the previous target's final state.

    python examples/panda_reach.py --out outputs/

writes ``panda_reach.png`` (a 3-D trajectory plot) and prints per-target final error, the minimum joint-limit
margin, the minimum obstacle clearance and the minimum self-collision clearance over the whole trajectory.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import Spheres
from torchfabrics.envs.scene import sphere_gap, sphere_gaps
from torchfabrics.presets import reaching_fabric
from torchfabrics.robots import Robot, load_panda

TARGETS = ((0.45, 0.35, 0.35), (0.5, -0.35, 0.3), (0.35, -0.2, 0.75), (0.3, 0.45, 0.55), (0.55, 0.0, 0.45))  # m
OBSTACLES = ((0.55, 0.0, 0.3, 0.08), (0.45, -0.05, 0.65, 0.07), (0.25, 0.35, 0.3, 0.07), (0.6, 0.3, 0.6, 0.06))
DT, STEPS = 0.01, 600  # RK4 step (s) and steps per target (6 s: the barrier slows the last mm near an obstacle)


@dataclass(frozen=True)
class ReachResult:
    """Trajectories (T + 1 states per target, concatenated) and measured numbers."""

    q: Tensor  # (T, 7)
    tcp: Tensor  # (T, 3)
    errors: list[float]  # final TCP error per target (m)
    min_limit_margin: float  # rad, over the whole trajectory
    min_obstacle_clearance: float  # m, surface to surface (link sphere vs obstacle)
    min_self_clearance: float  # m, surface to surface over the self-collision pairs
    final_speed: list[float]  # |qd| at the end of each target (rad/s)


def clearances(robot: Robot, q: Tensor, obstacles: Tensor) -> tuple[Tensor, Tensor]:
    """Surface clearances (T,) of the link spheres to the obstacles (K, 4) and of the self-collision pairs."""
    c = robot.collision_points()(q).view(q.shape[0], -1, 3)  # (T, S, 3)
    r = robot.sphere_radii.to(q)
    spheres = obstacles[None].expand(q.shape[0], -1, -1)  # (T, K, 4)
    everywhere = torch.ones(spheres.shape[:2], dtype=torch.bool)
    gap = sphere_gaps(c, spheres[..., :3], spheres[..., 3], everywhere, r)  # (T, S, K)
    i, j = robot.self_collision_pairs.unbind(-1)
    self_gap = sphere_gap(c[:, i], c[:, j], r[i]) - r[j]  # (T, C)
    return gap.flatten(1).min(-1).values, self_gap.min(-1).values


def reach(targets=TARGETS, obstacles=OBSTACLES, dt: float = DT, steps: int = STEPS) -> ReachResult:
    """Run the fabric through ``targets`` (N, 3) from the ready configuration at rest (float64)."""
    robot = load_panda()
    fabric = reaching_fabric(robot)
    obs = torch.tensor(obstacles, dtype=torch.float64)
    spheres = Spheres(obs[None, :, :3], obs[None, :, 3])
    q, qd = robot.ready[None].clone(), torch.zeros(1, robot.n, dtype=torch.float64)
    qs, errors, speeds = [], [], []
    with torch.no_grad():
        for target in targets:
            goal = torch.tensor([target], dtype=torch.float64)
            traj, vel = tf.rollout(fabric, q, qd, dt, steps, goal=goal, obstacles=spheres)
            q, qd = traj[:, -1], vel[:, -1]
            qs.append(traj[0])
            errors.append(float((robot.end_effector()(q) - goal).norm()))
            speeds.append(float(qd.norm()))
    q_all = torch.cat(qs)
    obstacle_gap, self_gap = clearances(robot, q_all, obs)
    margin = torch.minimum(robot.upper - q_all, q_all - robot.lower).min()
    return ReachResult(
        q_all,
        robot.end_effector()(q_all),
        errors,
        float(margin),
        float(obstacle_gap.min()),
        float(self_gap.min()),
        speeds,
    )


def plot(result: ReachResult, path: Path, targets=TARGETS, obstacles=OBSTACLES) -> None:
    """A 3-D plot of the TCP path, the targets, the obstacles and the arm at the end of each target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    robot = load_panda()
    fig = plt.figure(figsize=(5.5, 5))
    ax = fig.add_subplot(projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    for x, y, z, r in obstacles:
        ax.plot_surface(
            x + r * np.cos(u) * np.sin(v),
            y + r * np.sin(u) * np.sin(v),
            z + r * np.cos(v),
            color="tab:red",
            alpha=0.35,
            linewidth=0,
        )
    tcp = result.tcp.numpy()
    ax.plot(*tcp.T, color="tab:blue", lw=1.5, label="TCP path")
    ends = np.arange(1, len(targets) + 1) * (len(tcp) // len(targets)) - 1
    for k, e in enumerate(ends):
        joints = robot.chain.frames(result.q[e : e + 1])[0, :, :3, 3].numpy()
        arm = np.vstack([joints, tcp[e]])
        ax.plot(*arm.T, "-o", color="0.2", alpha=0.25 + 0.75 * (k + 1) / len(ends), ms=2, lw=2)
    ax.scatter(*np.asarray(targets).T, marker="*", s=120, color="tab:green", label="targets (in order)")
    for k, (x, y, z) in enumerate(targets):
        ax.text(x, y, z + 0.04, str(k + 1), fontsize=9, color="tab:green")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", xlim=(-0.2, 0.8), ylim=(-0.5, 0.5), zlim=(0, 1))
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-55)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"Panda fabric: {len(targets)} targets, {len(obstacles)} obstacles (arm at each target)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None) -> ReachResult:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs"), help="folder for panda_reach.png")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # small batched linear algebra stalls with 2 threads on a loaded 2-core box
    result = reach()
    args.out.mkdir(parents=True, exist_ok=True)
    plot(result, args.out / "panda_reach.png")
    for k, (err, speed) in enumerate(zip(result.errors, result.final_speed, strict=True)):
        print(f"target {k}: final TCP error {err * 1e3:.3f} mm, |qd| {speed:.2e} rad/s")
    print(f"min joint-limit margin {result.min_limit_margin:.4f} rad")
    print(f"min obstacle clearance {result.min_obstacle_clearance * 1e3:.2f} mm")
    print(f"min self-collision clearance {result.min_self_clearance * 1e3:.2f} mm")
    print(f"wrote {args.out / 'panda_reach.png'}")
    return result


if __name__ == "__main__":
    main()
