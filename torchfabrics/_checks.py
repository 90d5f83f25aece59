"""Input validation shared by every public entry point.

All checks raise ``TypeError`` (not a tensor, wrong dtype/device) or ``ValueError`` (shape, range,
NaN/inf) with a message that names the argument and the expected shape.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import Tensor

_DATA_CHECKS = {"on": True}


def data_checks() -> bool:
    """Whether per-call checks of tensor *values* run (NaN/inf, states inside limits and obstacles, singular
    metrics). Always on, except inside ``unchecked()``."""
    return _DATA_CHECKS["on"]


@contextmanager
def unchecked() -> Iterator[None]:
    """Skip the value checks (each costs a device sync and breaks a ``torch.compile`` graph) in a region whose
    caller validates its inputs before and its results after (the compiled env step does); shape, dtype and
    input-name checks still run."""
    previous, _DATA_CHECKS["on"] = _DATA_CHECKS["on"], False
    try:
        yield
    finally:
        _DATA_CHECKS["on"] = previous


def check_tensor(
    value: object,
    name: str,
    shape: tuple[int | str | None, ...],
    like: Tensor | None = None,
    finite: bool = True,
) -> Tensor:
    """Check ``value`` is a floating tensor of ``shape`` and return it.

    ``shape`` entries: an int (exact size), a str (a named size, only for the message) or None (any).
    ``like``: dtype and device must match this tensor.
    """
    expected = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
    if not isinstance(value, Tensor):
        raise TypeError(f"{name} must be a torch.Tensor of shape {expected}; got {type(value).__name__}")
    if not value.is_floating_point():
        raise TypeError(f"{name} must be a floating-point tensor; got dtype {value.dtype}")
    if value.ndim != len(shape) or any(isinstance(s, int) and value.shape[i] != s for i, s in enumerate(shape)):
        hint = " (add a batch dimension, e.g. x[None])" if value.ndim == len(shape) - 1 else ""
        raise ValueError(f"{name} must have shape {expected}; got {tuple(value.shape)}{hint}")
    if like is not None and (value.dtype != like.dtype or value.device != like.device):
        raise TypeError(
            f"{name} must have dtype {like.dtype} on {like.device} (like q); got {value.dtype} on {value.device}"
        )
    if finite and data_checks() and not bool(torch.isfinite(value).all()):
        raise ValueError(f"{name} must be finite; it contains NaN or inf")
    return value


def check_state(q: object, qd: object, n: int | None = None) -> tuple[Tensor, Tensor]:
    """Check a batch of states: q, qd of shape (B, n), same dtype/device, finite."""
    q = check_tensor(q, "q", ("B", "n" if n is None else n))
    qd = check_tensor(qd, "qd", (q.shape[0], q.shape[1]), like=q)
    return q, qd


def check_inputs(given: dict, required: set[str], where: str) -> None:
    """Every required per-call input is given, and nothing unknown is."""
    valid = sorted(required)
    missing = [k for k in valid if k not in given]
    unknown = sorted(k for k in given if k not in required)
    if missing:
        raise ValueError(f"{where}: missing input(s) {missing}; valid inputs: {valid}")
    if unknown:
        raise ValueError(f"{where}: unknown input(s) {unknown}; valid inputs: {valid}")


def check_positive(value: float, name: str, allow_zero: bool = False) -> float:
    """A finite scalar > 0 (or >= 0)."""
    v = float(value)
    ok = v >= 0 if allow_zero else v > 0
    if not (ok and v < float("inf")):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0; got {value}")
    return v
