"""Agents on disk, read back as tensors only: a run directory from a stranger cannot run code.

SB3's ``load`` unpickles (cloudpickle) fields of ``model.zip``'s ``data`` (spaces, schedules, the last observation):
a planted payload runs. Here an agent is rebuilt from its run's config (``algos.make_model``) and only its tensors
are read: every ``*.pth`` of ``model.zip`` with ``torch.load(weights_only=True)`` and the step count from ``data``
as plain JSON. Off-policy replay buffers are written as ``replay_buffer.npz`` (numpy arrays, read with
``allow_pickle=False``) in place of SB3's pickle. RLlib checkpoints (``engine: rllib``) are Ray's own format, which
unpickles: load those from trusted sources only.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.utils import get_device

from torchfabrics.envs.sb3 import make_sb3_env

from .algos import make_model
from .config import RunConfig

__all__ = ["BUFFER_FIELDS", "read_agent", "read_replay_buffer", "write_replay_buffer"]

# the arrays of an SB3 ReplayBuffer (Box observations), with its write position and fill flag
BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def read_agent(config: RunConfig, path: Path, env=None) -> BaseAlgorithm:
    """The SB3 agent of a run of ``config`` saved at ``path`` (``model.zip``), built from the config on ``env``
    (None: the config's vector env, dropped after the build) with the file's tensors and step count.
    Raises FileNotFoundError naming ``path``, ValueError for a file that is not an agent of this config."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no agent file {path}")
    own = env is None
    env = make_sb3_env(config.env, config.num_envs, **config.env_kwargs) if own else env
    try:
        model = make_model(config.algo, env, config.hyperparams, config.policy_kwargs, config.seed)
        _read_tensors(model, path, config.algo)
    finally:
        if own:
            env.close()
    if own:
        model.env = None
    return model


def _read_tensors(model: BaseAlgorithm, path: Path, algo: str) -> None:
    """``model``'s parameters, optimizer states, tensors and step counts from the ``model.zip`` at ``path``."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data").decode())
        _, params, variables = load_from_zip_file(path, load_data=False, device=get_device("cpu"))
        model.set_parameters(params, exact_match=True, device="cpu")
        for name, value in (variables or {}).items():
            getattr(model, name).data.copy_(value.data)
    except (KeyError, ValueError, RuntimeError, AttributeError, zipfile.BadZipFile, UnicodeDecodeError) as error:
        kind = f"{type(error).__name__}: {error}"
        raise ValueError(f"{path} is not a {algo} agent of this config: {kind}") from None
    for name in ("num_timesteps", "_n_updates"):
        value = data.get(name, 0) if isinstance(data, dict) else None
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{path}: data.{name} must be an integer >= 0; got {value!r}")
        setattr(model, name, value)


def write_replay_buffer(model: OffPolicyAlgorithm, path: Path) -> None:
    """Save ``model``'s replay buffer as numpy arrays (``read_replay_buffer``)."""
    buffer = model.replay_buffer
    if type(buffer) is not ReplayBuffer:
        raise TypeError(f"only SB3's ReplayBuffer (Box observations) is saved; got {type(buffer).__name__}")
    arrays = {name: getattr(buffer, name) for name in BUFFER_FIELDS if getattr(buffer, name) is not None}
    with open(path, "wb") as file:  # np.savez would append .npz to a name without it
        np.savez(file, pos=np.int64(buffer.pos), full=np.bool_(buffer.full), **arrays)


def read_replay_buffer(model: OffPolicyAlgorithm, path: Path) -> None:
    """Fill ``model``'s replay buffer from ``path`` (``write_replay_buffer``); ValueError naming the file and the
    array whose shape or dtype differs from the buffer's."""
    buffer = model.replay_buffer
    with np.load(path, allow_pickle=False) as saved:
        for name in BUFFER_FIELDS:
            old = getattr(buffer, name)
            if old is None:  # optimize_memory_usage: no next_observations
                continue
            if name not in saved.files:
                raise ValueError(f"{path}: the array {name} is missing")
            new = saved[name]
            if new.shape != old.shape or new.dtype != old.dtype:
                raise ValueError(
                    f"{path}: {name} must be {old.dtype} of shape {old.shape}; got {new.dtype} {new.shape}"
                )
            old[...] = new
        pos, full = int(saved["pos"]), bool(saved["full"])
    if not 0 <= pos < buffer.buffer_size:
        raise ValueError(f"{path}: pos must be in [0, {buffer.buffer_size}); got {pos}")
    buffer.pos, buffer.full = pos, full
