"""Counter-based random numbers: every episode's draws are a pure function of its 63-bit key.

The key of episode e of an env seeded s is ``episode_key(s, e)``, so a batch of resets is one tensor
op, and sub-env i of a vector env seeded s replays exactly the episodes of a single env seeded s + i.
The mixer is splitmix64 (Steele et al., 2014) in wrapping int64 arithmetic. A scene sampler names its draws
with ``Draws``.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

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


class Draws:
    """A scene sampler's uniform numbers per episode, allocated by name: each name takes the next columns of the
    key's stream, in the order given, as a tensor (B, *shape). A draw keeps its numbers while the names before
    it keep their shapes (append new names; ``spare`` columns keep later numbers when a draw is dropped).

        DRAWS = Draws(trap=(), center=(2,), extra=(3, 5))
        u = DRAWS.draw(keys, torch.float32)  # u.trap (B,), u.center (B, 2), u.extra (B, 3, 5): columns 0, 1-2, 3-17
    """

    def __init__(self, **shapes: tuple[int, ...]):
        self.shapes = {name: tuple(shape) for name, shape in shapes.items()}
        for name, shape in self.shapes.items():
            if not all(isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in shape):
                raise ValueError(f"draw {name!r} needs a shape of positive integers; got {shape!r}")
        self.count = sum(math.prod(shape) for shape in self.shapes.values())

    def draw(self, keys: Tensor, dtype: torch.dtype, device: torch.device | str | None = None) -> SimpleNamespace:
        """The named draws of the episodes with ``keys`` (B,) int64 (``uniform(keys, self.count, ...)``, split)."""
        u, start, named = uniform(keys, self.count, dtype, device), 0, {}
        for name, shape in self.shapes.items():
            size = math.prod(shape)
            named[name] = u[:, start : start + size].reshape(u.shape[0], *shape)
            start += size
        return SimpleNamespace(**named)
