"""Compare finished runs with each other and with the greedy policy: a Markdown table (mean +- std over
seeds), sample efficiency (env steps to a success rate) and learning-curve plots."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import RunConfig, load_config
from .evaluation import GREEDY, Metrics, evaluate, read_csv

COLUMNS = {  # Metrics field -> (header, format)
    "success": ("success", "{:.3f}"),
    "collision": ("collision", "{:.3f}"),
    "violation": ("limit violation", "{:.3f}"),
    "time_to_goal": ("time to goal (s)", "{:.2f}"),
    "min_clearance": ("min clearance (m)", "{:.3f}"),
    "ep_return": ("return", "{:.1f}"),
    "action_roughness": ("action roughness", "{:.3f}"),
}


@dataclass(frozen=True)
class Run:
    """A finished run directory: its config, summary (incl. final metrics) and learning curve."""

    config: RunConfig
    summary: dict[str, Any]
    curve: list[dict[str, Any]]
    path: Path


def load_run(path: Path) -> Run:
    """The finished run in ``path`` (raises ValueError if it has no ``summary.json``)."""
    path = Path(path)
    if not (path / "summary.json").exists():
        raise ValueError(f"{path} is not a finished run (no summary.json); train it first")
    curve = read_csv(path / "curve.csv") if (path / "curve.csv").exists() else []
    return Run(load_config(path / "config.yaml"), json.loads((path / "summary.json").read_text()), curve, path)


def steps_to(curve: Sequence[dict[str, Any]], threshold: float, key: str = "success") -> float:
    """Env steps at which ``curve``'s ``key`` reaches ``threshold`` to stay: the first evaluation after training
    started (steps > 0) from which every later one is >= ``threshold``, interpolated linearly from the evaluation
    before it where that one is below (nan if the last evaluation is below: a run that falls back never reached it;
    an untrained policy's score at step 0 counts for nothing)."""
    rows = list(curve)
    k = len(rows)
    while k > 0 and rows[k - 1][key] >= threshold:  # rows[k:] all reach it
        k -= 1
    while k < len(rows) and rows[k]["steps"] <= 0:
        k += 1
    if k == len(rows):
        return math.nan
    first = rows[k]
    if k == 0 or rows[k - 1][key] >= threshold:  # nothing below before it (a step-0 score at the threshold)
        return float(first["steps"])
    previous = rows[k - 1]
    w = (threshold - previous[key]) / (first[key] - previous[key])
    return float(previous["steps"] + w * (first["steps"] - previous["steps"]))


def spread(values: Sequence[float], fmt: str) -> str:
    """``"mean ± std"`` of ``values`` (sample std over seeds; a single value alone; nan ignored, counted)."""
    finite = [v for v in values if not math.isnan(v)]
    if not finite:
        return "—"
    text = fmt.format(np.mean(finite)) if len(finite) == 1 else f"{fmt.format(np.mean(finite))} ± "
    if len(finite) > 1:
        text += fmt.format(np.std(finite, ddof=1))
    if len(finite) < len(values):
        text += f" ({len(finite)}/{len(values)})"
    return text


def table(groups: dict[str, Sequence[Run | Metrics]], threshold: float = 0.8) -> str:
    """A Markdown table: one row per label (runs: mean ± std over seeds; "(k/n)": only k of n runs have the
    value); runs add the env steps to ``threshold`` success and the wall-clock of a run. Rows of runs on one env
    with different budgets (``total_steps``) carry their budget in the label."""
    header = ["agent", "seeds", *(h for h, _ in COLUMNS.values()), f"steps to {threshold:.0%}", "wall-clock (min)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" + "---:|" * (len(header) - 1)]
    budgets: dict[str, set[int]] = {}
    for items in groups.values():
        for run in (item for item in items if isinstance(item, Run)):
            budgets.setdefault(run.config.env, set()).add(run.config.total_steps)
    for label, items in groups.items():
        metrics = [Metrics(**item.summary["metrics"]) if isinstance(item, Run) else item for item in items]
        runs = [item for item in items if isinstance(item, Run)]
        if runs and len(budgets[runs[0].config.env]) > 1:
            label = f"{label} ({runs[0].config.total_steps:,} steps)"
        cells = [label, str(len(runs)) if runs else "—"]
        cells += [spread([getattr(m, key) for m in metrics], fmt) for key, (_, fmt) in COLUMNS.items()]
        reached = spread([steps_to(r.curve, threshold) for r in runs], "{:,.0f}")
        cells.append(("not reached" if reached == "—" else reached) if runs else "—")
        cells.append(spread([r.summary["wall_s"] / 60 for r in runs], "{:.1f}") if runs else "—")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def greedy_metrics(runs: Sequence[Run]) -> dict[str, Metrics]:
    """The greedy policy on each env of ``runs`` (target mode, the runs' other env settings, the same
    evaluation episodes as the runs' final evaluations)."""
    out: dict[str, Metrics] = {}
    for run in runs:
        c = run.config
        kwargs = {k: v for k, v in c.env_kwargs.items() if k != "action_mode"}
        label = f"greedy ({c.env.split('/')[-1]})"
        if label not in out:
            out[label] = evaluate(GREEDY, c.env, kwargs, c.eval.final_episodes, c.eval.seed)
    return out


def group_runs(runs: Sequence[Run]) -> dict[str, list[Run]]:
    """Runs by config name, in the order first seen: the seeds a table averages. Raises ValueError naming the runs
    if two of one name differ in their config other than the seed (``total_steps``, their length, included) or
    share a seed (one seed counts once)."""
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.config.name, []).append(run)
    for name, members in groups.items():
        seen: dict[int, Path] = {}
        for run in members:
            if run.config.seed in seen:
                raise ValueError(
                    f"seed {run.config.seed} of {name!r} appears twice ({seen[run.config.seed]} and {run.path}): "
                    "a seed counts once"
                )
            seen[run.config.seed] = run.path
            differences = config_differences(members[0].config, run.config)
            if differences:
                raise ValueError(
                    f"runs of {name!r} differ in {'; '.join(differences)} ({members[0].path} vs {run.path}): only the "
                    "seeds of one config are averaged (give a different config another name)"
                )
    return groups


def config_differences(a: RunConfig, b: RunConfig) -> list[str]:
    """``"key: value_a vs value_b"`` for every (dotted) config key but ``seed`` where ``a`` and ``b`` differ."""
    flat_a, flat_b = _flatten(a.to_dict()), _flatten(b.to_dict())
    keys = [k for k in dict.fromkeys([*flat_a, *flat_b]) if k != "seed" and flat_a.get(k) != flat_b.get(k)]
    return [f"{k}: {flat_a.get(k, '(unset)')} vs {flat_b.get(k, '(unset)')}" for k in keys]


def _flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def plot_curves(groups: dict[str, Sequence[Run]], greedy: dict[str, Metrics], path: Path) -> None:
    """Success rate vs env steps: one panel per env, the mean over seeds with a min-max band per label and
    the greedy policy as a dashed line. Writes a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = list(dict.fromkeys(runs[0].config.env for runs in groups.values()))
    fig, axes = plt.subplots(1, len(envs), figsize=(5.5 * len(envs), 3.8), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        for label, runs in groups.items():
            runs = [r for r in runs if r.config.env == env and r.curve]
            if not runs:
                continue
            # the seeds' curves on the first one's steps (a resumed run or RLlib evaluates at other steps)
            steps = np.array([row["steps"] for row in runs[0].curve])
            success = np.array([_on_steps(r.curve, steps) for r in runs])  # (seeds, points)
            line = ax.plot(steps, success.mean(0), label=f"{label} ({len(runs)} seeds)")[0]
            ax.fill_between(steps, success.min(0), success.max(0), color=line.get_color(), alpha=0.2)
        for label, metrics in greedy.items():
            if label.endswith(f"({env.split('/')[-1]})"):
                ax.axhline(metrics.success, color="k", linestyle="--", label=label)
        ax.set(title=env, xlabel="environment steps", ylabel="success rate", ylim=(0, 1))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _on_steps(curve: Sequence[dict[str, Any]], steps: np.ndarray) -> np.ndarray:
    """The success rate of ``curve`` at ``steps`` (linear between its points)."""
    return np.interp(steps, [row["steps"] for row in curve], [row["success"] for row in curve])
