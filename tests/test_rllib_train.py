"""The rllib engine on a local Ray instance (2 CPUs): a run saves, reloads and evaluates to the same numbers; an
interrupted run resumes from its newest readable checkpoint with that checkpoint's weights; env runner processes
sample disjoint episodes; the progress bar ends at the steps run; PPO learns to leave the point-mass traps."""

import json

import pytest

pytest.importorskip("ray.rllib")

import ray  # noqa: E402

import torchfabrics.train.rllib as rllib  # noqa: E402
from torchfabrics.train import GREEDY, evaluate, load_agent, load_config, train  # noqa: E402
from torchfabrics.train.evaluation import read_csv  # noqa: E402
from torchfabrics.train.training import model_path  # noqa: E402

SMALL = [
    "engine=rllib",
    "total_steps=3072",
    "num_envs=16",
    "hyperparams.n_steps=64",
    "hyperparams.batch_size=256",
    "hyperparams.n_epochs=2",
    "eval.every=1024",
    "eval.episodes=8",
    "eval.final_episodes=24",
]
METRICS = ("episodes", "success", "collision", "violation", "time_to_goal", "min_clearance", "ep_return")


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


class Bar:
    """Records what the training loop tells its progress bar."""

    def __init__(self, total, initial=0, **_):
        self.total, self.n = total, initial

    def update(self, n):
        self.n += n

    def close(self):
        pass


def test_run_saves_reloads_and_evaluates_the_same(tmp_path, monkeypatch):
    bars = []
    monkeypatch.setattr(rllib, "tqdm", lambda **kwargs: bars.append(Bar(**kwargs)) or bars[-1])
    config = load_config("point_mass_ppo", SMALL)
    summary = train(config, tmp_path, progress_bar=False)
    assert config.total_steps <= summary["steps"] < config.total_steps + 64 * 16  # within one rollout past the budget
    assert bars[0].n == bars[0].total == summary["steps"]  # the bar ends at the steps actually run
    steps = [row["steps"] for row in read_csv(tmp_path / "curve.csv")]
    assert steps[0] == 0 and steps[-1] == summary["steps"] and steps == sorted(set(steps)) and len(steps) >= 4
    policy = load_agent(config, model_path(config, tmp_path))  # from the files alone
    again = evaluate(policy, config.env, config.env_kwargs, config.eval.final_episodes, config.eval.seed)
    assert again.row() == summary["metrics"]  # exact: same weights, same seeded episodes, deterministic
    assert train(config, tmp_path, progress_bar=False) == summary  # a finished run is reused, not retrained


class Interrupted(Exception):
    pass


@pytest.mark.slow
def test_interrupted_run_resumes_from_its_newest_readable_checkpoint(tmp_path, monkeypatch, caplog):
    config = load_config("point_mass_ppo", [*SMALL, "checkpoint_every=1024"])
    commit, commits = rllib.commit_checkpoint, []

    def commit_then_crash(*args):
        commit(*args)
        commits.append(args[1])
        if len(commits) == 2:
            raise Interrupted  # the process dies right after the second checkpoint

    monkeypatch.setattr(rllib, "commit_checkpoint", commit_then_crash)
    with pytest.raises(Interrupted):
        train(config, tmp_path, progress_bar=False)
    previous = json.loads((tmp_path / "checkpoint.prev" / "state.json").read_text())
    assert previous["steps"] == commits[0] >= 1024 and not (tmp_path / "summary.json").exists()
    before = {row["steps"]: row for row in read_csv(tmp_path / "curve.csv")}
    (tmp_path / "checkpoint" / "algo" / rllib.MODULE_PATH / "module_state.pkl").write_bytes(b"damaged")
    monkeypatch.setattr(rllib, "commit_checkpoint", commit)
    with caplog.at_level("INFO"):
        summary = train(config, tmp_path, progress_bar=False)
    assert "corrupted checkpoint" in caplog.text and f"resuming at {previous['steps']} steps" in caplog.text
    assert summary["steps"] >= config.total_steps and summary["wall_s"] >= previous["wall_s"]
    after = read_csv(tmp_path / "curve.csv")
    steps = [row["steps"] for row in after]
    assert steps == sorted(set(steps)) and steps[0] == 0 and steps[-1] == summary["steps"]  # no duplicated points
    resumed = next(row for row in after if row["steps"] == previous["steps"])  # re-evaluated after the restore
    assert [resumed[k] for k in METRICS] == [before[previous["steps"]][k] for k in METRICS]  # the same weights
    with pytest.raises(ValueError, match="another config"):
        train(load_config("point_mass_ppo", [*SMALL, "seed=5"]), tmp_path, progress_bar=False)


@pytest.mark.slow
def test_two_env_runner_processes_sample_disjoint_seed_blocks():
    config = load_config("point_mass_ppo", [*SMALL, "rllib.num_env_runners=2"])
    algo = rllib.algorithm_config(config, env_seed=4096).build_algo()
    try:
        seeds = algo.env_runner_group.foreach_env_runner(
            lambda runner: (runner.worker_index, runner.env.unwrapped.first_seed, runner.num_envs),
            local_env_runner=False,
        )
        assert sorted(seeds) == [(1, 4096, 8), (2, 4104, 8)]  # 16 sub-envs: env seeds 4096 + j, j < 16
        algo.train()
        assert rllib.sampled_steps(algo) >= 64 * 16  # both runners' rollouts make the train batch
    finally:
        algo.stop()


@pytest.mark.learning
def test_rllib_ppo_learns_to_leave_the_point_mass_traps(tmp_path):
    """As tests/test_train_learning.py, on RLlib (gSDE port, the driver samples): 300 k env steps raised the return
    on the 200 fixed episodes from -32.75 (greedy) to -27.13 (seed 0, 95 s wall on the shared 2-core box)."""
    config = load_config("point_mass_traps_ppo", ["engine=rllib"])
    summary = train(config, tmp_path, progress_bar=False)
    greedy = evaluate(GREEDY, config.env, config.env_kwargs, config.eval.final_episodes, config.eval.seed)
    learned = summary["metrics"]
    print(f"return: greedy {greedy.ep_return:.2f}, RLlib PPO {learned['ep_return']:.2f} ({summary['wall_s']:.0f} s)")
    assert greedy.success < 0.02
    assert learned["ep_return"] > greedy.ep_return + 2.5  # the SB3 test's margin
    assert learned["collision"] == 0 and learned["violation"] == 0
