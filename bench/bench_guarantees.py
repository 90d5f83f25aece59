"""Report: the fabric's guarantees and the greedy baseline per env, as the README's Markdown table.

The same runs as ``tests/test_envs_guarantees.py``, ``tests/test_envs_baselines.py`` and ``tests/test_envs_panda.py``
(which assert on them): >= 1e5 env steps of mixed uniform, bang-bang and adversarial actions in target mode
and a quarter of that in acceleration mode (``envs.policies.mixed``); the first episodes of seeds 11.. under the
greedy policy (target = goal) and, on trap scenes only, under a scripted detour (none for Reach-v0, whose walls
stand across any start-goal segment).

With ``--modes``: instead, every action mode of every env under the same mix, the fabric modes for >= 1e5 env steps
(the potential mode on the arms), the baselines without a fabric (acceleration, joint_pd, ee_delta) for a quarter.

    python -m bench.bench_guarantees [--modes [MODE ...]]
"""

from __future__ import annotations

import argparse
import functools

import torch

from torchfabrics.envs import PandaReachVectorEnv, PlanarArmVectorEnv, PointMassVectorEnv, ReachVectorEnv
from torchfabrics.envs.core import ACTION_MODES, BASELINE_MODES
from torchfabrics.envs.harness import first_episode_success, stress
from torchfabrics.envs.policies import greedy, lift_detour, mixed, waypoint

# env: (vector env, stress num_envs, stress vector steps, baseline num_envs, detour policy)
CASES = {
    "PointMass-v0": (PointMassVectorEnv, 1024, 100, 1024, waypoint),
    "PlanarArm-v0": (PlanarArmVectorEnv, 512, 200, 256, functools.partial(waypoint, prefer=(0.0, 1.0))),
    "PandaReach-v0": (PandaReachVectorEnv, 1024, 100, 256, lift_detour),
    "Reach-v0 (UR5-like)": (ReachVectorEnv, 1024, 100, 256, None),
}


def modes(names: list[str]) -> None:
    """The harness in each action mode of ``names`` on every env, as a Markdown table."""
    print("| env | action mode | env steps | violating steps / fabric raises | min clearance / limit margin |")
    print("|---|---|---:|---:|---:|")
    for name, (env_class, n, steps, *_) in CASES.items():
        for mode in names:
            if mode == "potential" and env_class is PointMassVectorEnv:
                continue  # a point has no posture term to weight (the mode is refused)
            r = stress(env_class(num_envs=n, action_mode=mode), mixed(n, seed=1),
                       steps // 4 if mode in BASELINE_MODES else steps, seed=3)  # fmt: skip
            print(f"| {name} | {mode} | {r.steps:,} | {r.violations:,} ({100 * r.violations / r.steps:.1f} %) / "
                  f"{r.raises} | {r.min_clearance:.3g} / {r.min_limit_margin:.3g} |", flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", nargs="*", choices=ACTION_MODES, help="the per-mode table (no names: every mode)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.modes is not None:
        return modes(args.modes or list(ACTION_MODES))
    columns = ["env", "steps (target)", "violations / fabric raises", "min clearance / limit margin"]
    columns += ["steps (acceleration)", "violating steps (acceleration)", "greedy success", "greedy on traps"]
    print("| " + " | ".join([*columns, "scripted detour on traps"]) + " |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, (env_class, n, steps, n_base, detour) in CASES.items():
        fabric = stress(env_class(num_envs=n), mixed(n, seed=1), steps, seed=3)
        raw = stress(env_class(num_envs=n, action_mode="acceleration"), mixed(n, seed=1), steps // 4, seed=3)
        success, trap = first_episode_success(env_class(num_envs=n_base), greedy, seed=11)
        if detour is not None:
            solved, _ = first_episode_success(env_class(num_envs=n_base, trap_fraction=1.0), detour, seed=11)
        print(
            f"| {name} | {fabric.steps:,} | {fabric.violations} / {fabric.raises} | "
            f"{fabric.min_clearance:.3g} / {fabric.min_limit_margin:.3g} | {raw.steps:,} | "
            f"{raw.violations:,} ({100 * raw.violations / raw.steps:.1f} %) | {100 * success.mean():.1f} % | "
            f"{100 * success[trap].mean():.1f} % | {'—' if detour is None else f'{100 * solved.mean():.1f} %'} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
