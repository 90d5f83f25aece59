"""Benchmark: one Panda fabric evaluation vs the kinematics it needs, float32, B = 1, 64, 1024, 4096.

The Panda reaching fabric (``torchfabrics.presets.panda_fabric``): base inertia, 14 joint-limit margins, posture,
TCP attractor, 5 sphere obstacles vs the link spheres (one barrier group), damping, speed control; with 10 of the
Panda's spheres (the issue's ~10), with all of them and with all plus the self-collision group (the counts are in
the row names).
"Kinematics" is what the fabric's maps need per call: positions, Jacobians and Jdot qd of the sphere centers and
of the TCP (one shared chain motion). Prints a Markdown table of medians.

    python -m bench.bench_panda [--threads 1] [--seconds 1.0]
"""

from __future__ import annotations

import argparse
from functools import partial

import torch

from bench.timing import medians
from torchfabrics.components import Spheres
from torchfabrics.maps import Context, linearize
from torchfabrics.presets import panda_fabric
from torchfabrics.robots import CollisionSpheres, Robot, load_panda

SIZES = (1, 64, 1024, 4096)
OBSTACLES = (
    (0.6, 0.35, 0.3, 0.08),
    (0.6, -0.35, 0.3, 0.08),
    (0.1, 0.45, 0.5, 0.07),
    (0.1, -0.45, 0.5, 0.07),
    (0.75, 0.0, 0.8, 0.08),
)  # clear of the sampled states


def median_seconds(fn, seconds: float) -> float:
    """Median thread CPU time of ``fn()``: the box is shared, and with one torch thread the CPU time a call uses
    is what it would take on an idle core (wall time adds whatever other processes take)."""
    return medians(fn, seconds)[1]


def states(robot, B: int, dtype=torch.float32, seed: int = 0):
    """B states near the ready pose (q within +-0.3 rad, |qd| ~ 1 rad/s), a goal each, the obstacles."""
    g = torch.Generator().manual_seed(seed)
    q = (robot.ready + 0.3 * (2 * torch.rand(B, robot.n, generator=g, dtype=torch.float64) - 1)).to(dtype)
    qd = (0.4 * torch.randn(B, robot.n, generator=g, dtype=torch.float64)).to(dtype)
    goal = torch.tensor([0.45, 0.2, 0.4], dtype=dtype).expand(B, 3)
    obs = torch.tensor(OBSTACLES, dtype=dtype)
    return q, qd, goal, Spheres(obs[:, :3].expand(B, -1, -1), obs[:, 3].expand(B, -1))


def coarse(robot: Robot) -> Robot:
    """The Panda with one sphere per link (the first of each link and the last one): the issue's ~10."""
    s = robot.spheres
    keep = sorted({s.links.index(name) for name in s.links} | {len(s.links) - 1})
    spheres = CollisionSpheres(tuple(s.links[i] for i in keep), s.centers[keep], s.radii[keep], s.pairs[:0])
    return Robot(robot.chain, robot.end_link, robot.ready, spheres, name="panda-10")


def run(seconds: float = 1.0) -> list[dict]:
    """Median seconds per call for each fabric variant and B, and of the kinematics its maps need."""
    full = load_panda()
    few, k = coarse(full), len(OBSTACLES)
    n, m, pairs = len(few.spheres.radii), len(full.spheres.radii), len(full.spheres.pairs)
    variants = {  # name: (robot, fabric); .float() casts the fabric's float64 buffers once (not every call)
        f"{n} spheres ({n * k} obstacle leaves)": (few, panda_fabric(few, self_collision=False).float()),
        f"{m} spheres ({m * k} obstacle leaves)": (full, panda_fabric(full, self_collision=False).float()),
        f"{m} spheres + self-collision ({pairs} pairs)": (full, panda_fabric(full, self_collision=True).float()),
    }
    rows = []
    with torch.no_grad():
        for name, (robot, fabric) in variants.items():
            maps = (robot.collision_points(), robot.end_effector())
            for B in SIZES:
                q, qd, goal, obstacles = states(robot, B)
                call = partial(fabric, q, qd, goal=goal, obstacles=obstacles)
                rows.append(
                    {
                        "fabric": name,
                        "B": B,
                        "fabric_s": median_seconds(call, seconds),
                        "kinematics_s": median_seconds(partial(kinematics, maps, q, qd), seconds),
                    }
                )
    return rows


def run_tcp(seconds: float = 1.0) -> list[dict]:
    """TCP only: our x, J, Jdot qd vs pytorch-kinematics' Jacobian (J only), float32."""
    robot = load_panda()
    tcp, serial = robot.end_effector(), robot.pk_chain.to(dtype=torch.float32)
    rows = []
    with torch.no_grad():
        for B in SIZES:
            q, qd, _, _ = states(robot, B)
            ours = median_seconds(partial(linearize, tcp, q, qd), seconds)
            rows.append({"B": B, "ours_s": ours, "pk_s": median_seconds(partial(serial.jacobian, q), seconds)})
    return rows


def kinematics(maps, q, qd) -> list:
    """x, J and Jdot qd of each map, as the fabric evaluates them (sharing one chain motion per call)."""
    ctx = Context(q, qd, {})
    return [ctx(m) for m in maps]


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description="Panda fabric benchmark (float32)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--seconds", type=float, default=1.0, help="time budget per measurement")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    rows = run(args.seconds)
    print(f"\nPanda fabric step, float32, {torch.get_num_threads()} thread(s), median thread CPU time per call")
    print("| fabric | B | fabric us/call | us/state | kinematics us/call | fabric / kinematics |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        f, k = r["fabric_s"] * 1e6, r["kinematics_s"] * 1e6
        print(f"| {r['fabric']} | {r['B']} | {f:.0f} | {f / r['B']:.2f} | {k:.0f} | {f / k:.1f} |")
    print("\nTCP kinematics alone, us/call: ours (x, J, Jdot qd) vs pytorch-kinematics jacobian (J only)")
    print("| B | ours | pytorch-kinematics |")
    print("|---|---|---|")
    for r in run_tcp(args.seconds):
        print(f"| {r['B']} | {r['ours_s'] * 1e6:.0f} | {r['pk_s'] * 1e6:.0f} |")
    return rows


if __name__ == "__main__":
    main()
