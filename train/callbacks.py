"""Learning curves and resumable checkpoints, with their SB3 callbacks (CSV + SB3 logger)."""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from .agent_files import write_replay_buffer
from .config import RunConfig
from .evaluation import Metrics, evaluate, read_csv, write_csv

CHECKPOINT = "checkpoint"  # folder of the latest checkpoint in a run directory
PREVIOUS = "checkpoint.prev"  # the checkpoint before it: where a run resumes if the latest is corrupted
STAGING = "checkpoint.tmp"  # a checkpoint being written (swapped in by renames once complete)
REPLAY_BUFFER = "replay_buffer.npz"  # an off-policy agent's replay buffer in a checkpoint (agent_files)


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


class LearningCurve:
    """A run's ``curve.csv`` (steps, wall_s, cpu_s and the ``Metrics`` fields): the deterministic policy evaluated
    on ``config.eval.episodes`` fixed episodes at the start, every ``config.eval.every`` env steps and at the end."""

    def __init__(self, config: RunConfig, path: Path, clock: Clock):
        self.config, self.path, self.clock = config, path, clock
        self.rows = read_csv(path) if path.exists() else []
        self.next = 0

    def restart(self, steps: int) -> None:
        """Drop the points at or after ``steps`` (a run resumed from a checkpoint at ``steps`` evaluates again)."""
        self.rows = [row for row in self.rows if row["steps"] < steps]

    def due(self, steps: int) -> bool:
        return steps >= self.next

    def add(self, policy, steps: int) -> Metrics:
        """Evaluate ``policy`` at ``steps`` env steps; append and write the point."""
        c = self.config
        metrics = evaluate(policy, c.env, c.env_kwargs, c.eval.episodes, c.eval.seed)
        self.rows.append({"steps": steps, **self.clock.times(), **metrics.row()})
        write_csv(self.path, self.rows)
        every = c.eval.every or c.total_steps
        self.next = (steps // every + 1) * every
        return metrics

    def finish(self, policy, steps: int) -> None:
        """The end point, unless the last evaluation was at ``steps``."""
        if self.rows[-1]["steps"] < steps:
            self.add(policy, steps)


class CurveCallback(BaseCallback):
    """SB3's side of the ``LearningCurve``; each point is also recorded as ``eval/*`` in SB3's logger (tensorboard
    when enabled)."""

    def __init__(self, config: RunConfig, path: Path, clock: Clock):
        super().__init__()
        self.curve = LearningCurve(config, path, clock)

    def _evaluate(self) -> None:
        metrics = self.curve.add(self.model, self.model.num_timesteps)
        for key, value in metrics.row().items():
            self.logger.record(f"eval/{key}", value)

    def _on_training_start(self) -> None:
        self.curve.restart(self.model.num_timesteps)
        self._evaluate()

    def _on_step(self) -> bool:
        if self.curve.due(self.model.num_timesteps):
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.curve.rows[-1]["steps"] < self.model.num_timesteps:
            self._evaluate()


class ResumableCheckpointCallback(BaseCallback):
    """Every ``every`` env steps, replace ``folder``'s checkpoint: ``model.zip``, the replay buffer of an
    off-policy agent (``replay_buffer.npz``, numpy arrays) and ``state.json`` (steps, wall_s, cpu_s), written last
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
    """Write the SB3 agent ``model`` (and its replay buffer) as the checkpoint ``folder`` (``commit_checkpoint``)."""

    def write(staging: Path) -> None:
        model.save(staging / "model.zip")
        if isinstance(model, OffPolicyAlgorithm):
            write_replay_buffer(model, staging / REPLAY_BUFFER)

    commit_checkpoint(folder, int(model.num_timesteps), clock, write)


def commit_checkpoint(folder: Path, steps: int, clock: Clock, write: Callable[[Path], None]) -> None:
    """Replace the checkpoint ``folder`` atomically: ``write(staging)`` writes the agent's files to a staging folder,
    then ``state.json`` (steps, wall_s, cpu_s) goes last, then renames move the current checkpoint to
    ``<folder>.prev`` (replacing the one before) and the staging folder to ``folder``. A crash at any point leaves a
    complete checkpoint in ``folder`` or ``<folder>.prev``; a checkpoint without ``state.json`` is incomplete and
    ignored."""
    staging, previous = folder.with_name(f"{folder.name}.tmp"), folder.with_name(f"{folder.name}.prev")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    write(staging)
    write_atomic(staging / "state.json", json.dumps({"steps": steps, **clock.times()}))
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
