"""Fig. 3 of the paper (Sec. 10.3): five point-mass fabrics built layer by layer, nominal and optimized.

Rows (each adds one layer to the previous): baseline (base inertia, flat geometry); + joint limits at
+-4; + a circular obstacle; + 20 random vortices; + the attractor geometry. 14 particles start at
q0 = (2, 3) with speed 1.5, directions evenly spaced over 2 pi (a quarter step off the axes, see
``initial_state``); RK4, dt = 0.01, 16 s.

The nominal column traces the paths of the unforced fabric, i.e. of its geometry qdd = -h(q, qd)
(``Fabric.geometry``, Prop. 6.2). Any time parametrization qdd = -h + alpha qd runs the same paths; we use
alpha = min(0, qd.h / |qd|^2) (``path_accel``): the speed never grows, where the raw geometry would speed
up without bound in finite time (the attractor geometry, |xd|^2 growth), and the geometry's own slow-down
at the barriers is kept, so a path that runs into a limit corner stalls there (as in the paper) instead of
reaching it. (The energized fabric runs these paths at the speed that conserves its energy; with the
paper's limit metric lam / x that speed falls only like sqrt(x), so it reaches a corner in finite time.)
The optimized column forces the energized fabric with the attractor toward (-2.5, -3.75), with damping
and speed control (constants of Sec. 10.3.1).

The obstacle is the unit circle at the origin: the goal is -1.25 q0, so the straight line from the start
to the goal runs through its centre, and the nominal particle launched at 237.9 degrees passes 0.10 from
the centre (heads into it).

    python examples/fig3_point_mass_layers.py --out outputs/

writes ``fig3_point_mass.png`` (a 5 x 2 grid like the paper's) and prints, per row and column, the largest
final distance to the goal, the largest final speed, the smallest limit margin and obstacle clearance.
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
    SphereObstacles,
    Spheres,
    Vortices,
    attractor,
)

START, GOAL, SPEED = (2.0, 3.0), (-2.5, -3.75), 1.5  # Sec. 10.3.1
LIMIT = 4.0  # limits at +-4 on both coordinates (Sec. 10.3.3)
OBSTACLE = ((0.0, 0.0), 1.0)  # centre, radius
# 20 vortices, centres uniform in the limit box, f ~ U(2, 10), r = 1. The paper gives no mass m: with m = 1
# (metric up to 2, twice the base inertia) particles circle inside some vortices for more than the 16 s
VORTEX_COUNT, VORTEX_SEED, VORTEX_MASS = 20, 0, 0.25
DT, DURATION, PARTICLES = 0.01, 16.0, 14
ROWS = ("baseline", "limits", "obstacle", "vortices", "attractor geometry")


def vortices() -> Vortices:
    """The fixed random vortex field (seeded)."""
    generator = torch.Generator().manual_seed(VORTEX_SEED)
    return Vortices.random(VORTEX_COUNT, (-LIMIT, -LIMIT), (LIMIT, LIMIT), generator=generator, mass=VORTEX_MASS)


def fabrics() -> dict[str, tuple[tf.Fabric, tf.Fabric]]:
    """Row name -> (nominal, optimized) fabrics sharing the same leaves."""
    goal_map = GoalOffset()
    att_leaf, att_force = attractor(goal_map, k=5.0, a=10.0, m_hi=2.0, m_lo=0.3, a_m=0.75)
    barrier = dict(lam=0.25, a1=0.4, a2=0.2, a3=20.0, a4=5.0, metric="paper", rest=None)  # the paper's lam / x
    layers = [
        [BaseInertia(scale=1.0), att_leaf],
        [JointLimits([-LIMIT, -LIMIT], [LIMIT, LIMIT], **barrier)],
        [SphereObstacles(dim=2, **barrier)],
        [vortices()],
        [AttractorGeometry(goal_map, gain=7.0, m_hi=1.0, m_lo=0.0, rate=25.0, radius=5.0, k=1.0, a=1.0)],
    ]
    damping = tf.Damping(minimum=0.01, gain=6.5, map=goal_map, rate=0.5, radius=1.5)
    speed = tf.SpeedControl(speed=2.0)
    out, leaves = {}, []
    for name, layer in zip(ROWS, layers, strict=True):
        leaves = leaves + layer
        out[name] = (tf.Fabric(leaves), tf.Fabric(leaves, [att_force], damping, speed))
    return out


def path_accel(fabric: tf.Fabric):
    """qdd = -h + min(0, qd.h / |qd|^2) qd: the fabric geometry's paths at a speed that never grows."""

    def accel(q: Tensor, qd: Tensor, **inputs: Tensor) -> Tensor:
        a = fabric.geometry(q, qd, **inputs)  # -h, (B, 2)
        along = (a * qd).sum(-1) / (qd * qd).sum(-1).clamp_min(torch.finfo(qd.dtype).tiny)  # (B,)
        return a - along.clamp_min(0).unsqueeze(-1) * qd

    return accel


def initial_state(particles: int = PARTICLES, dtype=torch.float64) -> tuple[Tensor, Tensor]:
    """q (B, 2) all at START, qd (B, 2) of norm SPEED in evenly spaced directions (k + 1/4) 2 pi / B.

    The quarter-step turn keeps every direction off the axes: a particle launched exactly along an axis
    meets a limit head-on with zero tangential speed, the one case in which the energized barrier reaches
    the boundary in finite time (its metric lam / x has finite length to x = 0), so a time step crosses it.
    """
    angles = (torch.arange(particles, dtype=dtype) + 0.25) * (2 * torch.pi / particles)
    q = torch.tensor(START, dtype=dtype).expand(particles, 2).clone()
    return q, SPEED * torch.stack([angles.cos(), angles.sin()], -1)


def inputs(batch: int, dtype=torch.float64) -> dict:
    """Per-call inputs of every row: the goal (B, 2) and the obstacle (``Spheres``)."""
    (cx, cy), r = OBSTACLE
    centers = torch.tensor([cx, cy], dtype=dtype).expand(batch, 1, 2)
    return {
        "goal": torch.tensor(GOAL, dtype=dtype).expand(batch, 2),
        "obstacles": Spheres(centers, r * torch.ones(batch, 1, dtype=dtype)),
    }


def compute(duration: float = DURATION, dt: float = DT, particles: int = PARTICLES) -> dict:
    """Rollouts: {row: {"nominal" | "optimized": (q (B, T+1, 2), qd (B, T+1, 2))}}."""
    q, qd = initial_state(particles)
    given, steps = inputs(particles), round(duration / dt)
    results = {}
    with torch.no_grad():
        for name, pair in fabrics().items():
            results[name] = {}
            nominal, optimized = pair
            used = {k: given[k] for k in optimized.inputs}
            results[name]["nominal"] = tf.rollout(path_accel(nominal), q, qd, dt, steps, method="rk4", **used)
            results[name]["optimized"] = tf.rollout(optimized, q, qd, dt, steps, method="rk4", **used)
    return results


def summary(results: dict) -> dict:
    """{(row, column): numbers} measured over the whole trajectories (every RK4 step)."""
    goal, (center, radius) = torch.tensor(GOAL, dtype=torch.float64), OBSTACLE
    out = {}
    for name, columns in results.items():
        for column, (qs, qds) in columns.items():
            out[name, column] = {
                "final_distance": float((qs[:, -1] - goal).norm(dim=-1).max()),
                "final_speed": float(qds[:, -1].norm(dim=-1).max()),
                "limit_margin": float((LIMIT - qs.abs()).min()),
                "obstacle_clearance": float(((qs - torch.tensor(center)).norm(dim=-1) - radius).min()),
            }
    return out


def plot(results: dict, path: Path) -> None:
    """A 5 x 2 grid: rows as ROWS, columns nominal / optimized (the paper's Fig. 3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    field = vortices()
    fig, axes = plt.subplots(len(ROWS), 2, figsize=(6.4, 15.0))
    colors = plt.get_cmap("hsv")(torch.linspace(0, 0.93, PARTICLES).numpy())
    for i, name in enumerate(ROWS):
        for j, column in enumerate(("nominal", "optimized")):
            ax, qs = axes[i, j], results[name][column][0]
            if i >= 1:
                ax.add_patch(plt.Rectangle((-LIMIT, -LIMIT), 2 * LIMIT, 2 * LIMIT, fill=False, color="0.3", lw=1))
            if i >= 2:
                ax.add_patch(plt.Circle(OBSTACLE[0], OBSTACLE[1], color="0.75"))
            if i >= 3:
                for c in field.energy.weight.switch.centers.tolist():
                    ax.add_patch(plt.Circle(c, 1.0, fill=False, ls=":", color="0.6", lw=0.7))
            for b in range(qs.shape[0]):
                ax.plot(qs[b, :, 0], qs[b, :, 1], color=colors[b], lw=0.9)
            ax.plot(*START, "ko", ms=3)
            if column == "optimized":
                ax.plot(*GOAL, "k*", ms=7)
            ax.set(xlim=(-6, 6), ylim=(-6, 6), xticks=[], yticks=[], aspect="equal")
            ax.set_title(f"{name}: {column}", fontsize=8)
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
    for (name, column), row in numbers.items():
        print(f"{name:>18} {column:>9}: " + "  ".join(f"{k} {v:.3g}" for k, v in row.items()))
    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, args.out / "fig3_point_mass.png")
    return numbers


if __name__ == "__main__":
    main()
