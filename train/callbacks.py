"""Training callbacks: learning-curve evaluations (CSV + SB3 logger) and resumable checkpoints."""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from .config import RunConfig
from .evaluation import evaluate, read_csv, write_csv

CHECKPOINT = "checkpoint"  # folder of the latest checkpoint in a run directory
PREVIOUS = "checkpoint.prev"  # the checkpoint before it: where a run resumes if the latest is corrupted
STAGING = "checkpoint.tmp"  # a checkpoint being written (swapped in by renames once complete)


class CorruptCheckpoint(ValueError):
    """A checkpoint file that cannot be read; the message names the file."""


class Clock:
    """Wall-clock and process CPU seconds of a run, counting earlier (resumed) sessions' ``wall_s``/``cpu_s``."""

    def __init__(self, wall_s: float = 0.0, cpu_s: float = 0.0):
        self.wall_offset, self.cpu_offset = wall_s, cpu_s
        self.wall_start, self.cpu_start = time.perf_counter(), time.process_time()

    def times(self) -> dict[str, float]:
        """``{"wall_s": ..., "cpu_s": ...}`` so far (rounded to 0.01 s)."""
        wall = self.wall_offset + time.perf_counter() - self.wall_start
        cpu = self.cpu_offset + time.process_time() - self.cpu_start
        return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}


class CurveCallback(BaseCallback):
    """Evaluate the deterministic policy on ``config.eval.episodes`` fixed episodes at the start, every
    ``config.eval.every`` env steps and at the end; append the points to ``path`` (CSV: steps, wall_s, cpu_s and
    the ``Metrics`` fields) and record them as ``eval/*`` in SB3's logger (tensorboard when enabled)."""

    def __init__(self, config: RunConfig, path: Path, clock: Clock):
        super().__init__()
        self.config, self.path, self.clock = config, path, clock
        self.rows = read_csv(path) if path.exists() else []
        self.next = 0

    def _evaluate(self) -> None:
        c = self.config
        metrics = evaluate(self.model, c.env, c.env_kwargs, c.eval.episodes, c.eval.seed)
        self.rows.append({"steps": self.model.num_timesteps, **self.clock.times(), **metrics.row()})
        write_csv(self.path, self.rows)
        for key, value in metrics.row().items():
            self.logger.record(f"eval/{key}", value)
        every = c.eval.every or c.total_steps
        self.next = (self.model.num_timesteps // every + 1) * every

    def _on_training_start(self) -> None:
        steps = self.model.num_timesteps
        self.rows = [row for row in self.rows if row["steps"] < steps]  # drop points after the resumed checkpoint
        self._evaluate()

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self.next:
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.rows[-1]["steps"] < self.model.num_timesteps:
            self._evaluate()


class ResumableCheckpointCallback(BaseCallback):
    """Every ``every`` env steps, replace ``folder``'s checkpoint: ``model.zip``, the replay buffer of an
    off-policy agent (``replay_buffer.pkl``) and ``state.json`` (steps, wall_s, cpu_s), written last
    (``save_checkpoint``: atomically, keeping the previous checkpoint in ``checkpoint.prev``), from which ``train``
    resumes. Unlike SB3's ``CheckpointCallback``, it keeps no numbered history of snapshots."""

    def __init__(self, folder: Path, every: int, clock: Clock):
        super().__init__()
        self.folder, self.every, self.clock = folder, every, clock
        self.next = 0

    def _on_training_start(self) -> None:
        self.next = (self.model.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self.next:
            save_checkpoint(self.model, self.folder, self.clock)
            self.next += self.every
        return True


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``: readers see the old or the new file,
    never a partial one."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def save_checkpoint(model, folder: Path, clock: Clock) -> None:
    """Write ``model`` (and its replay buffer) as the checkpoint ``folder``, atomically: the files go to a staging
    folder (``state.json`` last), then renames move the current checkpoint to ``<folder>.prev`` (replacing the one
    before) and the staging folder to ``folder``. A crash at any point leaves a complete checkpoint in ``folder``
    or ``<folder>.prev``; a checkpoint without ``state.json`` is incomplete and ignored."""
    staging, previous = folder.with_name(f"{folder.name}.tmp"), folder.with_name(f"{folder.name}.prev")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    model.save(staging / "model.zip")
    if isinstance(model, OffPolicyAlgorithm):
        model.save_replay_buffer(staging / "replay_buffer.pkl")
    state = {"steps": int(model.num_timesteps), **clock.times()}
    write_atomic(staging / "state.json", json.dumps(state))
    if folder.exists():
        shutil.rmtree(previous, ignore_errors=True)
        os.replace(folder, previous)
    os.replace(staging, folder)


def load_state(folder: Path) -> dict | None:
    """``state.json`` of a complete checkpoint in ``folder``, or None (no checkpoint, or an incomplete one).

    Raises ``CorruptCheckpoint`` naming the file if it is not a JSON object with ``steps`` (an int >= 0) and
    ``wall_s``, ``cpu_s`` (finite numbers >= 0)."""
    path = folder / "state.json"
    if not path.exists():
        return None
    try:
        state = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CorruptCheckpoint(f"corrupted checkpoint file {path}: {type(error).__name__}: {error}") from None
    steps = state.get("steps") if isinstance(state, dict) else None
    times = [state.get(key) for key in ("wall_s", "cpu_s")] if isinstance(state, dict) else [None]
    valid_steps = isinstance(steps, int) and not isinstance(steps, bool) and steps >= 0
    valid_times = all(_seconds(t) for t in times)
    if not (valid_steps and valid_times):
        raise CorruptCheckpoint(
            f"corrupted checkpoint file {path}: expected {{'steps': int >= 0, 'wall_s': s, 'cpu_s': s}}; got {state!r}"
        )
    return state


def _seconds(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value >= 0
