"""Benchmark: the reaching fabric of the arms users bring, against its targets and this machine's limit.

Arms: the Panda (32 shipped spheres), the UR5-like arm (shipped spheres) and the iiwa-like mesh arm of
``tests/data`` with the 65 spheres fitted from its URDF (``tests/data/iiwa_like_description/spheres_65.yaml``).
Per arm, float32, one thread, B states near the ready pose with 5 balls around the arm: one fabric evaluation
(us per state, eager, at B = 1 and 1024; ``--compile``: also ``tf.compile``'d at 1024) and a ``rollout`` step at
B = 1 (rk4 + the safe step, dt = ``SAFE_DT``, ms). Each row prints its target and the ratio time / target.

The limit: every evaluation's floating-point operations are counted (``count_flops``: 2 m n k per matrix product,
one per output element of a pointwise op, one per input element of a reduction, 2/3 n^3 per LU factorization and
2 n^2 k per solve; gathers, copies and views count 0) and divided by the time, as a fraction of this machine's
measured peak (a 1024 x 1024 float32 matrix product on one thread: the most it computes per second).

``--margins`` also fits the iiwa-like arm at several sphere-fit margins (``fit_collision_spheres(margin=...)``:
smaller is tighter and more spheres) and reports what each costs: spheres, self-collision pairs, fit time and the
evaluation's time.

    python -m bench.bench_robots [--seconds 1.0] [--compile] [--margins 0.03 0.02 0.015 0.01]
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

import torch
from torch.utils._python_dispatch import TorchDispatchMode

import torchfabrics as tf
from bench.timing import medians
from torchfabrics.components import Spheres
from torchfabrics.presets import SAFE_DT, reaching_fabric
from torchfabrics.robots import Robot, fit_collision_spheres, load_panda, load_ur5_like, load_urdf

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "iiwa_like_description"
IIWA = DATA / "urdf" / "iiwa_like.urdf"
TARGETS = {"eager_us": 100.0, "compiled_us": 20.0, "step_ms": 3.0}  # issue 19, for a 60+ sphere arm
aten = torch.ops.aten
MATMUL = {aten.mm.default, aten.bmm.default, aten.addmm.default, aten.baddbmm.default}


def iiwa(spheres=DATA / "spheres_65.yaml") -> Robot:
    return load_urdf(IIWA, end_link="tool", spheres=spheres, package_dirs={"iiwa_like_description": DATA})


class count_flops(TorchDispatchMode):  # noqa: N801  (used as a context manager, like torch's modes)
    """Counts the floating-point operations of the aten ops run inside it (module docstring): ``.flops``."""

    def __init__(self):
        super().__init__()
        self.flops = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        self.flops += _flops(func, args, out)
        return out


def _flops(func, args, out) -> int:
    if func in MATMUL:
        a, b = args[-2], args[-1]
        return 2 * a.shape[:-1].numel() * b.shape[-1] * a.shape[-1]
    if func is aten.linalg_lu_factor_ex.default:
        n = args[0].shape[-1]
        return args[0].shape[:-2].numel() * (2 * n**3) // 3
    if func is aten.linalg_lu_solve.default:
        B = args[2]
        return B.shape[:-2].numel() * 2 * B.shape[-2] ** 2 * B.shape[-1]
    first = out[0] if isinstance(out, tuple | list) and out else out
    if not isinstance(first, torch.Tensor) or not first.is_floating_point():
        return 0
    if torch.Tag.pointwise in func.tags:
        return first.numel()
    if torch.Tag.reduction in func.tags or func.__name__.split(".")[0] in ("sum", "amax", "amin", "mean"):
        return args[0].numel() if isinstance(args[0], torch.Tensor) else 0
    return 0


def peak_flops(seconds: float = 1.0) -> float:
    """This machine's float32 matrix-product rate on the current threads (FLOP/s): the limit."""
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    return 2 * 1024**3 / medians(partial(torch.mm, a, b), seconds)[1]


def case(robot: Robot, B: int, seed: int = 0):
    """B states near the ready pose (q within +-0.2 rad, |qd| ~ 0.3 rad/s), a reachable goal each, 5 balls of 6 cm
    10-25 cm from the arm's spheres (every row clear of them)."""
    g = torch.Generator().manual_seed(seed)
    q = robot.ready + 0.2 * (2 * torch.rand(B, robot.n, generator=g, dtype=torch.float64) - 1)
    qd = 0.3 * torch.randn(B, robot.n, generator=g, dtype=torch.float64)
    y = robot.collision_points()(q).view(B, -1, 3)
    tcp = robot.end_effector()(robot.ready[None])[0]
    reach = float(tcp.norm())
    goal = (0.8 * tcp).expand(B, 3)
    centers = []
    while len(centers) < 5:  # balls around the arm, clear of every row's spheres by 10 cm or more
        c = reach * (2 * torch.rand(3, generator=g, dtype=torch.float64) - 1)
        gap = torch.cdist(c.view(1, 3), y.reshape(-1, 3))[0] - robot.sphere_radii.repeat(B) - 0.06
        if 0.1 < float(gap.min()) < 0.25:
            centers.append(c)
    obstacles = Spheres(torch.stack(centers).expand(B, 5, 3).float(), torch.full((B, 5), 0.06))
    return q.float(), qd.float(), {"goal": goal.float(), "obstacles": obstacles}


def measure(name: str, robot: Robot, seconds: float, compiled: bool, peak: float) -> dict:
    fabric = reaching_fabric(robot).float()
    row = {"arm": name, "spheres": len(robot.sphere_radii), "pairs": len(robot.self_collision_pairs)}
    with torch.no_grad():
        for B in (1, 1024):
            q, qd, inputs = case(robot, B)
            row[f"eager_us_{B}"] = medians(partial(fabric, q, qd, **inputs), seconds)[1] * 1e6 / B
        with count_flops() as counter:
            fabric(q, qd, **inputs)
        row["flops"] = counter.flops / 1024
        row["peak_fraction"] = row["flops"] / (row["eager_us_1024"] * 1e-6) / peak
        if compiled:
            run = tf.compile(fabric)
            row["compile_s"] = run.warmup(q, qd, **inputs)
            row["compiled_us_1024"] = medians(partial(run, q, qd, **inputs), seconds)[1] * 1e6 / 1024
        q, qd, inputs = case(robot, 1)
        steps = 10
        rollout = partial(tf.rollout, fabric, q, qd, SAFE_DT, steps, **inputs)
        row["step_ms"] = medians(rollout, seconds)[1] * 1e3 / steps
    return row


def margins(values, seconds: float) -> list[dict]:
    """The iiwa-like arm fitted at each margin: what a tighter or looser fit costs."""
    base = load_urdf(IIWA, end_link="tool", package_dirs={"iiwa_like_description": DATA})
    rows = []
    for margin in values:
        start = time.perf_counter()
        spheres = fit_collision_spheres(base, margin=margin)
        fit_s = time.perf_counter() - start
        robot = iiwa(spheres)
        fabric = reaching_fabric(robot).float()
        q, qd, inputs = case(robot, 1024)
        with torch.no_grad():
            us = medians(partial(fabric, q, qd, **inputs), seconds)[1] * 1e6 / 1024
        rows.append({"margin": margin, "spheres": len(spheres.radii), "pairs": len(spheres.pairs), "fit_s": fit_s,
                     "eager_us_1024": us})  # fmt: skip
    return rows


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description="reaching fabrics of real arms: time, targets, FLOPs, peak")
    parser.add_argument("--seconds", type=float, default=1.0, help="time budget per measurement")
    parser.add_argument("--compile", action="store_true", help="also tf.compile each fabric (minutes per arm)")
    parser.add_argument("--margins", type=float, nargs="*", default=[], help="fit the iiwa-like arm at these")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    peak = peak_flops(args.seconds)
    arms = {"Panda": load_panda(), "UR5-like": load_ur5_like(), "iiwa-like mesh arm": iiwa()}
    rows = [measure(name, robot, args.seconds, args.compile, peak) for name, robot in arms.items()]
    print(f"\nReaching fabrics, float32, 1 thread, median thread CPU time; peak {peak / 1e9:.1f} GFLOP/s (float32 mm)")
    t = TARGETS
    head = "| arm | spheres | pairs | eval B=1 us | eval B=1024 us/state (target, ratio) |"
    head += " compiled B=1024 us/state (target, ratio) | rollout step B=1 ms (target, ratio) | FLOP/state | of peak |"
    print(head)
    print("|---" * 9 + "|")
    for r in rows:
        compiled = "—"
        if "compiled_us_1024" in r:
            c = r["compiled_us_1024"]
            ratio = c / t["compiled_us"]
            compiled = f"{c:.1f} (≤ {t['compiled_us']:.0f}, {ratio:.2f}×; compiled in {r['compile_s']:.0f} s)"
        e, s = r["eager_us_1024"], r["step_ms"]
        print(f"| {r['arm']} | {r['spheres']} | {r['pairs']} | {r['eager_us_1']:.0f} | {e:.1f} (≤ {t['eager_us']:.0f}, "
              f"{e / t['eager_us']:.2f}×) | {compiled} | {s:.1f} (≤ {t['step_ms']:.0f}, {s / t['step_ms']:.2f}×) | "
              f"{r['flops']:,.0f} | {r['peak_fraction']:.1%} |")  # fmt: skip
    if args.margins:
        print("\nThe iiwa-like arm's sphere fit at each margin (fit_collision_spheres(margin=...)), eval at B = 1024")
        print("| margin m (how far a sphere may reach past its mesh) | spheres | self pairs | fit s | eval us/state |")
        print("|---|---|---|---|---|")
        for r in margins(args.margins, args.seconds):
            print(f"| {r['margin']} | {r['spheres']} | {r['pairs']} | {r['fit_s']:.1f} | {r['eager_us_1024']:.1f} |")
    return rows


if __name__ == "__main__":
    main()
