"""Learnable fabric constants behind parameterisations that keep the theorems' conditions for any raw value.

A float constant of a component (e.g. ``BarrierEnergy.lam``) becomes an ``nn.Parameter`` through
``torch.nn.utils.parametrize``: the module keeps reading ``self.lam``, now a 0-d tensor computed from an
unconstrained raw parameter (``parametrizations.lam.original``), so no component changes its code.

    Positive(floor)      value = floor + softplus(raw)                in (floor, inf)
    Bounded(low, high)   value = low (high / low) ** sigmoid(raw)     in [low, high], log-uniform in raw

Every raw value (+-1e3 included) maps to a finite value in the range, with a finite gradient, so no optimizer
step can leave it. ``make_learnable(fabric, factor=2)`` makes every learnable constant learnable in
``Bounded(v / factor, v * factor)`` around its built value v; ``learnable(module, name, constraint)`` one.

Each component declares its learnable constants in a class attribute (``BarrierEnergy.learnable = ("lam",)``; a
user's component does the same). The shipped ones and what their positive lower bounds keep (paper numbering):
    barrier metric lam (eq. 134) > 0         boundary-limiting barrier priorities (Def. 4.14)
    geometry gains (eq. 110, 132, 140) > 0   the barrier / posture geometries keep pushing away
    base inertia, posture metric (eq. 128) > 0   a positive definite root metric (Sec. 10.3.2)
    attractor k, m_hi, m_lo (eq. 124-125) > 0    a positive priority and, bounded above, a finite potential
    damping minimum (eq. 118) > 0            strict energy decrease: convergence (Prop. 8.1)
    damping gain, speed (eq. 118, 127) > 0
The upper bounds matter in discrete time: stiffness grows with the gains, so a fixed step dt resolves a
bounded range only. Measured on PointMass-v0's fabric (tests/test_parameters.py): every +-1e3 pattern of
``factor=2`` keeps zero violations and convergence at dt = 0.01 s; at the env's dt = 0.05 s one of 12
patterns steps across a barrier. Re-check dt (``torchfabrics.envs.harness``) for a learned fabric.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.nn.utils import parametrize

__all__ = ["Bounded", "Positive", "constants", "learnable", "learnable_constants", "make_learnable"]


class Positive(nn.Module):
    """value = floor + softplus(raw) > floor, for constants whose size is safe unbounded (floor > 0)."""

    def __init__(self, floor: float):
        super().__init__()
        if not (math.isfinite(floor) and floor > 0):
            raise ValueError(f"floor must be a finite number > 0; got {floor}")
        self.floor = float(floor)

    def forward(self, raw: Tensor) -> Tensor:
        """The constrained value of ``raw``."""
        return self.floor + F.softplus(raw)

    def right_inverse(self, value: Tensor) -> Tensor:
        """The raw value of ``value`` (> floor)."""
        y = value - self.floor
        return y + torch.log(-torch.expm1(-y))  # softplus^-1(y) = log(exp(y) - 1), stable for large y

    def contains(self, value: float) -> bool:
        return self.floor < value < math.inf

    def __repr__(self) -> str:
        return f"Positive(floor={self.floor:g})"


class Bounded(nn.Module):
    """value = low (high / low) ** sigmoid(raw) in [low, high] (0 < low < high), log-uniform in the raw value.

    The sigmoid saturates to the bounds for large |raw| (finite at +-1e3), so the value never leaves them.
    """

    def __init__(self, low: float, high: float):
        super().__init__()
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
            raise ValueError(f"Bounded needs finite 0 < low < high; got low={low}, high={high}")
        self.low, self.high = float(low), float(high)

    def forward(self, raw: Tensor) -> Tensor:
        """The constrained value of ``raw``."""
        return self.low * torch.exp(math.log(self.high / self.low) * torch.sigmoid(raw))

    def right_inverse(self, value: Tensor) -> Tensor:
        """The raw value of ``value`` (strictly inside (low, high))."""
        return torch.logit(torch.log(value / self.low) / math.log(self.high / self.low))

    def contains(self, value: float) -> bool:
        return self.low < value < self.high

    def __repr__(self) -> str:
        return f"Bounded(low={self.low:g}, high={self.high:g})"


def learnable(module: nn.Module, name: str, constraint: Positive | Bounded) -> nn.Module:
    """Make the float constant ``module.<name>`` an ``nn.Parameter`` behind ``constraint``; returns ``module``.

    The current value is the initial one and must lie strictly inside the constraint's range. Afterwards
    ``module.<name>`` is a 0-d tensor and the raw parameter is ``module.parametrizations.<name>.original``.
    Save with ``state_dict()`` (parametrized modules do not pickle whole).
    """
    if not isinstance(constraint, Positive | Bounded):
        raise TypeError(f"constraint must be a Positive or Bounded; got {type(constraint).__name__}")
    if parametrize.is_parametrized(module, name):
        raise ValueError(f"{type(module).__name__}.{name} is already learnable")
    value = getattr(module, name, None)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{type(module).__name__}.{name} must be a float constant; got {type(value).__name__}")
    if not constraint.contains(float(value)):
        raise ValueError(f"{type(module).__name__}.{name} = {value} is outside {constraint}")
    delattr(module, name)
    module.register_parameter(name, nn.Parameter(torch.tensor(float(value), dtype=torch.float64)))
    parametrize.register_parametrization(module, name, constraint)
    return module


def make_learnable(
    fabric: nn.Module,
    factor: float = 2.0,
    names: list[str] | None = None,
    ranges: dict[str, tuple[float, float]] | None = None,
) -> list[str]:
    """Make the learnable constants of ``fabric``'s modules (their ``learnable`` names) learnable:
    ``Bounded(v / factor, v * factor)`` around each built value v, or ``Bounded(*ranges[name])``.
    Returns the qualified names made learnable.

    ``names``: qualified names to pick (as ``learnable_constants`` lists them, e.g. ``"damping.minimum"``);
    None: every non-zero constant (a ratio range cannot contain 0). Modules shared by several terms (the
    attractor's weight) are parametrized once.
    """
    if not (math.isfinite(factor) and factor > 1):
        raise ValueError(f"factor must be a finite number > 1; got {factor}")
    found = learnable_constants(fabric)
    ranges = {} if ranges is None else dict(ranges)
    unknown = sorted((set(names or ()) | set(ranges)) - set(found))
    if unknown:
        raise ValueError(f"unknown learnable constant(s) {unknown}; valid: {sorted(found)}")
    picked = list(found) if names is None else list(names)
    for name in picked:
        module, attr = found[name]
        value = float(getattr(module, attr))
        low, high = ranges.get(name, (value / factor, value * factor))
        learnable(module, attr, Bounded(low, high))
    return picked


def learnable_constants(fabric: nn.Module) -> dict[str, tuple[nn.Module, str]]:
    """The non-zero float constants that ``fabric``'s modules declare ``learnable``: qualified name -> (module,
    attribute)."""
    found = {}
    for prefix, module in fabric.named_modules():
        for attr in getattr(type(module), "learnable", ()):
            value = getattr(module, attr)
            if isinstance(value, int | float) and value != 0 and not parametrize.is_parametrized(module, attr):
                found[f"{prefix}.{attr}" if prefix else attr] = (module, attr)
    return found


def constants(fabric: nn.Module) -> dict[str, Tensor]:
    """The current values of ``fabric``'s learnable constants: qualified name -> 0-d tensor."""
    out = {}
    for prefix, module in fabric.named_modules():
        if parametrize.is_parametrized(module):
            for attr in module.parametrizations:
                out[f"{prefix}.{attr}" if prefix else attr] = getattr(module, attr)
    return out
