"""Scenes as a robot meets them: the Panda on a table reaching into a shelf of boxes, and the Panda at rest giving way
to a ball thrown at it.

Left: a table (a ``Planes`` half-space under the base: the base spheres, which no joint moves, get no barrier against
it) and a shelf of ``Boxes`` (two sides, a back, three boards); the TCP goes from the ready pose to a target inside
the middle compartment. Right: the arm rests at its goal; a ball (r = 8 cm) comes at its forearm at 0.5 m/s and stops
where the forearm was. Given the ball's velocity (a dynamic fabric) the arm gives way; told it stands still (its
position updated every step) the same fabric is hit.

    python examples/scenes.py --out outputs/

writes ``scenes.png`` and prints the final TCP error, the smallest clearance to the shelf and the table, and for the
ball the smallest clearance both ways.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

import torchfabrics as tf
from torchfabrics.checks import unchecked
from torchfabrics.components import Boxes, Planes, Spheres
from torchfabrics.integrate import Safety, safe_step
from torchfabrics.presets import SAFE_DT, reaching_fabric
from torchfabrics.robots import load_panda

D = torch.float64
SHELF = (  # center (x, y, z), half extents (m): sides, back, boards
    ((0.65, -0.36, 0.45), (0.16, 0.01, 0.45)),
    ((0.65, 0.36, 0.45), (0.16, 0.01, 0.45)),
    ((0.82, 0.0, 0.45), (0.01, 0.37, 0.45)),
    ((0.65, 0.0, 0.1), (0.16, 0.37, 0.01)),
    ((0.65, 0.0, 0.5), (0.16, 0.37, 0.01)),
    ((0.65, 0.0, 0.89), (0.16, 0.37, 0.01)),
)
TARGET = (0.6, 0.1, 0.28)  # m: 11 cm inside the lower compartment


def shelf_scene() -> tuple[Boxes, Planes]:
    centers = torch.tensor([c for c, _ in SHELF], dtype=D)[None]
    halves = torch.tensor([h for _, h in SHELF], dtype=D)[None]
    table = Planes(torch.tensor([[[0.0, 0.0, 1.0]]], dtype=D), torch.zeros(1, 1, dtype=D))
    return Boxes(centers, halves), table


def reach_into_shelf(seconds: float = 8.0):
    """The TCP path (T, 3), the final error and the smallest clearances to the shelf and the table (m)."""
    robot = load_panda()
    fabric = reaching_fabric(robot).to(D)
    shelf, table = shelf_scene()
    q = robot.ready[None].clone()
    goal = torch.tensor([TARGET], dtype=D)
    qs, _ = tf.rollout(fabric, q, torch.zeros_like(q), SAFE_DT, int(seconds / SAFE_DT), goal=goal,
                       obstacles=(shelf, table))
    qs = qs[0]
    tcp = robot.end_effector()(qs).view(-1, 3)
    points = robot.collision_points()(qs).view(qs.shape[0], -1, 3)
    moves = robot.collision_points().frames > 0
    r = robot.sphere_radii
    to_shelf = shelf.signed_distance(points, r[None].expand(qs.shape[0], -1)[0]).amin()
    to_table = table.signed_distance(points[:, moves], r[moves]).amin()
    return robot, qs, tcp, float((tcp[-1] - goal[0]).norm()), float(to_shelf), float(to_table)


def ball_at_rest_arm(given: bool, speed: float = 0.5, seconds: float = 2.5):
    """The arm at rest at its goal and a ball coming at its forearm: (ball path, TCP path, arm at the end, smallest
    clearance (m), overrun)."""
    robot = load_panda()
    fabric = reaching_fabric(robot).to(D)
    q = robot.ready[None].clone()
    points = robot.collision_points()
    y = points(q).view(-1, 3)
    target = 20  # a forearm sphere
    direction = torch.nn.functional.normalize(torch.tensor([0.3, 1.0, 0.2], dtype=D), dim=0)
    radius, travel = 0.08, 0.6 + 0.08 + float(robot.sphere_radii[target])
    start, velocity = y[target] + direction * travel, -direction * speed
    goal = robot.end_effector()(q).view(1, 3)
    qd, first, balls, tcps, nearest, overrun = torch.zeros_like(q), None, [], [], float("inf"), False
    moves = points.frames > 0
    for i in range(int(seconds / SAFE_DT)):
        t = i * SAFE_DT
        ball = start + velocity * min(t, travel / speed)
        v = velocity if t < travel / speed else torch.zeros_like(velocity)
        obstacles = Spheres(ball.view(1, 1, 3), torch.full((1, 1), radius, dtype=D),
                            velocities=v.view(1, 1, 3) if given else None)
        with unchecked():
            q, qd, first, report = safe_step(fabric, q, qd, SAFE_DT, "semi_implicit", Safety(),
                                             first if given else None, goal=goal, obstacles=obstacles)
        ball = start + velocity * min(t + SAFE_DT, travel / speed)
        gap = (points(q).view(-1, 3)[moves] - ball).norm(dim=-1) - robot.sphere_radii[moves] - radius
        overrun = overrun or (report.overrun is not None and bool(report.overrun[0]))
        nearest = min(nearest, float(gap.min()))
        balls.append(ball)
        tcps.append(robot.end_effector()(q).view(3))
        if float(gap.min()) <= 0:
            break
    return torch.stack(balls), torch.stack(tcps), q, nearest, overrun


def figure(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot, qs, tcp, error, to_shelf, to_table = reach_into_shelf()
    print(f"shelf: final TCP error {1e3 * error:.2f} mm, clearance to the shelf {1e3 * to_shelf:.1f} mm, "
          f"to the table {1e3 * to_table:.1f} mm")
    fig = plt.figure(figsize=(12, 5.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for (c, h) in SHELF:
        _box(ax, c, h)
    _arm(ax, robot, qs[-1], "tab:blue")
    ax.plot(*tcp.T.numpy(), color="tab:orange", lw=2, label="TCP path")
    ax.scatter(*TARGET, color="tab:red", s=40, label="target")
    ax.set_title(f"into a shelf of boxes, on a table: error {1e3 * error:.1f} mm,\nclearance {1e3 * to_shelf:.0f} mm")
    _frame(ax)
    ax.legend(loc="upper left", fontsize=8)
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    for given, color in ((True, "tab:blue"), (False, "tab:gray")):
        balls, tcps, q, nearest, overrun = ball_at_rest_arm(given)
        told = "given the ball's velocity" if given else "told it stands still"
        print(f"ball at 0.5 m/s, fabric {told}: smallest clearance {1e3 * nearest:.1f} mm, overrun {overrun}")
        _arm(ax, robot, q, color)
        label = f"{told}: " + (f"clear by {1e3 * nearest:.0f} mm" if nearest > 0 else "hit")
        ax.plot(*tcps.T.numpy(), color=color, lw=2, label=label)
        if given:
            ax.plot(*balls.T.numpy(), color="tab:red", lw=1, ls="--", label="ball path (0.5 m/s)")
            ax.scatter(*balls[-1].numpy(), color="tab:red", s=700, alpha=0.4)
    _arm(ax, robot, robot.ready[None], "black", alpha=0.3)
    ax.set_title("the arm at rest gives way to a ball thrown at it")
    _frame(ax)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "scenes.png", dpi=80)
    print(f"wrote {out / 'scenes.png'}")


def _box(ax, center, half) -> None:
    import itertools

    c, h = torch.tensor(center), torch.tensor(half)
    corners = [c + h * torch.tensor(s) for s in itertools.product((-1.0, 1.0), repeat=3)]
    for a, b in itertools.combinations(range(8), 2):
        if sum(x != y for x, y in zip(f"{a:03b}", f"{b:03b}", strict=True)) == 1:
            ax.plot(*torch.stack([corners[a], corners[b]]).T.numpy(), color="saddlebrown", lw=1)


def _arm(ax, robot, q, color, alpha: float = 1.0) -> None:
    frames = robot.chain.frames(q.view(1, -1))[0, :, :3, 3]
    points = torch.cat([frames, robot.end_effector()(q.view(1, -1)).view(1, 3)])
    ax.plot(*points.T.numpy(), color=color, lw=3, marker="o", ms=3, alpha=alpha)


def _frame(ax) -> None:
    ax.set_xlim(-0.2, 0.9), ax.set_ylim(-0.55, 0.55), ax.set_zlim(0.0, 1.0)
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
    ax.view_init(elev=20, azim=-60)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    figure(args.out)


if __name__ == "__main__":
    main()
