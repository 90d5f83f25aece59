"""Benchmark: env steps per second of the native vector envs at num_envs = 1, 16, 256, 4096 (float32).

Each env runs with its default substeps (fabric evaluations per env step, semi-implicit Euler) and uniform
random actions in "target" mode; autoreset included. Also times one fabric evaluation at the same batch
size (the cost per substep) and prints Markdown tables of medians (wall and thread CPU time; the box is
shared, CPU time is the steadier number). Targets (issue 11): PointMass >= 1 M env-steps/s at 4096 envs;
PandaReach >= 50 k env-steps/s at 4096 envs and >= 25 k at 256; the compiled step at least as fast as the eager one
at every size.

    python -m bench.bench_envs [--threads 1] [--seconds 1.0] [--sizes 1 16 256 4096] [--eager-only]

Every env and size is timed eager and with the opt-in ``torch.compile``d step (``compile=True``; tens of seconds
of compilation per env and size, not counted); ``--eager-only`` skips the compiled rows.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from bench.timing import medians
from torchfabrics.components import Spheres
from torchfabrics.envs import PandaReachVectorEnv, PlanarArmVectorEnv, PointMassVectorEnv

ENVS = {"PointMass-v0": PointMassVectorEnv, "PlanarArm-v0": PlanarArmVectorEnv, "PandaReach-v0": PandaReachVectorEnv}


def bench_env(env_class, num_envs: int, seconds: float, compile: bool = False) -> dict:
    env = env_class(num_envs=num_envs, compile=compile)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(16)]
    counter = iter(range(10**9))

    def env_step():
        env.step(actions[next(counter) % 16])

    for _ in range(3 if compile else 0):  # the eager first step, then the compilation
        env_step()
    step_wall, step_cpu = medians(env_step, seconds)
    state, task = env.state, env.task
    scene = state.scene
    obstacles = Spheres(scene.centers, scene.radii, scene.mask)

    def fabric_eval():
        task.fabric(state.q, state.qd, goal=scene.goal, obstacles=obstacles)

    eval_wall, eval_cpu = medians(fabric_eval, seconds / 2)
    substeps = task.config.substeps
    return {
        "substeps": substeps,
        "step_ms": 1e3 * step_wall,
        "step_cpu_ms": 1e3 * step_cpu,
        "steps_per_s": num_envs / step_wall,
        "eval_ms": 1e3 * eval_wall,
        "fabric_share": substeps * eval_wall / step_wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=1.0, help="time budget per measurement")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 4096])
    parser.add_argument("--eager-only", action="store_true", help="skip the compiled step")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), float32, medians\n")
    print("| env | step | num_envs | substeps | ms / env step | ms (CPU) | env-steps/s | ms / fabric eval | fabric % |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for compile in (False,) if args.eager_only else (False, True):
        for name, env_class in ENVS.items():
            for n in args.sizes:
                r = bench_env(env_class, n, args.seconds, compile)
                share = "—" if compile else f"{100 * r['fabric_share']:.0f} %"  # eager fabric vs compiled step
                print(
                    f"| {name} | {'compiled' if compile else 'eager'} | {n} | {r['substeps']} | {r['step_ms']:.2f} | "
                    f"{r['step_cpu_ms']:.2f} | "
                    f"{r['steps_per_s']:,.0f} | {r['eval_ms']:.2f} | {share} |",
                    flush=True,
                )
    print("\nfabric % = substeps x (one fabric evaluation) / (one env step); the rest is the env's own work")
    print("(observation, clearance and limit measurements per substep, reward, autoreset, numpy conversion);")
    print("the fabric evaluation is the eager one in every row. Compiled rows exclude the compilation.")


if __name__ == "__main__":
    main()
