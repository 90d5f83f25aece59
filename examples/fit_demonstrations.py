"""Learning fabric constants from demonstrations by backprop through rollouts (the differentiable fabric layer).

The Sec. 10.3 point-mass fabric (``torchfabrics.presets.point_mass_fabric``: base inertia, limits, here two
circular obstacles, attractor, switched damping, speed control) with hidden constants (``HIDDEN``) demonstrates
reaching a goal from 16 starts. A learner with the same structure but the default (paper) constants makes them
learnable (``torchfabrics.parameters.make_learnable``: each in [v / 5, 5 v] around its start value, so no step
of the optimizer can leave the theorems' conditions) and fits them by Adam on the mean squared position error of
its rollouts from the demonstrations' start states. Reports every constant's relative error and the trajectory
RMSE on the training and on 16 held-out demonstrations, before and after.

    python examples/fit_demonstrations.py --out outputs/fit          # ~3-5 min on 2 cores

writes ``fit_demonstrations.png`` (trajectories before/after, loss curve, constant errors) and prints the table.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import Spheres
from torchfabrics.parameters import constants, learnable_constants, make_learnable
from torchfabrics.presets import point_mass_fabric

D = torch.float64
GOAL = (-2.5, -2.0)  # m
CENTERS, RADII = ((0.2, 0.3), (-1.8, 1.2)), (0.9, 0.5)  # m
HIDDEN = {  # the demonstrator's constants (the learner starts at the paper's: 5, 0.01, 6.5, 0.25, 0.25, 2)
    "forcing.0.potential.k": 9.0,
    "damping.minimum": 0.04,
    "damping.gain": 3.0,
    "leaves.2.energy.lam": 0.6,
    "leaves.2.geometry.gain": 0.12,
    "speed.speed": 1.4,
}
FACTOR = 5.0  # learnable range [v / 5, 5 v] around the learner's start values


def scene(count: int, seed: int) -> tuple[Tensor, Tensor, dict]:
    """Starts (count, 2) uniform in [-3.5, 3.5]^2 at least 0.3 m from the obstacles, velocities in [-1, 1]^2 m/s,
    the goal and the obstacles."""
    g = torch.Generator().manual_seed(seed)
    centers, radii = torch.tensor(CENTERS, dtype=D), torch.tensor(RADII, dtype=D)
    q = torch.empty(0, 2, dtype=D)
    while q.shape[0] < count:
        c = 7.0 * torch.rand(4 * count, 2, generator=g, dtype=D) - 3.5
        free = (torch.cdist(c, centers) - radii > 0.3).all(-1)
        q = torch.cat([q, c[free]])[:count]
    qd = 2.0 * torch.rand(count, 2, generator=g, dtype=D) - 1.0
    obstacles = Spheres(centers.expand(count, -1, -1), radii.expand(count, -1))
    return q, qd, {"goal": torch.tensor(GOAL, dtype=D).expand(count, 2), "obstacles": obstacles}


@dataclass
class FitResult:
    names: list[str]
    hidden: dict[str, float]
    start: dict[str, float]
    learned: dict[str, float]
    losses: list[float]
    rmse: dict[str, float]  # train/held-out, before/after (m)
    trajectories: dict[str, Tensor]  # demo, before, after positions (B, T + 1, 2) on the training starts
    wall_s: float


def demonstrator() -> tf.Fabric:
    """The fabric with the hidden constants (fixed floats)."""
    fabric = point_mass_fabric().double()
    for name, (module, attr) in learnable_constants(fabric).items():
        if name in HIDDEN:
            setattr(module, attr, HIDDEN[name])
    return fabric


def rmse(a: Tensor, b: Tensor) -> float:
    return float(((a - b) ** 2).sum(-1).mean().sqrt())


def fit(
    iterations: int = 150, steps: int = 300, count: int = 16, dt: float = 0.01, lr: float = 0.1, log=None
) -> FitResult:
    """Generate demonstrations, fit the learner, measure."""
    start_time = time.perf_counter()
    teacher, learner = demonstrator(), point_mass_fabric().double()
    names = make_learnable(learner, factor=FACTOR, names=list(HIDDEN))
    rollout_of = lambda fabric: tf.FabricLayer(fabric, steps=steps, dt=dt, method="semi_implicit")  # noqa: E731
    train, held_out = scene(count, seed=0), scene(count, seed=1)
    with torch.no_grad():
        demos = {
            "train": rollout_of(teacher)(train[0], train[1], **train[2])[0],
            "held_out": rollout_of(teacher)(held_out[0], held_out[1], **held_out[2])[0],
        }
    layer = rollout_of(learner)

    def errors(tag: str) -> dict[str, float]:
        with torch.no_grad():
            return {
                f"{split}_{tag}": rmse(layer(s[0], s[1], **s[2])[0], demos[split])
                for split, s in (("train", train), ("held_out", held_out))
            }

    start = {k: float(v.detach()) for k, v in constants(learner).items()}
    measured = errors("before")
    with torch.no_grad():
        before = layer(train[0], train[1], **train[2])[0]
    opt = torch.optim.Adam(learner.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, iterations, eta_min=lr / 100)
    losses = []
    for it in range(iterations):
        qs, _ = layer(train[0], train[1], **train[2])
        loss = ((qs - demos["train"]) ** 2).sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
        losses.append(float(loss.detach()))
        if log is not None and (it % 10 == 0 or it == iterations - 1):
            log(f"iteration {it + 1:4d}  loss {losses[-1]:.3e}")
    measured |= errors("after")
    with torch.no_grad():
        after = layer(train[0], train[1], **train[2])[0]
    learned = {k: float(v.detach()) for k, v in constants(learner).items()}
    return FitResult(
        names,
        dict(HIDDEN),
        start,
        learned,
        losses,
        measured,
        {"demo": demos["train"], "before": before, "after": after},
        time.perf_counter() - start_time,
    )


def relative_error(value: float, truth: float) -> float:
    return abs(value - truth) / truth


def plot(result: FitResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    ax = axes[0]
    for c, r in zip(CENTERS, RADII, strict=True):
        ax.add_patch(plt.Circle(c, r, color="0.8"))
    for i in range(result.trajectories["demo"].shape[0]):
        for key, style in (
            ("demo", dict(color="k", lw=1.5)),
            ("before", dict(color="C3", lw=0.8, ls="--")),
            ("after", dict(color="C0", lw=0.8)),
        ):
            xy = result.trajectories[key][i]
            ax.plot(xy[:, 0], xy[:, 1], label=key if i == 0 else None, **style)
    ax.plot(*GOAL, "k*", ms=10)
    ax.set_aspect("equal")
    ax.set_xlim(-4, 4)
    ax.set_ylim(-4, 4)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title("demonstrations vs learner (training starts)")
    axes[1].semilogy(result.losses)
    axes[1].set_xlabel("Adam iteration")
    axes[1].set_ylabel("mean squared position error (m²)")
    axes[1].set_title("trajectory loss")
    labels = [n.replace("leaves.2.", "obstacle ").replace("forcing.0.potential.", "attractor ") for n in result.names]
    x = torch.arange(len(result.names))
    axes[2].bar(x - 0.2, [relative_error(result.start[n], result.hidden[n]) for n in result.names], 0.4, label="before")
    axes[2].bar(
        x + 0.2, [relative_error(result.learned[n], result.hidden[n]) for n in result.names], 0.4, label="after"
    )
    axes[2].set_xticks(x, labels, rotation=30, ha="right", fontsize=7)
    axes[2].set_yscale("log")
    axes[2].set_ylabel("relative error of the constant")
    axes[2].legend(fontsize=7)
    axes[2].set_title("recovered constants")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("outputs/fit"))
    parser.add_argument("--iterations", type=int, default=150)
    parser.add_argument("--steps", type=int, default=300, help="rollout steps of dt = 0.01 s")
    args = parser.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    result = fit(args.iterations, args.steps, log=print)
    print("\n| constant | hidden | start | learned | rel. error before | rel. error after |")
    print("|---|---|---|---|---|---|")
    for n in result.names:
        h, s, v = result.hidden[n], result.start[n], result.learned[n]
        print(f"| {n} | {h:g} | {s:.4g} | {v:.4g} | {relative_error(s, h):.2e} | {relative_error(v, h):.2e} |")
    r = result.rmse
    print(
        f"\ntrajectory RMSE (m): training {r['train_before']:.3e} -> {r['train_after']:.3e} "
        f"({r['train_before'] / r['train_after']:.0f}x), held-out {r['held_out_before']:.3e} -> "
        f"{r['held_out_after']:.3e} ({r['held_out_before'] / r['held_out_after']:.0f}x); {result.wall_s:.0f} s"
    )
    plot(result, args.out / "fit_demonstrations.png")


if __name__ == "__main__":
    main()
