"""Benchmark: PPO on PlanarArm-v0 (``configs/planar_arm_ppo.yaml``) with SB3 in one process vs RLlib sampling in the
driver and with 1 and 2 env runner processes, trained one after the other in this run (needs the rllib extra).

Every run trains the same config (128 sub-envs, 8192 steps per update, gSDE) with the same evaluation protocol
(200 fixed episodes every ``--every`` env steps). Reported: env steps per second of training (evaluations excluded;
RLlib counts transitions, not its reset steps), the median seconds of one update's sampling (all env runners, in
parallel) and learning (the PPO epochs in the driver), wall and CPU time (all processes) of the run, and the env
steps and training wall time (evaluations excluded, interpolated between curve points) to ``--success``.

    python -m bench.bench_rllib [--steps 600000] [--every 50000] [--success 0.8] [--runners 0 1 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import time
from pathlib import Path

import torch
from stable_baselines3 import PPO

import torchfabrics.train.callbacks as callbacks
from torchfabrics.train import load_config, steps_to, train
from torchfabrics.train.evaluation import read_csv
from torchfabrics.train.rllib_algos import rllib_engine


class PhaseTimer:
    """Exclusive seconds of each call of the patched functions, by phase (a call's time less that of the timed
    calls inside it: SB3 evaluates inside its rollouts)."""

    def __init__(self, targets: dict[str, list[tuple[object, str]]]):
        self.targets, self.calls = targets, {phase: [] for phase in targets}
        self.originals: list[tuple[object, str, object]] = []
        self.stack: list[float] = []

    def _wrap(self, phase: str, function):
        def timed(*args, **kwargs):
            self.stack.append(0.0)
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                self.calls[phase].append(elapsed - self.stack.pop())
                if self.stack:
                    self.stack[-1] += elapsed

        return timed

    def __enter__(self):
        for phase, places in self.targets.items():
            for owner, name in places:
                self.originals.append((owner, name, getattr(owner, name)))
                setattr(owner, name, self._wrap(phase, getattr(owner, name)))
        return self

    def __exit__(self, *_):
        for owner, name, original in reversed(self.originals):
            setattr(owner, name, original)


def phases() -> dict[str, list[tuple[object, str]]]:
    """Where each engine samples a rollout, updates the networks and evaluates the learning curve."""
    from ray.rllib.algorithms.ppo import ppo
    from ray.rllib.core.learner.learner_group import LearnerGroup

    return {
        "sample": [(PPO, "collect_rollouts"), (ppo, "synchronous_parallel_sample")],
        "learn": [(PPO, "train"), (LearnerGroup, "update")],
        "evaluate": [(callbacks, "evaluate")],
    }


def bench_run(overrides: list[str], run_dir: Path, success: float) -> dict:
    """Train ``planar_arm_ppo`` with ``overrides`` into a fresh ``run_dir``; the run's speed and time to ``success``."""
    shutil.rmtree(run_dir, ignore_errors=True)
    with PhaseTimer(phases()) as timer:
        start = time.perf_counter()
        summary = train(load_config("planar_arm_ppo", overrides), run_dir, progress_bar=False)
        total_wall = time.perf_counter() - start
    curve, evaluations = read_csv(run_dir / "curve.csv"), timer.calls["evaluate"]
    training = [row["wall_s"] - sum(evaluations[: i + 1]) for i, row in enumerate(curve)]  # evaluations excluded
    to_success = steps_to(curve, success)
    points = [{"steps": row["steps"], "train_s": t} for row, t in zip(curve, training, strict=True)]
    return {
        "steps": summary["steps"],
        "steps_per_s": summary["steps"] / training[-1],
        "sample_s": statistics.median(timer.calls["sample"]),
        "learn_s": statistics.median(timer.calls["learn"]),
        "wall_min": total_wall / 60,
        "cpu_min": summary["cpu_s"] / 60,
        "steps_to": to_success,
        "train_min_to": _interpolate(points, to_success) / 60,
        "final": summary["metrics"]["success"],
    }


def _interpolate(points: list[dict], steps: float) -> float:
    """Training seconds at ``steps`` env steps (linear between the curve points; nan if never reached)."""
    for before, after in zip(points, points[1:], strict=False):
        if before["steps"] <= steps <= after["steps"]:
            w = (steps - before["steps"]) / (after["steps"] - before["steps"])
            return before["train_s"] + w * (after["train_s"] - before["train_s"])
    return float("nan")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=600_000, help="env steps per run")
    p.add_argument("--every", type=int, default=50_000, help="env steps between learning-curve points")
    p.add_argument("--success", type=float, default=0.8, help="the success rate timed on the curve")
    p.add_argument("--runners", type=int, nargs="+", default=[0, 1, 2], help="RLlib env runner counts")
    p.add_argument("--out", default="outputs/bench_rllib", help="run directories (deleted and rewritten)")
    args = p.parse_args()
    torch.set_num_threads(1)
    rllib_engine().connect()
    common = [f"total_steps={args.steps}", f"eval.every={args.every}", "eval.episodes=200", "eval.final_episodes=200"]
    runs = {"sb3": ("SB3 (1 process)", common)}
    for n in args.runners:
        label = "RLlib, 0 env runners (the driver samples)" if n == 0 else f"RLlib, {n} env runner{'s' * (n > 1)}"
        runs[f"rllib{n}"] = (label, [*common, "engine=rllib", f"rllib.num_env_runners={n}"])
    print(f"torch {torch.__version__}, {os.cpu_count()} CPU cores, planar_arm_ppo, {args.steps:,} env steps per run\n")
    print(
        f"| engine | env steps | env-steps/s (training) | sampling s / update | learning s / update | wall (min) | "
        f"CPU (min, all processes) | env steps to {args.success:.0%} | training wall to {args.success:.0%} (min) | "
        "final success (200 ep.) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, (label, overrides) in runs.items():
        r = bench_run(overrides, Path(args.out) / name, args.success)
        reached = r["steps_to"] == r["steps_to"]
        to_steps = f"{r['steps_to']:,.0f}" if reached else "not reached"
        to_wall = f"{r['train_min_to']:.1f}" if reached else "—"
        print(
            f"| {label} | {r['steps']:,} | {r['steps_per_s']:,.0f} | {r['sample_s']:.2f} | {r['learn_s']:.2f} | "
            f"{r['wall_min']:.1f} | {r['cpu_min']:.1f} | {to_steps} | {to_wall} | {r['final']:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
