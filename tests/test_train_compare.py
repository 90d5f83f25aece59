"""Honest comparisons: ``compare``/``results`` average only seeds of one config (one length), count a seed once,
label rows of one env with different budgets, align resumed curves, and SB3's progress bar ends at the steps run."""

import math
from pathlib import Path

import pytest

from torchfabrics.train import load_config, train
from torchfabrics.train.compare import Run, _on_steps, group_runs, table

METRICS = {"episodes": 8, "success": 0.5, "collision": 0.0, "violation": 0.0, "time_to_goal": 3.0}


def run(seed: int = 0, overrides: tuple[str, ...] = (), success: float = 0.5, name: str = "point_mass_ppo") -> Run:
    config = load_config("point_mass_ppo", [f"seed={seed}", f"name={name}", *overrides])
    metrics = {**METRICS, "success": success, "min_clearance": 0.1, "ep_return": -1.0}
    summary = {
        "name": name,
        "seed": seed,
        "steps": config.total_steps,
        "wall_s": 60.0,
        "cpu_s": 60.0,
        "metrics": metrics,
    }
    curve = [{"steps": 0, "success": 0.0}, {"steps": config.total_steps, "success": success}]
    return Run(config, summary, curve, Path(f"runs/{name}/seed{seed}-{len(overrides)}"))


def test_seeds_of_one_config_are_averaged():
    groups = group_runs([run(0, success=0.4), run(1, success=0.6)])
    assert [len(runs) for runs in groups.values()] == [2]
    assert "| point_mass_ppo | 2 | 0.500 ± 0.141 |" in table(groups)


def test_runs_of_different_lengths_are_refused():
    with pytest.raises(ValueError, match=r"total_steps: 300000 vs 100000.*seed0-0 vs runs/point_mass_ppo/seed1-1"):
        group_runs([run(0), run(1, ("total_steps=100000",))])


@pytest.mark.parametrize(
    ("overrides", "difference"),
    [(("engine=rllib",), "engine: sb3 vs rllib"), (("hyperparams.learning_rate=1.0e-3",), "learning_rate: 0.0003 vs")],
)
def test_runs_of_different_configs_under_one_name_are_refused(overrides, difference):
    with pytest.raises(ValueError, match=difference):
        group_runs([run(0), run(1, overrides)])


def test_a_seed_counts_once():
    with pytest.raises(ValueError, match="seed 0 of 'point_mass_ppo' appears twice"):
        group_runs([run(0), run(1), run(0)])  # e.g. the same run directory given twice


def test_rows_of_one_env_with_different_budgets_carry_their_budget():
    short = run(0, ("total_steps=100000",), name="short")
    markdown = table(group_runs([run(0), short]))
    assert "| point_mass_ppo (300,000 steps) | 1 |" in markdown and "| short (100,000 steps) | 1 |" in markdown
    assert "| point_mass_ppo | 1 |" in table(group_runs([run(0), run(0, name="other")]))  # one budget: no label


def test_a_resumed_curve_is_read_at_the_other_seeds_steps():
    resumed = [{"steps": 0, "success": 0.0}, {"steps": 60, "success": 0.3}, {"steps": 200, "success": 1.0}]
    assert list(_on_steps(resumed, [0, 100, 200])) == pytest.approx([0.0, 0.5, 1.0])
    assert math.isclose(_on_steps(resumed, [60])[0], 0.3)


def test_the_sb3_progress_bar_ends_at_the_steps_run(tmp_path, monkeypatch):
    import stable_baselines3.common.callbacks as sb3_callbacks

    bars = []

    class Bar:
        def __init__(self, total):
            self.total, self.n = total, 0
            bars.append(self)

        def update(self, n):
            self.n += n

        def refresh(self):
            pass

        def close(self):
            pass

    monkeypatch.setattr(sb3_callbacks, "tqdm", Bar)
    small = ["num_envs=16", "hyperparams.n_steps=64", "eval.every=0", "eval.episodes=8", "eval.final_episodes=8"]
    config = load_config("point_mass_ppo", [*small, "total_steps=1500"])  # not a whole number of 1024-step rollouts
    summary = train(config, tmp_path, progress_bar=True)
    assert summary["steps"] == 2048 and bars[0].total == bars[0].n == 2048
