"""Report: what the safe step costs and what the hill-climbing adversary finds, as the README's Markdown tables.

1. Per env and documented option: the mixed-policy harness (``envs.harness.stress``) with the integration steps per
   substep of dt (1 = the step taken whole), the most in one env step, stalled rows, and violations.
2. The integration of one eager env step, safe steps vs the plain fixed-step loop they replaced (same fabric,
   inputs and substeps), measured side by side in one run.
3. ``envs.adversary.hill_climb`` over open-loop action sequences: the smallest clearance / margin it reaches vs
   the greedy policy's on the same scenes, and its violations.

    python -m bench.bench_safety
"""

from __future__ import annotations

import numpy as np
import torch

from torchfabrics.envs import PandaReachVectorEnv, PlanarArmVectorEnv, PointMassVectorEnv, ReachVectorEnv
from torchfabrics.envs.adversary import hill_climb
from torchfabrics.envs.harness import stress
from torchfabrics.envs.policies import mixed
from torchfabrics.integrate import INTEGRATORS, evaluate, safe_step

from .timing import medians

ENVS = {"PointMass-v0": PointMassVectorEnv, "PlanarArm-v0": PlanarArmVectorEnv, "PandaReach-v0": PandaReachVectorEnv}
ENVS["Reach-v0"] = ReachVectorEnv  # the UR5-like arm
ARMS = ("PandaReach-v0", "Reach-v0")  # fewer options and steps
OPTIONS = [{}, {"method": "euler"}, {"method": "rk4"}, {"rest_barrier": 0.0}, {"damping_minimum": 0.01}]


def plain_steps(task, state, inputs):
    """The fixed-step loop the safe step replaced: ``substeps`` integrator steps, no acceptance test."""
    cfg, q, qd = task.config, state.q, state.qd
    for _ in range(cfg.substeps):
        q, qd = INTEGRATORS[cfg.method](task.fabric, q, qd, cfg.dt, inputs, task.fabric(q, qd, **inputs))
    return q, qd


def safe_steps(task, state, inputs):
    """What an env step integrates now: the start's evaluation, then ``substeps`` safe steps."""
    cfg, q, qd = task.config, state.q, state.qd
    first = evaluate(task.fabric, q, qd, inputs)
    for _ in range(cfg.substeps):
        q, qd, first, _ = safe_step(task.fabric, q, qd, cfg.dt, cfg.method, task.safety, first, **inputs)
    return q, qd


def main() -> None:
    torch.set_num_threads(1)
    print("| env | option | env steps | violations | integration steps per substep (mean / max per env step) "
          "| rejected proposals per substep | stalled |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for name, env_class in ENVS.items():
        for option in OPTIONS if name not in ARMS else OPTIONS[:2]:
            n, steps = (256, 100) if name not in ARMS else (128, 50)
            env = env_class(num_envs=n, **option)
            r = stress(env, mixed(n, seed=1), steps, seed=3)
            per = r.substeps / max(r.steps, 1) / env.task.config.substeps
            rejected = r.rejected / max(r.steps, 1) / env.task.config.substeps
            label = ", ".join(f"{k}={v}" for k, v in option.items()) or "defaults"
            cells = [name, label, f"{r.steps:,}", r.violations, f"{per:.3f} / {r.max_substeps}", f"{rejected:.3f}"]
            print("| " + " | ".join(map(str, [*cells, r.stalled])) + " |", flush=True)
    print("\n| env (B = 256, eager, greedy action, 10th step of an episode) | plain fixed steps (ms CPU) "
          "| safe steps (ms CPU) | ratio |")
    print("|---|---:|---:|---:|")
    for name, env_class in ENVS.items():
        env = env_class(num_envs=256, max_episode_steps=1000)
        env.reset(seed=0)
        for _ in range(10):  # mid-episode states (the first step from rest rejects more: see the table above)
            env.step(np.zeros((256, env.task.action_dim)))
        task, state = env.task, env.state
        inputs = task.command(state, torch.zeros(256, task.action_dim, dtype=task.dtype)).inputs
        with torch.no_grad():  # CPU time of this thread: robust to the other core's load
            plain = medians(lambda t=task, s=state, i=inputs: plain_steps(t, s, i), 2.0)[1]
            safe = medians(lambda t=task, s=state, i=inputs: safe_steps(t, s, i), 2.0)[1]
        print(f"| {name} | {1e3 * plain:.2f} | {1e3 * safe:.2f} | {safe / plain:.2f} |", flush=True)
    print("\n| env | scenes x candidates | env steps | violations / raises | min clearance: greedy -> adversary |")
    print("|---|---:|---:|---:|---:|")
    for name, task_class, size in [("PointMass-v0", PointMassVectorEnv, (32, 60, 20, 24)),
                                   ("PlanarArm-v0", PlanarArmVectorEnv, (16, 60, 12, 16)),
                                   ("PandaReach-v0", PandaReachVectorEnv, (8, 30, 6, 12))]:
        scenes, horizon, rounds, population = size
        r = hill_climb(task_class(num_envs=1).task, scenes, horizon, rounds, population, seed=0)
        print(f"| {name} | {scenes} x {r.episodes // scenes} | {r.steps:,} | {r.violations} / {r.raises} | "
              f"{float(r.greedy.min()):.4g} -> {r.min_score:.4g} |", flush=True)


if __name__ == "__main__":
    main()
