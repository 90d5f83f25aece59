"""What changes in a fabric task: the ``State`` of B environments (robot state, ``Scene``, hold counter), and
row-wise selection and replacement on such trees of tensors."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass(frozen=True)
class Scene:
    """One episode's goal and obstacles (fixed K slots, padded and masked)."""

    goal: Tensor  # (B, d) end-effector goal
    centers: Tensor  # (B, K, d) obstacle centers
    radii: Tensor  # (B, K) obstacle radii (> 0 where active)
    mask: Tensor  # (B, K) bool: True for an active obstacle


@dataclass(frozen=True)
class State:
    """The state of B environments: robot state, scene and the success hold counter."""

    q: Tensor  # (B, n)
    qd: Tensor  # (B, n)
    scene: Scene
    hold: Tensor  # (B,) int64: consecutive steps with the end effector within the success radius


def tree_put(state, index: Tensor, new):
    """A copy of ``state`` (a dataclass of tensors and such dataclasses) with rows ``index`` replaced by ``new``'s."""
    values = {}
    for field in dataclasses.fields(state):
        old, fresh = getattr(state, field.name), getattr(new, field.name)
        if dataclasses.is_dataclass(old):
            values[field.name] = tree_put(old, index, fresh)
        else:
            values[field.name] = old.index_put((index,), fresh)
    return type(state)(**values)


def tree_take(state, index: Tensor):
    """Rows ``index`` of a dataclass of tensors (and such dataclasses), e.g. a State or Scene."""
    values = {}
    for field in dataclasses.fields(state):
        v = getattr(state, field.name)
        values[field.name] = tree_take(v, index) if dataclasses.is_dataclass(v) else v[index]
    return type(state)(**values)


def tree_cat(trees: list):
    """Row-wise concatenation of dataclasses of tensors (and such dataclasses) of one type."""
    values = {}
    for field in dataclasses.fields(trees[0]):
        parts = [getattr(tree, field.name) for tree in trees]
        values[field.name] = tree_cat(parts) if dataclasses.is_dataclass(parts[0]) else torch.cat(parts)
    return type(trees[0])(**values)
