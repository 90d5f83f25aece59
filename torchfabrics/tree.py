"""Row-wise operations on trees of tensors: a tensor, a dataclass of them (``Spheres``, an env's ``State``), a tuple,
list or dict of trees, nested. Leaves that are not tensors (None, numbers, strings) are carried along unchanged.

Every tensor leaf is batch-first (B, ...). The one walk over such trees that the fabric, the safe step, the compiled
and exported paths and the envs share::

    take(tree, index, batch)    rows ``index`` of every leaf with ``batch`` rows (others are shared by all rows)
    put(tree, index, new)       a copy with rows ``index`` replaced by ``new``'s rows
    cat(trees)                  row-wise concatenation
    broadcast(tree, batch)      batch-1 leaves expanded to ``batch`` rows
    flatten(tree)               (leaves, spec): the tensors in a fixed order and the hashable structure
    unflatten(spec, leaves)     the tree again
    moving(tree), advance(tree, dt)   whether any node moves over time, and the tree dt later

Dataclasses are rebuilt field by field without running their ``__post_init__``: rows of valid data are valid (and
a rebuilt input costs no second validation, nor a graph break when compiled).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable

import torch
from torch import Tensor

__all__ = ["advance", "broadcast", "cat", "flatten", "map_tensors", "moving", "paths", "put", "take", "unflatten"]


def _is_dataclass(value) -> bool:
    return dataclasses.is_dataclass(value) and not isinstance(value, type)


def rebuild(value, **fields):
    """A copy of the dataclass ``value`` with ``fields`` replaced, without running ``__post_init__``."""
    new = copy.copy(value)
    for name, field in fields.items():
        object.__setattr__(new, name, field)
    return new


def map_tensors(fn: Callable, tree, *others):
    """``tree`` with every tensor leaf t replaced by ``fn(t, *matching leaves of others)`` (same structure)."""
    if isinstance(tree, Tensor):
        return fn(tree, *others)
    if _is_dataclass(tree):
        names = [f.name for f in dataclasses.fields(tree)]
        parts = {n: map_tensors(fn, getattr(tree, n), *(getattr(o, n) for o in others)) for n in names}
        return rebuild(tree, **parts)
    if isinstance(tree, tuple | list):
        parts = [map_tensors(fn, t, *(o[i] for o in others)) for i, t in enumerate(tree)]
        return type(tree)(parts) if not hasattr(tree, "_fields") else type(tree)(*parts)
    if isinstance(tree, dict):
        return {k: map_tensors(fn, v, *(o[k] for o in others)) for k, v in tree.items()}
    return tree


def take(tree, index: Tensor, batch: int | None = None):
    """Rows ``index`` (R,) of every tensor leaf whose leading size is ``batch`` (None: of every tensor leaf with a
    leading dim); other leaves (a batch-1 or 0-d tensor, a constant) are shared by every row."""

    def rows(t: Tensor) -> Tensor:
        return t[index] if t.ndim and (batch is None or t.shape[0] == batch) else t

    return map_tensors(rows, tree)


def put(tree, index: Tensor, new):
    """A copy of ``tree`` with rows ``index`` (R,) of every tensor leaf replaced by the leaves of ``new`` (same
    structure, R rows)."""
    return map_tensors(lambda old, fresh: old.index_put((index,), fresh), tree, new)


def cat(trees: list):
    """Row-wise concatenation of trees of one structure."""
    return map_tensors(lambda *parts: torch.cat(parts), trees[0], *trees[1:])


def broadcast(tree, batch: int):
    """``tree`` with every batch-1 tensor leaf expanded to ``batch`` rows (a view)."""
    if batch == 1:
        return tree
    return map_tensors(lambda t: t.expand(batch, *t.shape[1:]) if t.ndim and t.shape[0] == 1 else t, tree)


def flatten(tree) -> tuple[list[Tensor], tuple]:
    """The tensor leaves of ``tree`` in a fixed order, and its structure ``spec`` (hashable: the classes, field
    names, keys and non-tensor leaves), so that ``unflatten(spec, leaves)`` rebuilds it."""
    leaves: list[Tensor] = []

    def walk(t):
        if isinstance(t, Tensor):
            leaves.append(t)
            return ("tensor",)
        if _is_dataclass(t):
            names = tuple(f.name for f in dataclasses.fields(t))
            return ("dataclass", t, names, tuple(walk(getattr(t, n)) for n in names))
        if isinstance(t, tuple | list):
            return ("sequence", type(t), tuple(walk(v) for v in t))
        if isinstance(t, dict):
            return ("dict", tuple(t), tuple(walk(v) for v in t.values()))
        return ("leaf", t)

    spec = walk(tree)
    return leaves, _hashable(spec)


def paths(tree, name: str = "") -> list[str]:
    """The names of ``tree``'s tensor leaves in ``flatten`` order: ``name.field`` for dataclass fields,
    ``name[i]`` for sequence entries, ``name[key]`` for dict entries."""
    if isinstance(tree, Tensor):
        return [name]
    if _is_dataclass(tree):
        return [p for f in dataclasses.fields(tree) for p in paths(getattr(tree, f.name), f"{name}.{f.name}")]
    if isinstance(tree, tuple | list):
        return [p for i, v in enumerate(tree) for p in paths(v, f"{name}[{i}]")]
    if isinstance(tree, dict):
        return [p for k, v in tree.items() for p in paths(v, f"{name}[{k!r}]")]
    return []


def _hashable(spec: tuple) -> tuple:
    """The spec with each dataclass instance replaced by its class (the instance is kept only as a template)."""
    if spec[0] == "dataclass":
        return ("dataclass", _Template(spec[1]), spec[2], tuple(_hashable(s) for s in spec[3]))
    if spec[0] == "sequence":
        return ("sequence", spec[1], tuple(_hashable(s) for s in spec[2]))
    if spec[0] == "dict":
        return ("dict", spec[1], tuple(_hashable(s) for s in spec[2]))
    return spec


class _Template:
    """A dataclass instance as a spec entry: equal and hashed by its class (its fields are the entry's children), so
    that the specs of trees of one structure are equal; the instance is the template ``unflatten`` rebuilds."""

    def __init__(self, value):
        self.value = value

    def __eq__(self, other) -> bool:
        return isinstance(other, _Template) and type(other.value) is type(self.value)

    def __hash__(self) -> int:
        return hash(type(self.value))


def unflatten(spec: tuple, leaves: list[Tensor]):
    """The tree of structure ``spec`` (from ``flatten``) with the tensor ``leaves`` in order."""
    it = iter(leaves)

    def build(s):
        kind = s[0]
        if kind == "tensor":
            return next(it)
        if kind == "dataclass":
            return rebuild(s[1].value, **{n: build(c) for n, c in zip(s[2], s[3], strict=True)})
        if kind == "sequence":
            parts = [build(c) for c in s[2]]
            return s[1](*parts) if hasattr(s[1], "_fields") else s[1](parts)
        if kind == "dict":
            return {k: build(c) for k, c in zip(s[1], s[2], strict=True)}
        return s[1]

    return build(spec)


def moving(tree) -> bool:
    """Whether any node of ``tree`` moves over time (has a truthy ``moving``: an obstacle set or ``Goal`` with a
    velocity or acceleration)."""
    if getattr(tree, "moving", False) is True:
        return True
    if isinstance(tree, tuple | list):
        return any(moving(t) for t in tree)
    if isinstance(tree, dict):
        return any(moving(t) for t in tree.values())
    return False


def advance(tree, dt):
    """``tree`` ``dt`` later (s; a float or a (B,) tensor, one time per row): every moving node ``n`` replaced by
    ``n.at(dt)``; everything else as it is."""
    if getattr(tree, "moving", False) is True:
        return tree.at(dt)
    if isinstance(tree, tuple | list) and not hasattr(tree, "_fields"):
        return type(tree)(advance(t, dt) for t in tree)
    if isinstance(tree, dict):
        return {k: advance(v, dt) for k, v in tree.items()}
    return tree
