"""Fig. 2 of the paper (Sec. 10.2): energization commutes with pullback.

The generator of eq. 122, h2 = |xd|^2 d_x psi(x) with psi = -1/2 |x|^2, lives in polar coordinates
x = (r, theta) of the plane, with the energy Le = 1/2 xd^T xd there. Two ways to run it on the plane q:

* leaf:  energize h2 with Le in polar coordinates, then pull the energized spec back to q;
* root:  pull h2 and Le back to q (a ``Fabric`` with one polar leaf), then energize at the root.

Thm. 6.1: for a full-rank map both give the same acceleration, hence the same paths. Eight particles start
at r = 1 around theta = 0 with speed 1, RK4, dt = 0.01, 2.5 s.

    python examples/fig2_energization_commutes.py --out outputs/

writes ``fig2_energization.png`` (root paths thick and faded, leaf paths thin on top) and prints the
largest acceleration difference over the visited states and the largest path difference.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import Polar

DT, DURATION, PARTICLES = 0.01, 2.5, 8


def geometry() -> tf.PotentialGeometry:
    """eq. 122: h2 = |xd|^2 d_x psi, psi = -1/2 |x|^2 (pushes r and |theta| up)."""
    return tf.PotentialGeometry(tf.FunctionPotential(lambda x: -0.5 * (x * x).sum(-1)))


def root_energized() -> tf.Fabric:
    """Pull the polar geometry and energy back, energize at the root: an unforced, undamped fabric."""
    return tf.Fabric([tf.Leaf(Polar(), tf.Euclidean(), geometry())])


def leaf_energized(polar: Polar | None = None, h2: tf.Geometry | None = None):
    """qdd(q, qd) (B, 2) of the generator energized with Le = 1/2 |xd|^2 in polar coordinates, then pulled back."""
    polar, h2 = polar or Polar(), h2 or geometry()

    def accel(q: Tensor, qd: Tensor) -> Tensor:
        lin = tf.linearize(polar, q, qd)
        x, J, Jdqd = lin.x, lin.J.dense(), lin.Jdqd
        xd = (J @ qd.unsqueeze(-1)).squeeze(-1)  # (B, 2)
        eye = torch.eye(2, dtype=q.dtype).expand(q.shape[0], 2, 2)
        energy = tf.spec.Spec(eye, torch.zeros_like(xd))  # Le = 1/2 |xd|^2: Me = I, fe = 0
        leaf = tf.spec.Spec(eye, h2(x, xd)).energize(energy, xd)
        return leaf.pull(J, Jdqd).accel()

    return accel


def starts() -> tuple[Tensor, Tensor]:
    """q0 on the unit circle at theta in [-0.6, 0.6], unit velocities at angles spread over a half turn."""
    theta = torch.linspace(-0.6, 0.6, PARTICLES, dtype=torch.float64)
    heading = torch.linspace(-0.5 * math.pi, 0.5 * math.pi, PARTICLES, dtype=torch.float64)
    q0 = torch.stack([theta.cos(), theta.sin()], -1)
    return q0, torch.stack([heading.cos(), heading.sin()], -1)


def compute(dt: float = DT, duration: float = DURATION) -> dict:
    """Paths both ways (B, T + 1, 2), the largest |qdd_leaf - qdd_root| over the root path's states and the
    largest distance between the two paths at equal times (float64)."""
    q0, qd0 = starts()
    steps = round(duration / dt)
    root, leaf = root_energized(), leaf_energized()
    q_root, qd_root = tf.rollout(root, q0, qd0, dt, steps)
    q_leaf, _ = tf.rollout(leaf, q0, qd0, dt, steps)
    states = q_root.reshape(-1, 2), qd_root.reshape(-1, 2)
    accel_error = float((root(*states) - leaf(*states)).abs().max())
    path_error = float((q_root - q_leaf).abs().max())
    return {"root": q_root.numpy(), "leaf": q_leaf.numpy(), "accel_error": accel_error, "path_error": path_error}


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.6, 4.2), constrained_layout=True)
    for b in range(result["root"].shape[0]):
        ax.plot(*result["root"][b].T, color=f"C{b}", lw=4, alpha=0.3, label="energized at the root" if b == 0 else None)
        ax.plot(*result["leaf"][b].T, color=f"C{b}", lw=1, label="energized in the leaf" if b == 0 else None)
    ax.plot(*result["root"][:, 0].T, "k.", ms=4)
    ax.set(aspect="equal", title=f"eq. 122 in polar coordinates\nmax path difference {result['path_error']:.1e}")
    ax.legend(loc="lower left", fontsize=8)
    fig.savefig(path, dpi=72)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # tiny batched LAPACK solves stall on a second, busy thread
    result = compute()
    print(f"commutation error: max |qdd_leaf - qdd_root| {result['accel_error']:.2e}")
    print(f"max path difference (equal times)          {result['path_error']:.2e}")
    plot(result, args.out / "fig2_energization.png")
    print(f"wrote {args.out / 'fig2_energization.png'}")


if __name__ == "__main__":
    main()
