"""The constants every fabric task shares (``TaskConfig``; robots subclass it) and their checks."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from torchfabrics import checks
from torchfabrics.integrate import INTEGRATORS

MAX_DT = 0.1  # s: the largest config dt, tested with every integrator (the safe step itself takes any dt)


@dataclass(frozen=True)
class TaskConfig:
    """Constants shared by every fabric task (robots add theirs). Units: m, s, rad."""

    dt: float  # integrator step (s)
    substeps: int  # integrator steps per env step
    method: str = "semi_implicit"  # torchfabrics integrator: "semi_implicit" = 1 fabric evaluation per substep
    target_scale: float = 1.0  # target modes: target = goal + target_scale * a (m)
    accel_scale: float = 1.0  # acceleration mode: qdd = accel_scale * a; the bound of joint_pd's and ee_delta's qdd
    pd_gain: float = 25.0  # joint_pd, ee_delta: the PD law's stiffness (1/s^2; damping 2 sqrt(pd_gain), critical)
    ee_scale: float = 0.1  # ee_delta: the end-effector target x* = ee + ee_scale * a (m)
    ik_damping: float = 0.05  # ee_delta: the damped least squares' damping (m)
    speed_scale: float = 2.0  # observed velocity tanh(qd / speed_scale)
    success_radius: float = 0.1  # m
    hold_steps: int = 5  # steps within the success radius that make a success
    success_bonus: float = 5.0  # reward on the success step
    collision_penalty: float = 5.0  # reward penalty on a step with a violation
    trap_fraction: float = 0.5  # share of episodes with a trap scene
    max_episode_steps: int = 100  # truncation (gymnasium TimeLimit / vector env counter)

    def __post_init__(self) -> None:
        """Every field checked for type, finiteness and range; errors name the field (robots' configs add theirs
        with ``self.check_fields``)."""
        check_fields(
            self,
            positive=("dt", "target_scale", "accel_scale", "pd_gain", "ee_scale", "ik_damping", "speed_scale")
            + ("success_radius",),
            non_negative=("success_bonus", "collision_penalty"),
            counts=("substeps", "hold_steps", "max_episode_steps"),
        )
        if self.dt > MAX_DT:
            raise ValueError(f"dt must be <= {MAX_DT} s (the largest step the guarantee tests cover); got {self.dt}")
        if not isinstance(self.method, str) or self.method not in INTEGRATORS:
            raise ValueError(f"method must be one of {sorted(INTEGRATORS)}; got {self.method!r}")
        if not 0.0 <= checks.check_real(self.trap_fraction, "trap_fraction") <= 1.0:
            raise ValueError(f"trap_fraction must be in [0, 1]; got {self.trap_fraction}")

    def check_fields(self, **groups) -> None:
        """``check_fields(self, **groups)``, for the robots' configs' ``__post_init__``."""
        check_fields(self, **groups)


def check_fields(
    config,
    positive=(),
    non_negative=(),
    counts=(),
    ranges=(),
    positive_ranges=(),
) -> None:
    """Check the named fields of a config dataclass, each error naming its field: ``positive`` finite numbers
    > 0, ``non_negative`` >= 0, ``counts`` integers >= 1, ``ranges`` (lo, hi) with 0 <= lo <= hi and
    ``positive_ranges`` (lo, hi) with 0 < lo <= hi. Bools and strings are not numbers (TypeError)."""
    for name in positive:
        checks.check_positive(getattr(config, name), name)
    for name in non_negative:
        checks.check_positive(getattr(config, name), name, allow_zero=True)
    for name in counts:
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"{name} must be a positive integer; got {value!r} ({type(value).__name__})")
        if value < 1:
            raise ValueError(f"{name} must be a positive integer; got {value!r}")
    for name in ranges:
        checks.check_interval(getattr(config, name), name, low=0.0)
    for name in positive_ranges:
        checks.check_interval(getattr(config, name), name, low=0.0, open_low=True)


def make_config(config_class: type[TaskConfig], overrides: dict) -> TaskConfig:
    """``config_class()`` with ``overrides``; an unknown name raises a TypeError listing the valid ones."""
    valid = [f.name for f in dataclasses.fields(config_class)]
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        raise TypeError(f"unknown config argument(s) {unknown}; valid: {sorted(valid)}")
    return config_class(**overrides)


def preset_config(preset_class: type, config: TaskConfig):
    """A ``torchfabrics.presets`` config (e.g. ``PointMassFabric``) from the same-named fields of a task ``config``
    (the task configs carry their fabric's constants under the preset's names; the others keep their defaults)."""
    names = [f.name for f in dataclasses.fields(preset_class) if hasattr(config, f.name)]
    return preset_class(**{name: getattr(config, name) for name in names})
