"""Benchmark: reaching that converges on any arm — the TCP's error after 8 s on every test robot and the shipped ones.

Per robot: 10 targets (the TCP at ready + U(-0.5, 0.5) rad per joint, 0.2 rad inside the limits) reached from the
ready pose at rest, a ball (radius 6 cm x size) 10-14 cm x size off the middle of the straight TCP path (2 cm or
more clear of the start and the target pose; left out where no draw is), ``reaching_fabric(robot)``, semi-implicit
safe steps of ``SAFE_DT``, float64. Reported: the sphere fit (time, spheres, self pairs, the fraction of fresh surface
samples outside them: ``collision.coverage``), the goal weight (``presets.goal_weight``), the TCP error at 4 and 8 s
(median / max, mm), the targets within 1 mm at 8 s, the balls placed and the smallest clearance of the link spheres
to them; each with the default goal weight and with weight 1 (the near-goal weight sized by reach alone, as before).
``--orientation``: also with the orientation attractor (the target configuration's TCP rotation): error in mm and
degrees, with its goal weight (``goal_weight(robot, orientation_length)``) and with weight 1. ``--harness``: the
guarantee harness (``envs.harness.stress``, 128 Reach-v0 envs x 200 steps of uniform, bang-bang and adversarial
actions) on the arms with the largest goal weights, the true body measured too (``envs.surfaces.LinkSurfaces``).

    python -m bench.bench_reaching [--seconds 8] [--orientation] [--harness]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import torch

import torchfabrics as tf
from torchfabrics.components import Spheres
from torchfabrics.presets import SAFE_DT, ReachingFabric, goal_weight, reaching_fabric, size_scale
from torchfabrics.robots import Robot, fit_collision_spheres, load_panda, load_ur5_like, load_urdf
from torchfabrics.robots.collision import MARGIN, coverage

D = torch.float64
DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
HEAD = {"head_pan_joint": 0.0, "head_tilt_joint": 0.5}
DRAWS = 64  # ball positions tried per target
BASES = {"base_link": 0.08, "torso_lift_link": 0.08}  # the mobile bases' sphere-fit margins (MARGIN elsewhere)


def robots() -> dict[str, tuple[Robot, float]]:
    """The shipped robots and those of ``tests/data`` (spheres fitted here): name -> (robot, fit seconds)."""
    iiwa = DATA / "iiwa_like_description"
    loads = {
        "ur5_like (tests/data)": (DATA / "ur5_like.urdf", {"end_link": "tcp"}, MARGIN),
        "iiwa_like (meshes)": (iiwa / "urdf" / "iiwa_like.urdf",
                               {"end_link": "tool", "package_dirs": {"iiwa_like_description": iiwa}}, MARGIN),
        "mobile_like": (DATA / "mobile_like.urdf", {"end_link": "gripper_link", "root_link": "base_link"}, BASES),
        "mobile_head_like (head held)": (DATA / "mobile_head_like.urdf",
                                         {"end_link": "gripper_link", "root_link": "base_link", "hold": HEAD}, BASES),
    }  # fmt: skip
    out = {"Panda (shipped)": (load_panda(), 0.0), "UR5-like (shipped)": (load_ur5_like(), 0.0)}
    for name, (path, options, margin) in loads.items():
        robot = load_urdf(path, **options)
        start = time.perf_counter()
        spheres = fit_collision_spheres(robot, margin=margin)
        out[name] = (robot.with_spheres(spheres), time.perf_counter() - start)
    return out


def case(robot: Robot, n: int = 10, seed: int = 0):
    """Targets (their configurations and TCP poses) and the ball near each path (module docstring): the first of
    ``DRAWS`` random offsets that clears the start and the target pose by 2 cm."""
    g = torch.Generator().manual_seed(seed)
    lower = torch.where(torch.isfinite(robot.lower), robot.lower + 0.2, robot.ready - math.pi)
    upper = torch.where(torch.isfinite(robot.upper), robot.upper - 0.2, robot.ready + math.pi)
    target = robot.ready + 0.5 * (2 * torch.rand(n, robot.n, generator=g, dtype=D) - 1)
    target = torch.minimum(torch.maximum(target, lower), upper)
    pose = robot.chain.link_transforms(target, [robot.end_link])[:, 0]  # (n, 4, 4)
    q0 = robot.ready[None].expand(n, -1).clone()
    start, goal = robot.end_effector()(q0).view(n, 3), pose[:, :3, 3]
    s, points = size_scale(robot), robot.collision_points()
    bodies = [points(q).view(n, -1, 3) for q in (q0, target)]
    middle = (start + goal)[:, None] / 2  # (n, 1, 3)
    radii = torch.full((n, DRAWS), 0.06 * s, dtype=D)
    off = torch.nn.functional.normalize(torch.randn(n, DRAWS, 3, generator=g, dtype=D), dim=-1)
    centers = middle + off * s * (0.10 + 0.04 * torch.rand(n, DRAWS, 1, generator=g, dtype=D))
    clear = torch.minimum(*[Spheres(centers, radii).signed_distance(y, robot.sphere_radii).amin(1) for y in bodies])
    ok = clear > 0.02  # (n, DRAWS): clear of the start and the target pose
    rows, first = torch.arange(n), ok.long().argmax(-1)  # the first clear draw (none clear: its ball is left out)
    return q0, pose, Spheres(centers[rows, first, None], radii[rows, first, None], ok[rows, first, None])


def reach(robot: Robot, weight: float | None, seconds: float, orientation: bool = False) -> dict:
    q0, pose, ball = case(robot)
    inputs = {"goal": pose[:, :3, 3], "obstacles": ball}
    if orientation:
        inputs["orientation"] = pose[:, :3, :3]
    fabric = reaching_fabric(robot, weight=weight, orientation=orientation).double()
    steps = round(seconds / SAFE_DT)
    with torch.no_grad():
        qs, _ = tf.rollout(fabric, q0, torch.zeros_like(q0), SAFE_DT, steps, method="semi_implicit", **inputs)
    n = q0.shape[0]
    flat = qs.reshape(-1, robot.n)
    tcp = robot.chain.link_transforms(flat, [robot.end_link])[:, 0].view(n, -1, 4, 4)
    error = (tcp[..., :3, 3] - pose[:, None, :3, 3]).norm(dim=-1) * 1e3  # (n, T) mm
    turn = ((tcp[..., :3, :3] * pose[:, None, :3, :3]).sum((-1, -2)) - 1) / 2
    degrees = torch.rad2deg(torch.arccos(turn.clamp(-1, 1)))  # (n, T)
    every = tf.tree.take(ball, torch.arange(n).repeat_interleave(qs.shape[1]), n)  # each row's ball at its states
    gaps = every.signed_distance(robot.collision_points()(flat).view(len(flat), -1, 3), robot.sphere_radii)
    half = steps // 2
    return {"median4": float(error[:, half].median()), "max4": float(error[:, half].max()),
            "median8": float(error[:, -1].median()), "max8": float(error[:, -1].max()),
            "within": int((error[:, -1] <= 1.0).sum()), "balls": int(ball.active.sum()),
            "posed": int(((error[:, -1] <= 2) & (degrees[:, -1] <= 1)).sum()),
            "degrees": float(degrees[:, -1].max()), "clearance": float(gaps[torch.isfinite(gaps)].min()) * 1e3
            if bool(torch.isfinite(gaps).any()) else math.inf}  # fmt: skip


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="reaching on every test robot: the TCP's error at the end")
    parser.add_argument("--seconds", type=float, default=8.0, help="how long each reach runs")
    parser.add_argument("--orientation", action="store_true", help="also with the orientation attractor")
    parser.add_argument("--harness", action="store_true", help="also the guarantee harness on two arms")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    t = args.seconds
    print(f"| robot | fit s | spheres | self pairs | fresh samples outside (worst mm) | goal weight | weight | "
          f"TCP error {t / 2:g} s median / max mm | {t:g} s median / max mm | within 1 mm at {t:g} s | balls | "
          "smallest clearance mm |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|")
    arms = robots()
    for name, (robot, fit) in arms.items():
        w = goal_weight(robot)
        covered = "—"  # a robot without link geometry (the Panda's spheres were fitted to its meshes' samples)
        if robot.geometry:
            outside, worst = coverage(robot, robot.spheres)
            covered = f"{outside:.2%} ({1e3 * worst:.1f})"
        fitted = " | ".join([f"{fit:.1f}" if fit else "shipped", str(len(robot.sphere_radii)),
                             str(len(robot.self_collision_pairs)), covered])  # fmt: skip
        for label, weight in (("default", None), ("1 (reach only)", 1.0)):
            r = reach(robot, weight, args.seconds)
            cells = [f"{r['median4']:.2f} / {r['max4']:.2f}", f"{r['median8']:.2f} / {r['max8']:.2f}",
                     f"{r['within']}/10", str(r["balls"]), f"{r['clearance']:.1f}"]  # fmt: skip
            print(f"| {name} | {fitted} | {w:.1f} | {label} | " + " | ".join(cells) + " |", flush=True)
            if w == 1.0:
                break
    if args.orientation:
        print(
            f"\n| robot | goal weight with orientation | weight | {t:g} s median / max mm | max degrees | "
            "within 2 mm and 1 deg | smallest clearance mm |"
        )
        print("|---|---:|---|---:|---:|---:|---:|")
        for name, (robot, _) in arms.items():
            w = goal_weight(robot, ReachingFabric().orientation_length)
            for label, weight in (("default", None), ("1 (reach only)", 1.0)):
                r = reach(robot, weight, args.seconds, orientation=True)
                cells = [f"{r['median8']:.2f} / {r['max8']:.2f}", f"{r['degrees']:.2f}", f"{r['posed']}/10",
                         f"{r['clearance']:.1f}"]  # fmt: skip
                print(f"| {name} | {w:.1f} | {label} | " + " | ".join(cells) + " |", flush=True)

    if args.harness:
        harness()


def harness(envs: int = 128, steps: int = 200) -> None:
    """The guarantee harness on Reach-v0 with the iiwa-like arm (its shipped 65 spheres) and mobile_head_like."""
    from torchfabrics.envs import ReachVectorEnv
    from torchfabrics.envs.harness import stress
    from torchfabrics.envs.policies import mixed
    from torchfabrics.envs.surfaces import LinkSurfaces

    iiwa = DATA / "iiwa_like_description"
    arms = {
        "iiwa_like (65 spheres)": {"urdf": str(iiwa / "urdf" / "iiwa_like.urdf"), "end_link": "tool",
                                   "spheres": str(iiwa / "spheres_65.yaml"),
                                   "package_dirs": {"iiwa_like_description": iiwa}},
        "mobile_head_like (head held)": {"urdf": str(DATA / "mobile_head_like.urdf"), "end_link": "gripper_link",
                                         "root_link": "base_link", "hold": HEAD},
    }  # fmt: skip
    print("\n| Reach-v0 arm | goal weight | env steps | violations / raises | min clearance mm | min limit margin | "
          "true body: violations, min clearance mm (capped at 50) | time s |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, options in arms.items():
        start = time.perf_counter()
        env = ReachVectorEnv(num_envs=envs, **options)
        r = stress(env, mixed(envs, seed=1), steps, seed=3, surfaces=LinkSurfaces.of(env.task))
        cells = [name, f"{goal_weight(env.task.robot):.0f}", f"{r.steps:,}", f"{r.violations} / {r.raises}",
                 f"{1e3 * r.min_clearance:.1f}", f"{r.min_limit_margin:.3f}",
                 f"{r.surface_violations}, {1e3 * r.min_surface_clearance:.1f}", f"{time.perf_counter() - start:.0f}"]
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
