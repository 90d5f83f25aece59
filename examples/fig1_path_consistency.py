"""Fig. 1 of the paper (Sec. 10.1): path consistency of three obstacle-avoiding geometries.

Each geometry (eq. 119 repulsion, eq. 120 CHOMP-like, eq. 121 Finsler repulsion; unit circle at the
origin, paper constants) integrates xdd = -h2(q, qd) from twelve starts q0 = (-4, y0) heading right at two
speeds a and a/2 (paper: 1.5/0.75, 0.75/0.375, 1.5/0.75), RK4 with dt = 0.01, over 8 units of arc length.
The two paths from one start are compared by arc length: both are resampled at common arc-length stations
(cubic Hermite in arc length, which is integrated with the state), so the deviation measures the paths,
not the timing.

    python examples/fig1_path_consistency.py --out outputs/

writes ``fig1_path_consistency.png`` (three panels: faded = faster, solid = slower) and prints, per
geometry, the largest deviation between the paths at the two speeds and the smallest clearance.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import ChompGeometry, FinslerRepulsionGeometry, RepulsionGeometry

CENTER, RADIUS = (0.0, 0.0), 1.0
START_X, START_Y = -4.0, np.r_[-np.linspace(1.65, 0.15, 6), np.linspace(0.15, 1.65, 6)]
ARC_LENGTH, DT = 8.0, 0.01
GEOMETRIES = {  # name: (geometry, the paper's two speeds)
    "eq. 119: repulsion": (RepulsionGeometry(CENTER, RADIUS), (1.5, 0.75)),
    "eq. 120: CHOMP-like": (ChompGeometry(CENTER, RADIUS), (0.75, 0.375)),
    "eq. 121: Finsler repulsion": (FinslerRepulsionGeometry(CENTER, RADIUS), (1.5, 0.75)),
}


def with_arc_length(accel):
    """The system qdd = accel(q, qd) on (q, s) with its arc length s as an extra coordinate: s_dd = qd . qdd / |qd|."""

    def augmented(z: Tensor, zd: Tensor) -> Tensor:
        qd = zd[:, :-1]
        qdd = accel(z[:, :-1], qd)
        sdd = (qd * qdd).sum(-1, keepdim=True) / torch.sqrt((qd * qd).sum(-1, keepdim=True))
        return torch.cat([qdd, sdd], -1)

    return augmented


def trace_path(accel, q0: Tensor, qd0: Tensor, dt: float, steps: int) -> tuple[Tensor, Tensor, Tensor]:
    """Positions (B, T, n), unit tangents (B, T, n) and arc lengths (B, T) of qdd = accel(q, qd) from (q0, qd0), RK4."""
    z0 = torch.cat([q0, torch.zeros_like(q0[:, :1])], -1)
    zd0 = torch.cat([qd0, torch.sqrt((qd0 * qd0).sum(-1, keepdim=True))], -1)
    zs, zds = tf.rollout(with_arc_length(accel), z0, zd0, dt, steps)
    tangent = zds[..., :-1] / torch.sqrt((zds[..., :-1] ** 2).sum(-1, keepdim=True))
    return zs[..., :-1], tangent, zs[..., -1]


def trace(geometry: tf.Geometry, speed: float, q0: Tensor, direction: Tensor, dt: float, length: float) -> tuple:
    """``trace_path`` of xdd + h2 = 0 from q0 at ``speed`` over a little more than ``length``."""
    steps = int(np.ceil(1.2 * length / speed / dt))  # the geometries slow particles down a little
    return trace_path(lambda q, qd: -geometry(q, qd), q0, speed * direction, dt, steps)


def resample(points: np.ndarray, tangents: np.ndarray, s: np.ndarray, stations: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of a path (T, 2) with unit tangents (T, 2) at arc lengths ``stations`` (S,)."""
    i = np.clip(np.searchsorted(s, stations, side="right") - 1, 0, len(s) - 2)
    h = s[i + 1] - s[i]
    t = ((stations - s[i]) / h)[:, None]
    h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * points[i] + h10 * h[:, None] * tangents[i] + h01 * points[i + 1] + h11 * h[:, None] * tangents[i + 1]


def path_deviation(run_a, run_b, length: float, stations: int) -> float:
    """Largest distance between two batches of paths (``trace_path`` outputs as numpy arrays) at common
    arc-length stations over the first ``length`` (or the shorter path's length)."""
    deviation = 0.0
    for b in range(run_a[0].shape[0]):
        grid = np.linspace(0.0, min(length, run_a[2][b, -1], run_b[2][b, -1]), stations)
        a, c = (resample(p[b], tan[b], s[b], grid) for p, tan, s in (run_a, run_b))
        deviation = max(deviation, float(np.abs(a - c).max()))
    return deviation


def compute(dt: float = DT, start_y=START_Y, stations: int = 2000, names=None, length: float = ARC_LENGTH) -> dict:
    """Per geometry: the paths at both speeds (numpy (B, T, 2)), the largest deviation between them at common
    arc-length stations, and the smallest clearance |q - center| - radius over both (float64)."""
    y0 = torch.as_tensor(start_y, dtype=torch.float64)
    q0 = torch.stack([torch.full_like(y0, START_X), y0], -1)
    direction = torch.tensor([1.0, 0.0], dtype=torch.float64).expand_as(q0)
    results = {}
    for name in names or GEOMETRIES:
        geometry, speeds = GEOMETRIES[name]
        runs = [[t.numpy() for t in trace(geometry, a, q0, direction, dt, length)] for a in speeds]
        deviation = path_deviation(runs[0], runs[1], length, stations)
        clearance = min(float((np.sqrt((p**2).sum(-1)) - RADIUS).min()) for p, _, _ in runs)
        results[name] = {
            "paths": [p for p, _, _ in runs],
            "lengths": [s for _, _, s in runs],
            "speeds": speeds,
            "deviation": deviation,
            "clearance": clearance,
        }
    return results


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.8), constrained_layout=True)
    for ax, (name, r) in zip(axes, results.items(), strict=True):
        for k, (paths, s) in enumerate(zip(r["paths"], r["lengths"], strict=True)):
            for b in range(paths.shape[0]):
                keep = s[b] <= ARC_LENGTH
                ax.plot(
                    paths[b, keep, 0],
                    paths[b, keep, 1],
                    color=f"C{b % 10}",
                    lw=3.0 if k == 0 else 1.0,
                    alpha=0.3 if k == 0 else 1.0,
                )
        ax.add_patch(plt.Circle(CENTER, RADIUS, color="0.3", alpha=0.35))
        ax.set(title=f"{name}\nspeeds {r['speeds'][0]} / {r['speeds'][1]}", xlim=(-4, 4), ylim=(-4, 4), aspect="equal")
        ax.text(-3.8, -3.8, f"max deviation {r['deviation']:.1e}", fontsize=8)
    fig.savefig(path, dpi=72)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # tiny batched LAPACK solves stall on a second, busy thread
    results = compute()
    for name, r in results.items():
        print(f"{name:28s} max path deviation {r['deviation']:.2e}   min clearance {r['clearance']:.3f}")
    plot(results, args.out / "fig1_path_consistency.png")
    print(f"wrote {args.out / 'fig1_path_consistency.png'}")


if __name__ == "__main__":
    main()
