"""Counter-based random numbers: every episode's draws are a pure function of its 63-bit key.

The key of episode e of an env seeded s is ``episode_key(s, e)``, so a batch of resets is one tensor
op, and sub-env i of a vector env seeded s replays exactly the episodes of a single env seeded s + i.
The mixer is splitmix64 (Steele et al., 2014) in wrapping int64 arithmetic.
"""

from __future__ import annotations

import torch
from torch import Tensor

_GOLDEN = 0x9E3779B97F4A7C15 - 2**64  # the constants as signed int64
_MUL1 = 0xBF58476D1CE4E5B9 - 2**64
_MUL2 = 0x94D049BB133111EB - 2**64


def _shift_right(x: Tensor, k: int) -> Tensor:
    """Logical right shift of int64 (torch's >> is arithmetic)."""
    return (x >> k) & ((1 << (64 - k)) - 1)


def mix(x: Tensor) -> Tensor:
    """splitmix64 of int64 ``x`` (any shape), elementwise."""
    x = x + _GOLDEN
    x = (x ^ _shift_right(x, 30)) * _MUL1
    x = (x ^ _shift_right(x, 27)) * _MUL2
    return x ^ _shift_right(x, 31)


def episode_key(seed: Tensor, episode: Tensor) -> Tensor:
    """The key (B,) int64 of episode ``episode`` (B,) of envs seeded ``seed`` (B,)."""
    return mix(mix(seed) ^ episode)


def uniform(keys: Tensor, count: int, dtype: torch.dtype, device: torch.device | str | None = None) -> Tensor:
    """``count`` uniform numbers in [0, 1) per key: (B,) int64 -> (B, count): the splitmix64 stream of each key."""
    steps = torch.arange(count, dtype=torch.int64, device=keys.device) * _GOLDEN
    return to_unit(_shift_right(mix(keys[:, None] + steps), 11), dtype).to(device)  # (B, count)


def to_unit(bits: Tensor, dtype: torch.dtype) -> Tensor:
    """53-bit integers (int64) -> [0, 1) in ``dtype`` (rounding to float32 must not reach 1)."""
    u = (bits.double() * 2.0**-53).to(dtype)
    return u.clamp_(max=1.0 - torch.finfo(dtype).eps / 2)
