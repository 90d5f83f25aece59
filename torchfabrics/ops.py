"""Small differentiable helpers used across components (all batched over leading dims)."""

from __future__ import annotations

import torch
from torch import Tensor


def norm(x: Tensor, keepdim: bool = False) -> Tensor:
    """Euclidean norm over the last dim, written so nested forward-mode AD composes with backward.

    (``torch.linalg.vector_norm`` fails under jvp-of-jvp followed by backward in torch 2.13.)
    """
    return torch.sqrt((x * x).sum(-1, keepdim=keepdim))


def sq_norm(x: Tensor, keepdim: bool = False) -> Tensor:
    """Squared Euclidean norm over the last dim."""
    return (x * x).sum(-1, keepdim=keepdim)


def tanh_switch(value: Tensor, rate: float, center: float) -> Tensor:
    """0.5 (tanh(-rate (value - center)) + 1): ~1 for value << center, ~0 for value >> center (eq. 126, 156)."""
    return 0.5 * (torch.tanh(-rate * (value - center)) + 1.0)


def approach_switch(x: Tensor, xd: Tensor) -> Tensor:
    """The velocity switch of eq. 135 on distance spaces: 1 while approaching (xd < 0), else 0."""
    return (xd < 0).to(xd.dtype)
