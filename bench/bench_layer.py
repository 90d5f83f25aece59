"""Benchmark: the cost of differentiable rollouts through ``FabricLayer`` (float32, PlanarArm-v0's fabric).

For rollouts of T semi-implicit steps from B seeded env states (the env's fabric: limits, 9 link points vs 6
circles, floor, posture, attractor, damping, speed control), and the loss sum |q_T|^2:
the median wall time of the forward pass alone (no grad), of forward + backward, and the bytes of tensors
autograd keeps for the backward pass (counted with saved-tensor hooks; with checkpointing, what stays
stored between the forward and the backward pass), for plain backprop, ``checkpoint_every=10`` and
``truncate_every=10``. Prints a Markdown table.

    python -m bench.bench_layer [--threads 1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import Spheres
from torchfabrics.envs import PlanarArmTask
from torchfabrics.envs.rng import episode_key

CASES = ((64, 25), (64, 100), (256, 100))  # (B, T)
VARIANTS = {"plain": {}, "checkpoint 10": {"checkpoint_every": 10}, "truncate 10": {"truncate_every": 10}}


def saved_bytes(fn) -> tuple[object, int]:
    """``fn()``'s result and the bytes of the distinct storages autograd saved for the backward pass."""
    seen: dict[int, int] = {}

    def pack(t: Tensor) -> Tensor:
        storage = t.untyped_storage()
        seen[storage.data_ptr()] = storage.nbytes()
        return t

    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        out = fn()
    return out, sum(seen.values())


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    task = PlanarArmTask()
    print(f"torch {torch.__version__}, {args.threads} thread(s), float32, median of {args.repeats}\n")
    print("| B | T | variant | forward (ms/step) | forward + backward (ms/step) | backward / forward | saved (MB) |")
    print("|---|---|---|---|---|---|---|")
    for B, T in CASES:
        state, _ = task.reset(episode_key(torch.arange(B), torch.zeros(B, dtype=torch.int64)))
        scene = state.scene
        inputs = {"goal": scene.goal, "obstacles": Spheres(scene.centers, scene.radii, scene.mask)}
        qd = torch.full_like(state.q, 0.1)
        forward_s = None
        for name, options in VARIANTS.items():
            layer = tf.FabricLayer(task.fabric, steps=T, dt=task.config.dt, **options)
            goal = inputs["goal"].clone().requires_grad_()

            def loss(layer=layer, goal=goal, q=state.q, qd=qd, obstacles=inputs["obstacles"]):
                qs, _ = layer(q, qd, goal=goal, obstacles=obstacles)
                return (qs[:, -1] ** 2).sum()

            if forward_s is None:
                with torch.no_grad():
                    forward_s = median_time(loss, args.repeats)
            total_s = median_time(lambda loss=loss: loss().backward(), args.repeats)
            _, stored = saved_bytes(loss)
            print(
                f"| {B} | {T} | {name} | {1e3 * forward_s / T:.2f} | {1e3 * total_s / T:.2f} | "
                f"{(total_s - forward_s) / forward_s:.1f} | {stored / 2**20:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
