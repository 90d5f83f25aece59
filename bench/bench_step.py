"""Benchmark: one fabric evaluation qdd = fabric(q, qd) for B = 1, 64, 1024, 4096 in float32 and float64.

(a) point mass: the Sec. 10.3 fabric (base inertia, 2n = 4 limit margins, 3 sphere obstacles in one group,
    attractor, switched damping, speed control).
(b) 7 dof: base inertia, 14 limit margins, three random smooth 7 -> 3 task maps (x = A q + c sin(W q + b))
    each with an isotropic RBF-weighted energy and a potential geometry, an attractor on the first;
    once with the maps' analytic Jacobians and once with forward-mode autograd ones.

Prints Markdown tables of the median wall time and median thread CPU time per call and per state
(the box is shared: CPU time is the steadier number), and the cost of doubling the obstacles (3 -> 6 in
one group) at B = 1, the two variants timed alternately.

    python -m bench.bench_step [--threads 1] [--seconds 0.5]
"""

from __future__ import annotations

import argparse
import statistics

import torch
from torch import Tensor

import torchfabrics as tf
from bench.timing import medians
from torchfabrics.components import BaseInertia, GoalOffset, JointLimits, RBFWeight, Spheres, attractor
from torchfabrics.jacobian import DenseJacobian, Linearization
from torchfabrics.maps import Context
from torchfabrics.presets import point_mass_fabric

SIZES = (1, 64, 1024, 4096)
DTYPES = (torch.float32, torch.float64)
CENTERS = ((-1.0, 0.0), (0.0, -1.5), (-2.0, -2.0), (1.0, -2.5), (-2.5, 0.5), (0.5, 1.0))  # 3 or 6 obstacles


def point_mass(obstacles: int = 3) -> tuple[tf.Fabric, callable]:
    """Fabric (a), the Sec. 10.3 point-mass fabric, and a function B, dtype -> (q, qd, inputs) of random states
    clear of the obstacles."""
    fabric = point_mass_fabric()

    def states(B: int, dtype: torch.dtype):
        g = torch.Generator().manual_seed(0)
        q = (torch.rand(B, 2, generator=g, dtype=torch.float64) + torch.tensor([1.5, 2.0])).to(dtype)
        qd = torch.randn(B, 2, generator=g, dtype=torch.float64).to(dtype)
        centers = torch.tensor(CENTERS[:obstacles], dtype=dtype).expand(B, -1, -1).contiguous()
        spheres = Spheres(centers, torch.full((B, obstacles), 0.3, dtype=dtype))
        return q, qd, {"goal": torch.tensor([[-2.5, -3.75]], dtype=dtype).expand(B, 2), "obstacles": spheres}

    return fabric, states


class SineMap(tf.TaskMap):
    """x = A q + c sin(W q + b): (B, n) -> (B, m); analytic J = A + diag(c cos z) W, Jdot qd = -c sin z (W qd)^2."""

    def __init__(self, n: int, m: int, generator: torch.Generator, analytic: bool = True):
        super().__init__()
        self.register_buffer("A", torch.randn(m, n, generator=generator, dtype=torch.float64) / n**0.5)
        self.register_buffer("W", torch.randn(m, n, generator=generator, dtype=torch.float64) / n**0.5)
        self.register_buffer("b", torch.randn(m, generator=generator, dtype=torch.float64))
        self.register_buffer("c", 0.3 * torch.randn(m, generator=generator, dtype=torch.float64))
        self.analytic = analytic

    def forward(self, q: Tensor) -> Tensor:
        return q @ self.A.T + self.c * torch.sin(q @ self.W.T + self.b)

    def linearize(self, ctx: Context) -> Linearization:
        if not self.analytic:
            return super().linearize(ctx)
        q, qd = ctx.q, ctx.qd
        z, w = q @ self.W.T + self.b, qd @ self.W.T  # (B, m)
        J = self.A + (self.c * torch.cos(z)).unsqueeze(-1) * self.W  # (B, m, n)
        xd = qd @ self.A.T + self.c * torch.cos(z) * w  # J qd
        return Linearization(self(q), xd, -self.c * torch.sin(z) * w * w, DenseJacobian(J))


def seven_dof(analytic: bool) -> tuple[tf.Fabric, callable]:
    """Fabric (b) and its state sampler."""
    g = torch.Generator().manual_seed(0)
    maps = [SineMap(7, 3, g, analytic) for _ in range(3)]
    leaves = [tf.Leaf(m, tf.energy.Isotropic(RBFWeight()), tf.PotentialGeometry(RBFWeight(), gain=0.5)) for m in maps]
    goal_map = GoalOffset() @ maps[0]
    leaf, force = attractor(goal_map)
    fabric = tf.Fabric(
        [BaseInertia(), JointLimits([-3.0] * 7, [3.0] * 7), *leaves, leaf],
        [force],
        damping=tf.Damping(map=goal_map),
        speed=tf.SpeedControl(speed=1.0),
    )

    def states(B: int, dtype: torch.dtype):
        gs = torch.Generator().manual_seed(1)
        q = (2 * torch.rand(B, 7, generator=gs, dtype=torch.float64) - 1).to(dtype)
        qd = torch.randn(B, 7, generator=gs, dtype=torch.float64).to(dtype)
        return q, qd, {"goal": torch.full((B, 3), 0.5, dtype=dtype)}

    return fabric, states


def run(seconds: float) -> list[dict]:
    variants = {
        "point mass": point_mass(),
        "7 dof, analytic maps": seven_dof(True),
        "7 dof, autograd maps": seven_dof(False),
    }
    rows = []
    with torch.no_grad():
        for name, (fabric, states) in variants.items():
            for dtype in DTYPES:
                fab = fabric.to(dtype)  # casts the float64 buffers once, not on every call
                for B in SIZES:
                    q, qd, inputs = states(B, dtype)
                    wall, cpu = medians(lambda fab=fab, q=q, qd=qd, inputs=inputs: fab(q, qd, **inputs), seconds)
                    rows.append(
                        {"fabric": name, "dtype": str(dtype).replace("torch.", ""), "B": B, "wall": wall, "cpu": cpu}
                    )
    return rows


def obstacle_doubling(seconds: float, rounds: int = 5) -> tuple[float, float]:
    """Median cost ratio (wall, CPU) of 6 vs 3 obstacles at B = 1 (float32), timed alternately."""
    calls = []
    for k in (3, 6):
        fabric, states = point_mass(k)
        fabric = fabric.to(torch.float32)
        q, qd, inputs = states(1, torch.float32)
        calls.append(lambda fabric=fabric, q=q, qd=qd, inputs=inputs: fabric(q, qd, **inputs))
    ratios = []
    with torch.no_grad():
        for _ in range(rounds):
            (w3, c3), (w6, c6) = medians(calls[0], seconds / rounds), medians(calls[1], seconds / rounds)
            ratios.append((w6 / w3, c6 / c3))
    return statistics.median(r[0] for r in ratios), statistics.median(r[1] for r in ratios)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description="One fabric evaluation: point mass and 7-dof random maps")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--seconds", type=float, default=0.5, help="time budget per measurement")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    rows = run(args.seconds)
    print(f"One fabric evaluation, {torch.get_num_threads()} thread(s); medians of wall time and thread CPU time")
    print("| fabric | dtype | B | wall us/call | wall us/state | CPU us/call | CPU us/state |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        w, c = r["wall"] * 1e6, r["cpu"] * 1e6
        print(f"| {r['fabric']} | {r['dtype']} | {r['B']} | {w:.0f} | {w / r['B']:.2f} | {c:.0f} | {c / r['B']:.2f} |")
    wall, cpu = obstacle_doubling(2 * args.seconds)
    print(f"\nPoint mass at B = 1, float32: 6 obstacles cost {wall:.2f}x (wall) / {cpu:.2f}x (CPU) of 3 obstacles")
    return rows


if __name__ == "__main__":
    main()
