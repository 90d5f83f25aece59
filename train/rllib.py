"""Train a config with Ray RLlib (``engine: rllib``; ``pip install 'torchfabrics[rllib]'``) into the same run directory
layout as the SB3 path: ``curve.csv``, ``checkpoint/`` (resumable), ``model/`` (an RLlib checkpoint), ``eval.csv``,
``summary.json``, evaluated by the same deterministic evaluation on the same seeded episodes.

PPO samples with ``rllib.num_env_runners`` env runner processes (0: in the driver), each stepping ``num_envs /
num_env_runners`` sub-envs of one native vector env (``rllib_env.RLlibEnv``); the learner runs in the driver. Ray
starts a local instance on this machine's cores, or joins a running cluster (``connect(address)``, the CLI's
``--ray-address``, or ``RAY_ADDRESS``): then env runners are placed on any node, and every node needs this package.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import ray
import torch
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_LEARNER_GROUP, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule, RLModuleSpec
from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME
from tqdm.auto import tqdm

from .callbacks import CHECKPOINT, PREVIOUS, Clock, CorruptCheckpoint, LearningCurve, commit_checkpoint, load_state
from .config import RunConfig
from .rllib_algos import ppo_settings
from .rllib_env import RLlibEnv, assign_seed_block
from .rllib_module import FabricPPOModule
from .training import finish, model_path, train_env_seed

log = logging.getLogger(__name__)

# s: RLlib drops a runner's rollout that takes longer (its default, 60 s, discarded every rollout of a first train()
# on a loaded 2-core machine: 0 steps sampled); an iteration waits for its batch instead
SAMPLE_TIMEOUT = 3600.0
MODULE_PATH = Path(COMPONENT_LEARNER_GROUP, COMPONENT_LEARNER, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID)


class RLlibPolicy:
    """An RLlib PPO module as the evaluation's policy: ``predict(obs, deterministic=True)`` returns the mean action,
    clipped to [-1, 1], as SB3's ``predict`` does."""

    def __init__(self, module: RLModule):
        self.module = module

    def predict(self, observation: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, None]:
        if not deterministic:
            raise ValueError("RLlibPolicy acts deterministically only (deterministic=True)")
        obs = torch.as_tensor(observation, dtype=torch.float32)
        with torch.no_grad():
            inputs = self.module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
        mean = inputs[:, : inputs.shape[1] // 2]
        return mean.clamp(-1.0, 1.0).numpy(), None


def load_policy(path: Path) -> RLlibPolicy:
    """The policy of an RLlib checkpoint folder (a run's ``model/`` or ``checkpoint/algo``); needs no Ray instance."""
    return RLlibPolicy(RLModule.from_checkpoint(Path(path).resolve() / MODULE_PATH))


def connect(address: str | None = None) -> None:
    """Start a local Ray instance on this machine's cores, or join the cluster at ``address`` ("auto": the one this
    node belongs to; None: ``RAY_ADDRESS`` if set); a Ray session already running is used as it is."""
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)


def algorithm_config(config: RunConfig, env_seed: int) -> PPOConfig:
    """RLlib's PPO for ``config`` (``rllib_algos.ppo_settings``), sampling env seeds ``env_seed + j``."""
    training, model_config, n_steps = ppo_settings(config.hyperparams, config.policy_kwargs)
    runners = config.rllib.num_env_runners
    return (
        PPOConfig()
        .environment(
            RLlibEnv,
            env_config={"env": config.env, "env_kwargs": config.env_kwargs, "seed": env_seed},
            normalize_actions=False,  # the action box is [-1, 1] already, and the env clips (and flags) actions
            clip_actions=False,
        )
        .env_runners(
            num_env_runners=runners,
            num_envs_per_env_runner=config.num_envs // max(runners, 1),
            rollout_fragment_length=n_steps,
            gym_env_vectorize_mode="vector_entry_point",
            sample_timeout_s=SAMPLE_TIMEOUT,
        )
        .training(train_batch_size_per_learner=n_steps * config.num_envs, **training)
        .rl_module(rl_module_spec=RLModuleSpec(module_class=FabricPPOModule, model_config=model_config))
        .callbacks(on_environment_created=assign_seed_block)
        .debugging(seed=config.seed)
    )


class RunnerClock(Clock):
    """A ``Clock`` whose CPU seconds include the env runner processes'."""

    def __init__(self, algo, wall_s: float = 0.0, cpu_s: float = 0.0):
        super().__init__(wall_s, cpu_s)
        self.algo = algo
        self.runners_start = self._runners_cpu()

    def _runners_cpu(self) -> float:
        group = self.algo.env_runner_group
        return sum(group.foreach_env_runner(lambda _: time.process_time(), local_env_runner=False))

    def times(self) -> dict[str, float]:
        times = super().times()
        times["cpu_s"] = round(times["cpu_s"] + self._runners_cpu() - self.runners_start, 2)
        return times


def sampled_steps(algo) -> int:
    """The env steps the algorithm's env runners have sampled in the run (restored with a checkpoint)."""
    return int(algo.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0))


def resume(config: RunConfig, run_dir: Path):
    """(algorithm, state.json, folder): a fresh algorithm restored from the newest readable checkpoint of ``run_dir``
    (``checkpoint/``, else ``checkpoint.prev/``, as in the SB3 path), or (a fresh algorithm, None, None) without one;
    ``CorruptCheckpoint`` naming the files when every checkpoint is corrupted."""
    errors = []
    for folder in (run_dir / CHECKPOINT, run_dir / PREVIOUS):
        try:
            state = load_state(folder)
            if state is not None:
                return _restored(config, folder, state["steps"]), state, folder
        except CorruptCheckpoint as error:
            log.warning("%s: %s; trying the previous checkpoint", config.name, error)
            errors.append(str(error))
    if errors:
        raise CorruptCheckpoint(f"no readable checkpoint in {run_dir}: {'; '.join(errors)} (train with overwrite=True)")
    return algorithm_config(config, train_env_seed(config)).build_algo(), None, None


def _restored(config: RunConfig, folder: Path, steps: int):
    """The algorithm of checkpoint ``folder`` at ``steps`` (its ``state.json``), sampling new episodes from there."""
    algo = algorithm_config(config, train_env_seed(config, steps)).build_algo()
    try:
        algo.restore_from_path((folder / "algo").resolve())
        problem = (
            None if sampled_steps(algo) == steps else f"algo/ holds {sampled_steps(algo)} steps, state.json {steps}"
        )
    except Exception as error:  # RLlib, pickle and torch raise many types on damaged files
        problem = f"{type(error).__name__}: {error}"
    if problem:
        algo.stop()
        raise CorruptCheckpoint(f"corrupted checkpoint {folder}: {problem}")
    return algo


def train_rllib(config: RunConfig, run_dir: Path, progress_bar: bool = True) -> dict[str, Any]:
    """Train ``config`` with RLlib into ``run_dir`` (prepared by ``training.train``); returns the summary."""
    connect()
    algo, state, folder = resume(config, run_dir)
    try:
        steps = state["steps"] if state else 0
        if state:
            log.info("%s: resuming at %d steps from %s", config.name, steps, folder)
        clock = RunnerClock(algo, state["wall_s"], state["cpu_s"]) if state else RunnerClock(algo)
        policy = RLlibPolicy(algo.get_module())
        curve = LearningCurve(config, run_dir / "curve.csv", clock)
        curve.restart(steps)
        curve.add(policy, steps)
        every = config.checkpoint_every
        next_checkpoint = (steps // every + 1) * every if every else None
        bar = tqdm(total=config.total_steps, initial=steps, unit="step", desc=config.name, disable=not progress_bar)
        while steps < config.total_steps:
            algo.train()
            done, steps = steps, sampled_steps(algo)
            bar.total = max(bar.total, steps)  # an iteration ends after a vector step: a few steps past its batch
            bar.update(steps - done)
            if curve.due(steps):
                curve.add(policy, steps)
            if next_checkpoint is not None and steps >= next_checkpoint:
                commit_checkpoint(
                    run_dir / CHECKPOINT, steps, clock, lambda to: algo.save_to_path((to / "algo").resolve())
                )
                next_checkpoint = (steps // every + 1) * every
        bar.close()
        curve.finish(policy, steps)
        algo.save_to_path(model_path(config, run_dir).resolve())
        return finish(config, run_dir, policy, steps, clock)
    finally:
        algo.stop()
