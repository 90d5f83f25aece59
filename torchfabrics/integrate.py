"""Integrators and differentiable rollouts of second-order systems qdd = accel(q, qd, **inputs)."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor
from torch.utils.checkpoint import checkpoint

from ._checks import check_positive, check_state

Accel = Callable[..., Tensor]  # accel(q (B, n), qd (B, n), **inputs) -> qdd (B, n)


def _euler(accel: Accel, q: Tensor, qd: Tensor, dt: float, inputs: dict) -> tuple[Tensor, Tensor]:
    qdd = accel(q, qd, **inputs)
    return q + dt * qd, qd + dt * qdd


def _semi_implicit(accel: Accel, q: Tensor, qd: Tensor, dt: float, inputs: dict) -> tuple[Tensor, Tensor]:
    qd_next = qd + dt * accel(q, qd, **inputs)
    return q + dt * qd_next, qd_next


def _rk4(accel: Accel, q: Tensor, qd: Tensor, dt: float, inputs: dict) -> tuple[Tensor, Tensor]:
    k1q, k1v = qd, accel(q, qd, **inputs)
    k2q, k2v = qd + 0.5 * dt * k1v, accel(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, **inputs)
    k3q, k3v = qd + 0.5 * dt * k2v, accel(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, **inputs)
    k4q, k4v = qd + dt * k3v, accel(q + dt * k3q, qd + dt * k3v, **inputs)
    return (
        q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
        qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v),
    )


INTEGRATORS = {"euler": _euler, "semi_implicit": _semi_implicit, "rk4": _rk4}


def _integrator(method: str):
    if method not in INTEGRATORS:
        raise ValueError(f"unknown integrator method {method!r}; valid: {sorted(INTEGRATORS)}")
    return INTEGRATORS[method]


def step(accel: Accel, q: Tensor, qd: Tensor, dt: float, method: str = "rk4", **inputs: Tensor):
    """One integration step of qdd = accel(q, qd, **inputs); returns (q, qd) at t + dt, each (B, n).

    ``method``: "euler" (explicit), "semi_implicit" (symplectic Euler) or "rk4".
    """
    q, qd = check_state(q, qd)
    return _integrator(method)(accel, q, qd, check_positive(dt, "dt"), inputs)


def rollout(
    accel: Accel,
    q: Tensor,
    qd: Tensor,
    dt: float,
    steps: int,
    method: str = "rk4",
    checkpoint_every: int = 0,
    **inputs: Tensor,
) -> tuple[Tensor, Tensor]:
    """Integrate ``steps`` steps; returns positions and velocities (B, steps + 1, n), start included.

    Differentiable end to end. Backprop memory grows with ``steps`` (every stage of every step is kept);
    ``checkpoint_every=k`` recomputes each block of k steps in the backward pass instead, storing
    only the block boundaries (about steps/k states) at the cost of one extra forward pass.
    """
    q, qd = check_state(q, qd)
    if int(steps) != steps or steps < 0:
        raise ValueError(f"steps must be a non-negative integer; got {steps}")
    if int(checkpoint_every) != checkpoint_every or checkpoint_every < 0:
        raise ValueError(f"checkpoint_every must be a non-negative integer; got {checkpoint_every}")
    integrate, dt = _integrator(method), check_positive(dt, "dt")

    def block(q: Tensor, qd: Tensor, k: int) -> tuple[Tensor, Tensor]:
        qs, qds = [], []
        for _ in range(k):
            q, qd = integrate(accel, q, qd, dt, inputs)
            qs.append(q)
            qds.append(qd)
        return torch.stack(qs, 1), torch.stack(qds, 1)

    qs, qds, done = [q[:, None]], [qd[:, None]], 0
    while done < steps:
        k = steps - done if checkpoint_every == 0 else min(checkpoint_every, steps - done)
        if checkpoint_every and torch.is_grad_enabled():
            bq, bqd = checkpoint(block, q, qd, k, use_reentrant=False)
        else:
            bq, bqd = block(q, qd, k)
        qs.append(bq)
        qds.append(bqd)
        q, qd, done = bq[:, -1], bqd[:, -1], done + k
    return torch.cat(qs, 1), torch.cat(qds, 1)
