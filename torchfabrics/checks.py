"""Input validation shared by every public entry point (public: envs, train and user maps use it too).

All checks raise ``TypeError`` (not a tensor, wrong dtype/device) or ``ValueError`` (shape, range,
NaN/inf) with a message that names the argument and the expected shape. ``unchecked()`` switches the value
checks off in the calling thread only (a ``threading.local``, which ``torch.compile`` guards on), never
process-wide.
"""

from __future__ import annotations

import math
import numbers
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import Tensor

FLOAT_DTYPES = (torch.float32, torch.float64)  # the supported state dtypes (linalg has no half-precision solve)

_DATA_CHECKS = threading.local()  # .on: False inside unchecked(); unset (on) in every new thread


def data_checks() -> bool:
    """Whether per-call checks of tensor *values* run (NaN/inf, states inside limits and obstacles, singular
    metrics). Always on, except inside ``unchecked()``."""
    return getattr(_DATA_CHECKS, "on", True)


@contextmanager
def unchecked() -> Iterator[None]:
    """Skip the value checks (each costs a device sync and breaks a ``torch.compile`` graph) in a region whose
    caller validates its inputs before and its results after (the compiled env step does); shape, dtype and
    input-name checks still run."""
    previous, _DATA_CHECKS.on = data_checks(), False
    try:
        yield
    finally:
        _DATA_CHECKS.on = previous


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
    expected = lambda: "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"  # noqa: E731  (when raising)
    if not isinstance(value, Tensor):
        raise TypeError(f"{name} must be a torch.Tensor of shape {expected()}; got {type(value).__name__}")
    if not value.is_floating_point():
        raise TypeError(f"{name} must be a floating-point tensor; got dtype {value.dtype}")
    if value.dtype not in FLOAT_DTYPES:
        raise TypeError(f"{name} must have dtype torch.float32 or torch.float64; got {value.dtype} (cast it first)")
    if value.ndim != len(shape) or any(isinstance(s, int) and value.shape[i] != s for i, s in enumerate(shape)):
        hint = " (add a batch dimension, e.g. x[None])" if value.ndim == len(shape) - 1 else ""
        raise ValueError(f"{name} must have shape {expected()}; got {tuple(value.shape)}{hint}")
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
    """Every required per-call input is given, and nothing unknown is (a misspelt name is named as unknown, with
    the input it leaves missing)."""
    valid = sorted(required)
    missing = [k for k in valid if k not in given]
    unknown = sorted(k for k in given if k not in required)
    if unknown:
        also = f" (and missing {missing})" if missing else ""
        raise ValueError(f"{where}: unknown input(s) {unknown}{also}; valid inputs: {valid}")
    if missing:
        raise ValueError(f"{where}: missing input(s) {missing}; valid inputs: {valid}")


def check_real(value: object, name: str) -> float:
    """A finite real scalar (int, float, numpy scalar or one-element tensor; not a bool or a str) as a float."""
    if isinstance(value, Tensor) and value.numel() == 1 and not value.is_complex() and value.dtype != torch.bool:
        v = float(value)
    elif isinstance(value, numbers.Real) and not isinstance(value, bool):
        v = float(value)
    else:
        raise TypeError(f"{name} must be a real number; got {value!r} ({type(value).__name__})")
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number; got {value}")
    return v


def check_positive(value: float, name: str, allow_zero: bool = False) -> float:
    """A finite scalar > 0 (or >= 0)."""
    try:
        v = check_real(value, name)
    except ValueError:
        v = float("nan")
    if not (v >= 0 if allow_zero else v > 0):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0; got {value}")
    return v


def check_range(
    value: float, name: str, low: float | None = None, high: float | None = None, open_low=False, open_high=False
) -> float:
    """A finite scalar in [low, high] (``open_low`` / ``open_high``: excluding the bound; None: unbounded)."""
    v = check_real(value, name)
    below = low is not None and (v <= low if open_low else v < low)
    above = high is not None and (v >= high if open_high else v > high)
    if below or above:
        lo = "(-inf" if low is None else f"{'(' if open_low else '['}{low:g}"
        hi = "inf)" if high is None else f"{high:g}{')' if open_high else ']'}"
        raise ValueError(f"{name} must be a finite number in {lo}, {hi}; got {value}")
    return v


def check_int(value: object, name: str, minimum: int | None = 0) -> int:
    """An integer (int or numpy integer; not a bool, nor an integral float) >= ``minimum`` (None: any)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer; got {value!r} ({type(value).__name__})")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value}")
    return int(value)


def check_instance(value: object, name: str, kind: type | tuple[type, ...], optional: bool = False) -> object:
    """``value`` is a ``kind`` (or None if ``optional``); raises TypeError naming ``name``."""
    if (value is None and optional) or isinstance(value, kind):
        return value
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = " or ".join(k.__name__ for k in kinds) + (" or None" if optional else "")
    raise TypeError(f"{name} must be a {names}; got {type(value).__name__}")


def check_array(value: object, name: str, shape: tuple[int | str | None, ...] | None, dtype=torch.float64) -> Tensor:
    """Array-like data (a list, tuple, numpy array or tensor of real numbers) as a finite float64 (or ``dtype``)
    tensor of ``shape`` (entries as in ``check_tensor``; None: any shape); raises TypeError / ValueError naming
    ``name``."""
    if isinstance(value, str | bytes) or value is None:
        raise TypeError(f"{name} must be an array of numbers; got {value!r}")
    try:
        t = value.detach().cpu() if isinstance(value, Tensor) else torch.as_tensor(value, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError) as error:
        raise TypeError(f"{name} must be an array of numbers; got {value!r} ({error})") from None
    if t.dtype == torch.bool or t.is_complex():
        raise TypeError(f"{name} must hold real numbers; got dtype {t.dtype}")
    t = t.to(dtype) if shape is None else check_tensor(t.to(dtype), name, shape, finite=False)
    if not bool(torch.isfinite(t).all()):  # constant data: checked even inside ``unchecked()``
        raise ValueError(f"{name} must be finite; it contains NaN or inf")
    return t


def check_numbers(value: object, name: str, length: int | None = None, low: float | None = None, open_low=False):
    """A tuple (or list) of finite real numbers, of ``length`` entries (None: any, at least one), each >= ``low``
    (> with ``open_low``; None: unbounded); returned as a tuple of floats. Messages name ``name`` and the entry."""
    if not isinstance(value, tuple | list):
        raise TypeError(f"{name} must be a tuple of numbers; got {value!r} ({type(value).__name__})")
    if (length is not None and len(value) != length) or len(value) == 0:
        raise ValueError(f"{name} must hold {length or 'at least 1'} numbers; got {len(value)}: {tuple(value)}")
    return tuple(check_range(v, f"{name}[{i}]", low, open_low=open_low) for i, v in enumerate(value))


def check_interval(value: object, name: str, low: float | None = None, open_low=False, strict=False):
    """A range (lo, hi) of two finite numbers with lo <= hi (lo < hi with ``strict``) and lo >= ``low``
    (> with ``open_low``); returned as a tuple of floats."""
    lo, hi = check_numbers(value, name, 2, low, open_low)
    if hi < lo or (strict and hi == lo):
        raise ValueError(f"{name} must be a range (lo, hi) with lo {'<' if strict else '<='} hi; got {(lo, hi)}")
    return lo, hi
