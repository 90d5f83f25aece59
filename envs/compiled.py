"""An opt-in ``torch.compile``d env step for a fixed batch: the same results as ``FabricTask.step``, faster.

``torch.compile`` fuses the fabric's chains of small elementwise ops (its eager cost is memory traffic and
per-op overhead). The fabric's value checks (NaN/inf, states inside limits and obstacles, singular metrics)
would each break the compiled graph, so the compiled region runs without them (``torchfabrics._checks.unchecked``)
and the checks move to its edges: the action is checked before (``check_action``), and after the step one
test covers what the eager fabric checks: every result is finite and every state the fabric evaluated (the
substeps' start states) keeps a clearance and limit margin above ``tolerance``. If that test fails, the step
is recomputed eagerly, which raises exactly the eager error (or, inside the tolerance, returns the eager
result). So a compiled step returns what the eager step returns, up to floating-point rounding.

Compiling costs tens of seconds per batch size (cached per process); ``euler`` and ``semi_implicit``
integrators only (an RK4 step also evaluates the fabric at intermediate stage states that are not measured).
"""

from __future__ import annotations

import types

import torch
from torch import Tensor

from torchfabrics._checks import unchecked

from .core import FabricTask, Scene, State

COMPILABLE_METHODS = ("euler", "semi_implicit")


def _flat_advance(task: FabricTask, q, qd, goal, centers, radii, mask, hold, a, clipped) -> tuple:
    """``task.advance`` with the audit, on flat tensors (what the compiled region takes and returns)."""
    state = State(q, qd, Scene(goal, centers, radii, mask), hold)
    new, obs, reward, terminated, info, audit = task.advance(state, a, clipped, audit=True)
    return new.q, new.qd, new.hold, obs, reward, terminated, info, audit


class CompiledStep:
    """``step(state, action)`` of ``task`` with its tensor math compiled once for the batch size in use.

    ``tolerance``: states evaluated by the fabric closer than this to an obstacle or a limit (m or rad) are
    recomputed eagerly, so the eager checks decide there.
    """

    def __init__(self, task: FabricTask, tolerance: float = 1e-4):
        if task.config.method not in COMPILABLE_METHODS:
            raise ValueError(
                f"a compiled step needs method in {list(COMPILABLE_METHODS)}; the task uses {task.config.method!r}"
            )
        self.task, self.tolerance = task, float(tolerance)
        # torch.compile caches graphs per code object, guarded on the task: with one shared code object every
        # CompiledStep in the process would add guards to one cache, until its recompile limit (8) fails.
        # A copy of the code object per instance gives each its own cache.
        own = _flat_advance.__code__.replace()
        advance = types.FunctionType(own, _flat_advance.__globals__, _flat_advance.__name__)
        self._advance = torch.compile(advance, dynamic=False, fullgraph=True)
        self._warm = False  # the first step runs eagerly: it fills the lazy caches (e.g. constants cast to the dtype)

    def __call__(self, state: State, action: Tensor) -> tuple:
        """``FabricTask.step``'s (new state, observations, rewards, terminations, info)."""
        if not self._warm:
            self._warm = True
            return self.task.step(state, action)
        a, clipped = self.task.check_action(action, state.q.shape[0])
        scene = state.scene
        with torch.no_grad(), unchecked():
            q, qd, hold, obs, reward, terminated, info, audit = self._advance(
                self.task, state.q, state.qd, scene.goal, scene.centers, scene.radii, scene.mask, state.hold, a, clipped
            )
        finite = torch.isfinite(torch.cat([q, qd, obs, reward[:, None], info["energy"][:, None]], -1)).all()
        if not bool(finite & (audit > self.tolerance).all()):
            return self.task.step(state, action)  # the eager step raises as the eager fabric does
        return State(q, qd, scene, hold), obs, reward, terminated, info
