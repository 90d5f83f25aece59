"""Report: what the safe step costs and what the hill-climbing adversary finds, as the README's Markdown tables.

1. Per env and documented option: the mixed-policy harness (``envs.harness.stress``) with the integration steps per
   substep of dt (1 = the step taken whole), the most in one env step, stalled rows, and violations.
2. The eager env step's median time, safe step vs the plain fixed-step loop it replaced (same fabric, same
   substeps, no tests), measured side by side in one run.
3. ``envs.adversary.hill_climb`` over open-loop action sequences: the smallest clearance / margin it reaches vs
   the greedy policy's on the same scenes, and its violations.

    python -m bench.bench_safety
"""

from __future__ import annotations

import torch

from torchfabrics.components import Spheres
from torchfabrics.envs import PandaReachVectorEnv, PlanarArmVectorEnv, PointMassVectorEnv
from torchfabrics.envs.adversary import hill_climb
from torchfabrics.envs.harness import stress
from torchfabrics.envs.policies import mixed
from torchfabrics.integrate import INTEGRATORS

from .timing import medians

ENVS = {"PointMass-v0": PointMassVectorEnv, "PlanarArm-v0": PlanarArmVectorEnv, "PandaReach-v0": PandaReachVectorEnv}
OPTIONS = [{}, {"method": "euler"}, {"method": "rk4"}, {"rest_barrier": 0.0}, {"damping_minimum": 0.01}]


def plain_step(task, state, action):
    """The fixed-step loop the safe step replaced: ``substeps`` integrator steps, no acceptance test."""
    cfg, scene = task.config, state.scene
    target = (scene.goal + cfg.target_scale * action).clamp(task.workspace_lo, task.workspace_hi)
    inputs = {"goal": target, "obstacles": Spheres(scene.centers, scene.radii, scene.mask)}
    q, qd = state.q, state.qd
    for _ in range(cfg.substeps):
        q, qd = INTEGRATORS[cfg.method](task.fabric, q, qd, cfg.dt, inputs, task.fabric(q, qd, **inputs))
    return q, qd


def main() -> None:
    torch.set_num_threads(1)
    print("| env | option | env steps | violations | integration steps per substep (mean / max per env step) "
          "| stalled |")
    print("|---|---|---:|---:|---:|---:|")
    for name, env_class in ENVS.items():
        for option in OPTIONS if name != "PandaReach-v0" else OPTIONS[:2]:
            n, steps = (256, 100) if name != "PandaReach-v0" else (128, 50)
            env = env_class(num_envs=n, **option)
            r = stress(env, mixed(n, seed=1), steps, seed=3)
            per = r.substeps / max(r.steps, 1) / env.task.config.substeps
            label = ", ".join(f"{k}={v}" for k, v in option.items()) or "defaults"
            print(f"| {name} | {label} | {r.steps:,} | {r.violations} | {per:.3f} / {r.max_substeps} | {r.stalled} |",
                  flush=True)
    print("\n| env (B = 256, eager, greedy action) | plain step (ms CPU) | safe step (ms CPU) | ratio |")
    print("|---|---:|---:|---:|")
    for name, env_class in ENVS.items():
        env = env_class(num_envs=256)
        env.reset(seed=0)
        task, state = env.task, env._state
        action = torch.zeros(256, task.action_dim, dtype=task.dtype)
        with torch.no_grad():  # CPU time of this thread: robust to the other core's load
            plain = medians(lambda t=task, s=state, a=action: plain_step(t, s, a), 2.0)[1]
            safe = medians(lambda t=task, s=state, a=action: t.step(s, a), 2.0)[1]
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
