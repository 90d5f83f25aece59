"""The reported comparison of action spaces: PPO setting the fabric's target vs PPO through the baselines without a
fabric (raw accelerations, joint targets under PD, end-effector steps under IK and PD) vs the greedy fabric policy,
over seeds, on PlanarArm-v0 (and PandaReach-v0 when it is registered).

    python -m torchfabrics.train results --seeds 3            # resumable: finished runs are reused

writes ``OUT/<config>/seed<k>/`` run directories, ``OUT/results.md`` (the tables), ``OUT/results.csv`` (one
row per run and greedy policy) and ``OUT/curves.png`` (success vs env steps).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from torchfabrics.envs import ENVS
from torchfabrics.envs.core import BASELINE_MODES

from .compare import Run, greedy_metrics, group_runs, load_run, plot_curves, steps_to, table
from .config import load_config
from .evaluation import write_csv
from .training import train

log = logging.getLogger(__name__)

PLANAR = ("planar_arm_ppo", *(f"planar_arm_ppo_{mode}" for mode in BASELINE_MODES))  # configs <env>_ppo_<mode>
PANDA = ("panda_reach_ppo", *(f"panda_reach_ppo_{mode}" for mode in BASELINE_MODES))
THRESHOLD = 0.8  # success rate of the sample-efficiency number


def default_configs() -> list[str]:
    """The PlanarArm configs, and the Panda ones once ``torchfabrics/PandaReach-v0`` is registered."""
    return [*PLANAR, *(PANDA if "torchfabrics/PandaReach-v0" in ENVS else ())]


def run_all(
    configs: Sequence[str], seeds: Sequence[int], out: Path, overrides: Sequence[str] = (), progress_bar: bool = True
) -> list[Run]:
    """Train (or reuse) every config x seed into ``out/<config>/seed<k>``; returns the finished runs."""
    runs = []
    for name in configs:
        for seed in seeds:
            config = load_config(name, [*overrides, f"seed={seed}"])
            summary = train(config, out / config.name / f"seed{seed}", progress_bar=progress_bar)
            minutes = summary["wall_s"] / 60, summary["cpu_s"] / 60
            log.info("%s seed %d: %.1f min wall (%.1f min CPU)", name, seed, *minutes)
            runs.append(load_run(out / config.name / f"seed{seed}"))
    return runs


def report(runs: Sequence[Run], out: Path) -> str:
    """Write ``results.md``, ``results.csv`` and ``curves.png`` to ``out``; returns the Markdown."""
    groups = group_runs(runs)
    greedy = greedy_metrics(runs)
    text = [
        "Final evaluation: deterministic policy on the same seeded episodes for every agent "
        f"({runs[0].config.eval.final_episodes} per run); mean ± sample std over training seeds.",
        "",
        table({**groups, **{label: [m] for label, m in greedy.items()}}, THRESHOLD),
        "",
        "| run | seed | steps | wall-clock (min) | CPU (min) | success | steps to 80 % |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    rows = []
    for run in runs:
        s = run.summary
        to80 = steps_to(run.curve, THRESHOLD)
        text.append(
            f"| {s['name']} | {s['seed']} | {s['steps']:,} | {s['wall_s'] / 60:.1f} | {s['cpu_s'] / 60:.1f} | "
            f"{s['metrics']['success']:.3f} | {'—' if to80 != to80 else f'{to80:,.0f}'} |"
        )
        rows.append({"name": s["name"], "seed": s["seed"], "steps": s["steps"], "wall_s": s["wall_s"]} | s["metrics"])
    for label, m in greedy.items():
        rows.append({"name": label, "seed": "", "steps": 0, "wall_s": 0.0} | m.row())
    markdown = "\n".join(text) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.md").write_text(markdown)
    write_csv(out / "results.csv", rows)
    plot_curves(groups, greedy, out / "curves.png")
    return markdown
