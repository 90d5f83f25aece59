"""Train an agent from a ``RunConfig`` into a run directory (resumable; a finished run is skipped) with SB3 or, for
``engine: rllib``, with Ray RLlib (``train/rllib.py``).

A run directory holds ``config.yaml`` (the resolved config), ``curve.csv`` (learning curve), ``checkpoint/``
(the latest checkpoint), ``model.zip`` (the final agent; ``model/`` with RLlib), ``eval.csv`` (its final evaluation),
``summary.json`` (steps, wall-clock and CPU seconds, final metrics) and ``tb/`` (tensorboard, if installed).
"""

from __future__ import annotations

import importlib.util
import inspect
import json
import logging
import shutil
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecMonitor

from torchfabrics.envs.rng import mix
from torchfabrics.envs.sb3 import make_sb3_env

from .agent_files import read_agent, read_replay_buffer
from .algos import ALGORITHMS, make_model
from .callbacks import (
    CHECKPOINT,
    PREVIOUS,
    REPLAY_BUFFER,
    STAGING,
    Clock,
    CorruptCheckpoint,
    CurveCallback,
    ResumableCheckpointCallback,
    load_state,
    write_atomic,
)
from .config import TRAIN_SEED_STRIDE, RunConfig, load_config, save_config
from .evaluation import evaluate, write_csv
from .rllib_algos import rllib_engine

log = logging.getLogger(__name__)

RUN_FILES = ("config.yaml", "curve.csv", "model.zip", "eval.csv", "summary.json")
RUN_FOLDERS = (CHECKPOINT, PREVIOUS, STAGING, "tb", "model")


def train_env_seed(config: RunConfig, steps_done: int = 0) -> int:
    """The training env's base seed: sub-env i of run seed s has env seed s * 2**20 + i (no episode shared
    between run seeds); a run resumed after ``steps_done`` > 0 steps takes a hashed 62-bit base seed, so it
    meets new episodes."""
    base = config.seed * TRAIN_SEED_STRIDE
    return int(mix(torch.tensor(base + steps_done))) & (2**62 - 1) if steps_done else base


def _tensorboard(run_dir: Path) -> str | None:
    if importlib.util.find_spec("tensorboard") is None:
        log.info("tensorboard is not installed (pip install torchfabrics[tensorboard]): no tensorboard logs")
        return None
    return str(run_dir / "tb")


def _prepare(config: RunConfig, run_dir: Path, overwrite: bool) -> None:
    saved = run_dir / "config.yaml"
    if overwrite:
        for name in RUN_FILES:
            (run_dir / name).unlink(missing_ok=True)
        for name in RUN_FOLDERS:
            shutil.rmtree(run_dir / name, ignore_errors=True)
    elif saved.exists() and load_config(saved) != config:
        raise ValueError(f"{run_dir} holds a run of another config; choose another run directory or overwrite it")
    run_dir.mkdir(parents=True, exist_ok=True)
    save_config(config, saved)


def train(config: RunConfig, run_dir: Path, progress_bar: bool = True, overwrite: bool = False) -> dict[str, Any]:
    """Train ``config``'s agent into ``run_dir`` and evaluate it; returns ``summary.json``'s content.

    A run directory with a summary is done and returned as is; one with a checkpoint resumes from it
    (the curve restarts at the checkpoint; the continued run is not bitwise equal to an uninterrupted one:
    its rollouts restart). ``overwrite`` deletes the run's files first.
    """
    run_dir = Path(run_dir)
    _prepare(config, run_dir, overwrite)
    if (run_dir / "summary.json").exists():
        log.info("%s: done already (%s)", config.name, run_dir)
        return _read_summary(run_dir / "summary.json")
    torch.set_num_threads(config.threads)
    if config.engine == "rllib":
        return rllib_engine().train_rllib(config, run_dir, progress_bar)
    env = VecMonitor(make_sb3_env(config.env, config.num_envs, **config.env_kwargs))
    try:
        model, state, folder = resume(config, run_dir, env)
    except CorruptCheckpoint:
        env.close()
        raise
    steps_done = state["steps"] if state else 0
    if state:
        log.info("%s: resuming at %d steps from %s", config.name, steps_done, folder)
        clock = Clock(state["wall_s"], state["cpu_s"])
    else:
        model = make_model(
            config.algo, env, config.hyperparams, config.policy_kwargs, config.seed, _tensorboard(run_dir)
        )
        clock = Clock()
    env.seed(train_env_seed(config, steps_done))  # after the model: SB3 seeds the env with config.seed
    callbacks = [CurveCallback(config, run_dir / "curve.csv", clock)]
    if config.checkpoint_every:
        callbacks.append(ResumableCheckpointCallback(run_dir / CHECKPOINT, config.checkpoint_every, clock))
    model.learn(
        steps_to_run(config, steps_done),  # the progress bar's total: what SB3 will run
        callback=callbacks,
        reset_num_timesteps=not state,
        tb_log_name="tb",
        progress_bar=progress_bar,
    )
    model.save(run_dir / "model.zip")
    env.close()
    return finish(config, run_dir, model, int(model.num_timesteps), clock)


def steps_to_run(config: RunConfig, steps_done: int = 0) -> int:
    """The env steps SB3 takes from ``steps_done`` to reach ``config.total_steps``: whole rollouts of ``n_steps``
    (PPO) or ``train_freq`` (SAC) vector steps of ``num_envs`` env steps each."""
    name = "n_steps" if config.algo == "ppo" else "train_freq"
    default = inspect.signature(ALGORITHMS[config.algo].__init__).parameters[name].default
    chunk = config.hyperparams.get(name, default) * config.num_envs
    return -(-(config.total_steps - steps_done) // chunk) * chunk


def finish(config: RunConfig, run_dir: Path, policy, steps: int, clock: Clock) -> dict[str, Any]:
    """Evaluate the trained ``policy`` on the final evaluation episodes; write ``eval.csv`` and ``summary.json``
    (steps, wall and CPU seconds, metrics) and return the summary."""
    metrics = evaluate(policy, config.env, config.env_kwargs, config.eval.final_episodes, config.eval.seed)
    times = clock.times()
    write_csv(run_dir / "eval.csv", [{"name": config.name, "seed": config.seed, **metrics.row()}])
    summary = {"name": config.name, "seed": config.seed, "steps": steps, **times, "metrics": metrics.row()}
    write_atomic(run_dir / "summary.json", json.dumps(summary, indent=1))
    log.info("%s seed %d: %d steps, %.0f s wall, %.0f s CPU", config.name, config.seed, steps, *times.values())
    return summary


def resume(config: RunConfig, run_dir: Path, env) -> tuple[BaseAlgorithm | None, dict | None, Path | None]:
    """The agent, ``state.json`` and folder of the newest readable checkpoint of ``run_dir``: the latest
    (``checkpoint/``), or, if one of its files is corrupted (logged as a warning naming the file), the previous one
    (``checkpoint.prev/``). (None, None, None) without a checkpoint; ``CorruptCheckpoint`` (a ValueError) naming the
    files when every checkpoint is corrupted."""
    errors = []
    for folder in (run_dir / CHECKPOINT, run_dir / PREVIOUS):
        try:
            state = load_state(folder)
            if state is None:
                continue
            model = _load_checkpoint_agent(config, folder, env)
            if int(model.num_timesteps) != state["steps"]:
                raise CorruptCheckpoint(
                    f"corrupted checkpoint {folder}: model.zip holds {model.num_timesteps} steps, state.json "
                    f"{state['steps']}"
                )
        except CorruptCheckpoint as error:
            log.warning("%s: %s; trying the previous checkpoint", config.name, error)
            errors.append(str(error))
            continue
        return model, state, folder
    if errors:
        raise CorruptCheckpoint(
            f"no readable checkpoint in {run_dir}: {'; '.join(errors)} (train with overwrite=True to start over)"
        )
    return None, None, None


def _load_checkpoint_agent(config: RunConfig, folder: Path, env) -> BaseAlgorithm:
    """``load_agent`` of a checkpoint folder; any failure to read a file is a ``CorruptCheckpoint`` naming it."""
    path = folder / "model.zip"
    try:
        model = read_agent(config, path, env)
    except Exception as error:  # zipfile, torch and SB3 raise many types on damaged files
        raise CorruptCheckpoint(f"corrupted checkpoint file {path}: {type(error).__name__}: {error}") from None
    buffer = folder / REPLAY_BUFFER
    if isinstance(model, OffPolicyAlgorithm):
        if not buffer.exists():
            raise CorruptCheckpoint(f"corrupted checkpoint {folder}: the off-policy agent's {buffer.name} is missing")
        try:
            read_replay_buffer(model, buffer)
        except Exception as error:
            raise CorruptCheckpoint(f"corrupted checkpoint file {buffer}: {type(error).__name__}: {error}") from None
    return model


def _read_summary(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(
            f"corrupted run file {path}: {type(error).__name__}: {error} (train with overwrite=True to start over)"
        ) from None


def model_path(config: RunConfig, run_dir: Path) -> Path:
    """Where a finished run of ``config`` keeps its agent: ``model.zip`` (SB3) or ``model/`` (an RLlib checkpoint)."""
    return Path(run_dir) / ("model" if config.engine == "rllib" else "model.zip")


def load_agent(config: RunConfig, path: Path, env=None):
    """The agent saved at ``path`` (``model_path``) of a run of ``config``: an SB3 model, rebuilt from the config
    with the file's tensors only (``agent_files``: safe to load from strangers), or, for the rllib engine, an
    ``RLlibPolicy`` (Ray's checkpoints unpickle: trusted sources only)."""
    if config.engine == "rllib":
        return rllib_engine().load_policy(path)
    return read_agent(config, path, env)
