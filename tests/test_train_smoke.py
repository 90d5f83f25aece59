"""Smoke training per algorithm on the point-mass env: it runs, saves, reloads and evaluates to the same
numbers; an interrupted run resumes from its checkpoint; the evaluator agrees with the env harness; the CLI
prints the table and writes the CSV and the plot."""

import json
import math

import numpy as np
import pytest

import torchfabrics.train.callbacks as callbacks
from torchfabrics.envs import PointMassVectorEnv
from torchfabrics.envs.harness import first_episode_success
from torchfabrics.envs.policies import greedy
from torchfabrics.envs.sb3 import SB3VecEnv
from torchfabrics.train import GREEDY, Metrics, evaluate, load_agent, load_config, load_run, steps_to, train
from torchfabrics.train.cli import main
from torchfabrics.train.evaluation import read_csv

ENV = "torchfabrics/PointMass-v0"
SMALL = ["eval.every=1024", "eval.episodes=8", "eval.final_episodes=24", "num_envs=16"]
SMOKE = {
    "ppo": ["total_steps=3072", "hyperparams.n_steps=64", "hyperparams.batch_size=256", *SMALL],
    "sac": ["total_steps=2048", "hyperparams.learning_starts=256", "hyperparams.batch_size=64", *SMALL],
}


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_smoke_train_saves_reloads_and_evaluates_the_same(algo, tmp_path, monkeypatch):
    config = load_config(f"point_mass_{algo}", [*SMOKE[algo], "seed=3"])
    seeds = []
    reset = SB3VecEnv.reset

    def recording_reset(self):
        seeds.append(self._seeds[0])
        return reset(self)

    monkeypatch.setattr(SB3VecEnv, "reset", recording_reset)
    summary = train(config, tmp_path, progress_bar=False)
    assert seeds == [3 * 2**20]  # one reset of the training env, at the run's own seed block (not SB3's seed + i)
    assert summary["steps"] >= config.total_steps and summary["wall_s"] > 0
    curve = read_csv(tmp_path / "curve.csv")
    steps = [row["steps"] for row in curve]
    assert steps[0] == 0 and steps[-1] == summary["steps"] and steps == sorted(set(steps))  # start, every 1024, end
    assert len(steps) >= config.total_steps // config.eval.every
    agent = load_agent(config, tmp_path / "model.zip")
    again = evaluate(agent, ENV, config.env_kwargs, config.eval.final_episodes, config.eval.seed)
    assert again == Metrics(**summary["metrics"])  # exact: same weights, same seeded episodes, deterministic
    assert train(config, tmp_path, progress_bar=False) == summary  # a finished run is reused, not retrained


class Interrupted(Exception):
    pass


def test_interrupted_run_resumes_from_its_checkpoint(tmp_path, monkeypatch, caplog):
    config = load_config("point_mass_ppo", [*SMOKE["ppo"], "checkpoint_every=1024"])
    original = callbacks.save_checkpoint

    def save_then_crash(model, folder, clock):
        original(model, folder, clock)
        raise Interrupted  # the process dies right after the first checkpoint

    monkeypatch.setattr(callbacks, "save_checkpoint", save_then_crash)
    with pytest.raises(Interrupted):
        train(config, tmp_path, progress_bar=False)
    state = json.loads((tmp_path / "checkpoint" / "state.json").read_text())
    assert state["steps"] == 1024 and not (tmp_path / "summary.json").exists()
    monkeypatch.setattr(callbacks, "save_checkpoint", original)
    with caplog.at_level("INFO"):
        summary = train(config, tmp_path, progress_bar=False)
    assert "resuming at 1024 steps" in caplog.text
    assert summary["steps"] == config.total_steps and summary["wall_s"] >= state["wall_s"]
    assert load_agent(config, tmp_path / "model.zip").num_timesteps == config.total_steps
    steps = [row["steps"] for row in read_csv(tmp_path / "curve.csv")]
    assert steps == sorted(set(steps)) and steps[0] == 0 and steps[-1] == config.total_steps  # no duplicated points
    with pytest.raises(ValueError, match="another config"):
        train(load_config("point_mass_ppo", [*SMOKE["ppo"], "seed=5"]), tmp_path, progress_bar=False)


def test_greedy_evaluation_matches_the_env_harness():
    # The evaluator's episode i is the first episode of an env seeded seed + i, as in the harness.
    episodes, seed = 64, 123
    metrics = evaluate(GREEDY, ENV, {}, episodes, seed)
    success, _ = first_episode_success(PointMassVectorEnv(num_envs=episodes), greedy, seed=seed)
    assert metrics.success == pytest.approx(success.mean(), abs=1e-12)
    assert metrics.collision == 0 and metrics.violation == 0  # the fabric keeps every episode interior
    assert metrics.min_clearance > 0 and 0 < metrics.time_to_goal <= 15.0  # 150 steps of 0.1 s
    with pytest.raises(ValueError, match="needs a target action mode, not action_mode='acceleration'"):
        evaluate(GREEDY, ENV, {"action_mode": "acceleration"}, episodes, seed)
    gained = evaluate(GREEDY, ENV, {"action_mode": "target_gain"}, episodes, seed)  # gain action 0: the same agent
    assert (gained.success, gained.time_to_goal) == (metrics.success, metrics.time_to_goal)
    with pytest.raises(ValueError, match="episodes"):
        evaluate(GREEDY, ENV, {}, 0, seed)


class Flipping:
    """A policy whose every action entry flips between -1 and 1 at each step (a stand-in for an SB3 model)."""

    def __init__(self, scale: float = 1.0):
        self.sign, self.scale = 1.0, scale

    def predict(self, observation, deterministic=False):
        self.sign = -self.sign
        return np.full((observation.shape[0], 2), self.sign * self.scale, np.float32), None


def test_the_action_roughness_is_the_high_frequency_energy_of_the_actions():
    """0 for constant actions (greedy), 1 for every entry flipping between -1 and 1, the same for a flip of +-3 (the
    env acts on the clipped action), 1/4 for a flip of +-0.5."""
    assert evaluate(GREEDY, ENV, {}, 4, 0).action_roughness == 0.0
    assert evaluate(Flipping(), ENV, {}, 4, 0).action_roughness == pytest.approx(1.0, abs=1e-12)
    assert evaluate(Flipping(3.0), ENV, {}, 4, 0).action_roughness == pytest.approx(1.0, abs=1e-12)
    assert evaluate(Flipping(0.5), ENV, {}, 4, 0).action_roughness == pytest.approx(0.25, abs=1e-12)


def test_evaluation_batches_do_not_change_the_episodes(monkeypatch):
    import torchfabrics.train.evaluation as ev

    whole = evaluate(GREEDY, ENV, {}, 30, 7)
    monkeypatch.setattr(ev, "BATCH", 8)  # 8 + 8 + 8 + 6 sub-envs
    parts = evaluate(GREEDY, ENV, {}, 30, 7)
    assert (parts.success, parts.collision, parts.violation) == (whole.success, whole.collision, whole.violation)
    # float32 batched kernels round differently at another batch size: ~1e-7 relative per step
    for key in ("time_to_goal", "min_clearance", "ep_return"):
        assert getattr(parts, key) == pytest.approx(getattr(whole, key), rel=1e-5)


def test_steps_to_threshold_interpolates_between_points_and_means_to_stay():
    curve = [{"steps": 0, "success": 0.5}, {"steps": 100, "success": 0.7}, {"steps": 200, "success": 0.9}]
    assert steps_to(curve, 0.8) == pytest.approx(150.0)
    assert steps_to(curve, 0.5) == 100.0  # the first evaluation after training started
    assert math.isnan(steps_to(curve, 0.95))
    fell = [{"steps": 0, "success": 15 / 16}, {"steps": 100, "success": 0.6}, {"steps": 200, "success": 0.5}]
    assert math.isnan(steps_to(fell, 0.8))  # an untrained score at step 0 is not reaching it
    dipped = [*curve[:1], {"steps": 100, "success": 0.85}, {"steps": 200, "success": 0.7}]
    dipped.append({"steps": 300, "success": 0.9})
    assert steps_to(dipped, 0.8) == pytest.approx(250.0)  # from the last crossing on, it stays


def test_cli_evaluates_compares_and_plots(tmp_path, capsys):
    run = tmp_path / "run"
    main(["train", "point_mass_ppo", "--out", str(run), "--no-progress", *(f"--set={s}" for s in SMOKE["ppo"])])
    out = capsys.readouterr().out
    assert "| point_mass_ppo | 1 |" in out and "success" in out
    main(["evaluate", str(run), "--episodes", "24", "--greedy", "--csv", str(tmp_path / "eval.csv")])
    out = capsys.readouterr().out
    rows = read_csv(tmp_path / "eval.csv")
    assert [r["name"] for r in rows] == ["point_mass_ppo", GREEDY]
    assert rows[0]["success"] == load_run(run).summary["metrics"]["success"]  # same episodes as the final eval
    assert f"| {GREEDY} | — |" in out  # a policy, not a run over seeds
    main(["compare", str(run), "--out", str(tmp_path / "cmp")])
    assert (tmp_path / "cmp" / "curves.png").stat().st_size > 10_000  # a drawn figure, not an empty file
    assert "greedy (PointMass-v0)" in (tmp_path / "cmp" / "comparison.md").read_text()
    assert np.isfinite(rows[1]["success"])


def test_demo_and_results_commands_end_with_their_tables(tmp_path, capsys):
    tiny = [f"--set={s}" for s in [*SMOKE["ppo"], "total_steps=1024", "eval.final_episodes=16"]]
    main(["demo", "--config", "point_mass_ppo", "--out", str(tmp_path / "demo"), "--no-progress", *tiny])
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-2].startswith("| point_mass_ppo | 1 |") and out[-1].startswith("| greedy (PointMass-v0) | — |")
    assert (tmp_path / "demo" / "curve.png").stat().st_size > 10_000
    main(
        [
            "results",
            "--seeds",
            "2",
            "--configs",
            "point_mass_ppo",
            "--out",
            str(tmp_path / "res"),
            "--no-progress",
            *tiny,
        ]
    )
    markdown = (tmp_path / "res" / "results.md").read_text()
    assert "| point_mass_ppo | 2 |" in markdown and " ± " in markdown  # two seeds: mean ± std
    rows = read_csv(tmp_path / "res" / "results.csv")
    assert [(r["name"], r["seed"]) for r in rows] == [
        ("point_mass_ppo", 0.0),
        ("point_mass_ppo", 1.0),
        ("greedy (PointMass-v0)", ""),
    ]
    assert (tmp_path / "res" / "curves.png").stat().st_size > 10_000
