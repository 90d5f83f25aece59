"""A fabric as a differentiable network layer: states and the potential's parameters in, accelerations or a
rollout out, with gradients w.r.t. the states, the inputs and the fabric's learnable constants.

    layer = FabricLayer(fabric)                             # accelerations
    qdd = layer(q, qd, goal=target)                         # (B, n)
    layer = FabricLayer(fabric, steps=50, dt=0.01)          # a 50-step rollout
    qs, qds = layer(q, qd, goal=target, gain=g)             # (B, 51, n) each, the start included

``target``, ``g`` come from an upstream network (e.g. ``g = g_max * sigmoid(net(obs))``: a bounded gain
keeps the potential finite, Def. 4.3); the fabric's constants learn through ``torchfabrics.parameters``.
Inputs are held fixed over a rollout; the layer keeps no state between calls.

Cost of a rollout of T steps (measured in ``bench/bench_layer.py``): 4T fabric evaluations with "rk4" (the
default), T with "semi_implicit" or "euler", a backward pass of ~2-3x the forward, and stored activations that
grow linearly with T.
``checkpoint_every=k`` stores only every k-th state and recomputes each block in the backward pass
(about one extra forward pass). ``truncate_every=k`` detaches the state every k steps (truncated
backprop through time): gradients reach back at most k steps, which bounds their growth over long
horizons (inputs and constants still get gradients from every block); it saves memory only if the
loss of each block is backpropagated before the next block runs (see ``examples/apg_planar_arm.py``).

torch.func: ``functional_call(layer, params, (q, qd), inputs, tie_weights=False)`` with ``grad`` / ``jacrev``
works (tested; ``tie_weights=False`` because the attractor's weight is one module shared by two terms, which
torch 2.13 otherwise restores as plain tensors). ``vmap`` (e.g. over parameter sets) and ``jacfwd`` (which
vmaps the forward pass) do not, in torch 2.13: every entry point validates states and metrics with
data-dependent checks (finite values, inside the limits, a non-singular root metric), which vmap cannot
trace, and a failed vmap can leave functorch in a state where later transforms in the process fail; run
parameter sets as separate calls instead.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .checks import check_positive, check_state
from .fabric import Fabric
from .integrate import DEFAULT_METHOD, INTEGRATORS, rollout


def _count(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer; got {value!r}")
    return value


class FabricLayer(nn.Module):
    """``fabric`` as a layer: ``layer(q, qd, **inputs)`` -> qdd (B, n) if ``steps == 0``, else the rollout
    (positions, velocities), each (B, steps + 1, n).

    Args:
        fabric: the ``Fabric`` (its constants may be learnable, ``torchfabrics.parameters``).
        steps: rollout length (0: return accelerations).
        dt: integrator step (s), needed when ``steps > 0``.
        method: integrator ("euler", "semi_implicit", "rk4" (the default, as in step and rollout)).
        checkpoint_every: gradient checkpointing block length (0: off).
        truncate_every: truncated-backprop block length (0: off): the state is detached every k steps.
        tolerance: stop the rollout once every row is at rest within it (``integrate.at_rest``): the result then
            holds fewer than steps + 1 states (None: always ``steps``).
    """

    def __init__(
        self,
        fabric: Fabric,
        steps: int = 0,
        dt: float | None = None,
        method: str = DEFAULT_METHOD,
        checkpoint_every: int = 0,
        truncate_every: int = 0,
        tolerance: float | None = None,
    ):
        super().__init__()
        if not isinstance(fabric, Fabric):
            raise TypeError(f"fabric must be a torchfabrics.Fabric; got {type(fabric).__name__}")
        self.fabric, self.steps = fabric, _count(steps, "steps")
        if not isinstance(method, str) or method not in INTEGRATORS:
            raise ValueError(f"unknown integrator method {method!r}; valid: {sorted(INTEGRATORS)}")
        if self.steps and dt is None:
            raise ValueError("dt is needed for a rollout (steps > 0)")
        self.dt, self.method = None if dt is None else check_positive(dt, "dt"), method
        self.checkpoint_every = _count(checkpoint_every, "checkpoint_every")
        self.truncate_every = _count(truncate_every, "truncate_every")
        self.tolerance = None if tolerance is None else check_positive(tolerance, "tolerance")

    @property
    def inputs(self) -> tuple[str, ...]:
        """The per-call inputs (keyword arguments) the fabric needs."""
        return self.fabric.inputs

    def forward(self, q: Tensor, qd: Tensor, **inputs: Tensor):
        """qdd (B, n) if ``steps == 0``, else the rollout (positions, velocities), each (B, steps + 1, n)."""
        q, qd = check_state(q, qd)
        if self.steps == 0:
            return self.fabric(q, qd, **inputs)
        block = self.truncate_every or self.steps
        qs, qds, done = [q[:, None]], [qd[:, None]], 0
        while done < self.steps:
            k = min(block, self.steps - done)
            if done:  # truncated backprop: the next block starts from a detached state
                q, qd = q.detach(), qd.detach()
            options = {"tolerance": self.tolerance, "return_report": True}
            bq, bqd, report = rollout(self.fabric, q, qd, self.dt, k, self.method, self.checkpoint_every, **options,
                                      **inputs)  # fmt: skip
            qs.append(bq[:, 1:])
            qds.append(bqd[:, 1:])
            q, qd, done = bq[:, -1], bqd[:, -1], done + k
            if report.converged is not None and bool(report.converged.all()):
                break
        return torch.cat(qs, 1), torch.cat(qds, 1)

    def extra_repr(self) -> str:
        return (
            f"steps={self.steps}, dt={self.dt}, method={self.method!r}, "
            f"checkpoint_every={self.checkpoint_every}, truncate_every={self.truncate_every}, "
            f"tolerance={self.tolerance}"
        )
