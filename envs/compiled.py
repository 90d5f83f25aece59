"""An opt-in ``torch.compile``d env step for a fixed batch: the same results as ``FabricTask.step``, faster.

``torch.compile`` fuses the fabric's chains of small elementwise ops (its eager cost is memory traffic and
per-op overhead). The compiled function takes the state flat (``torchfabrics.tree.flatten``: any scene structure,
its obstacle sets padded to fixed slot counts, so a change in how many obstacles are active recompiles nothing).
The compiled region is ``FabricTask.transition(fast=True)`` and ``outcome``: every substep taken whole, with the
safe step's acceptance test (barrier distances keep their fraction, energy does not rise, all finite) but no retry,
and without the fabric's value checks (each would break the graph). Where every row passed every test, that *is*
the safe step's result; otherwise the step is recomputed eagerly (``FabricTask.step``), which substeps the rows
that need it and raises what the eager step raises. So a compiled step returns what the eager step returns, up to
floating-point rounding.

A compiled step that is recomputed eagerly ``GIVE_UP`` steps in a row (a miscompiled graph: inductor's PlanarArm
step at batch 1, see ``CompiledStep``) stops trying: the env steps eagerly from then on (``gave_up``, warned once),
so a compiled env is never much slower than an eager one.

Compiling costs tens of seconds per batch size (cached per process); ``euler`` and ``semi_implicit``
integrators only (RK4's stage evaluations make the graph several times larger for little gain).
"""

from __future__ import annotations

import types
import warnings

import torch
from torch import Tensor

from torchfabrics import tree
from torchfabrics.checks import unchecked

from .core import FabricTask, StepResult
from .state import State

COMPILABLE_METHODS = ("euler", "semi_implicit")
GIVE_UP = 8  # eager recomputations in a row after which a CompiledStep steps eagerly for good


def _fast_step(task: FabricTask, spec: tuple, *leaves: Tensor) -> tuple:
    """``task.outcome(task.transition(fast=True))`` on the flat tensors ``leaves`` of (state, action, clipped)
    (``torchfabrics.tree.flatten``, structure ``spec``: any scene, its obstacle sets padded to fixed slot counts),
    with the new state flat (same structure as the state's) and the transition's ``whole`` last."""
    state, a, clipped = tree.unflatten(spec, list(leaves))
    transition = task.transition(state, a, fast=True)
    new, obs, reward, terminated, info = task.outcome(transition, clipped)
    return (*tree.flatten(new)[0], obs, reward, terminated, info, transition.whole)


class CompiledStep:
    """``step(state, action)`` of ``task`` with its tensor math compiled once for the batch size in use; ``options``
    go to ``torch.compile`` (e.g. ``backend="aot_eager"``: traced, not code-generated, for tests)."""

    def __init__(self, task: FabricTask, **options):
        if task.config.method not in COMPILABLE_METHODS:
            raise ValueError(
                f"a compiled step needs method in {list(COMPILABLE_METHODS)}; the task uses {task.config.method!r}"
            )
        if task.action_mode == "ee_delta":  # its IK Jacobian is autograd's, which a full graph does not trace
            raise ValueError("a compiled step does not run action_mode='ee_delta' (its IK Jacobian comes from "
                             "torch.autograd.grad); step it eagerly (compile=False)")  # fmt: skip
        self.task = task
        # torch.compile caches graphs per code object, guarded on the task: with one shared code object every
        # CompiledStep in the process would add guards to one cache, until its recompile limit (8) fails.
        # A copy of the code object per instance gives each its own cache.
        own = _fast_step.__code__.replace()
        fast_step = types.FunctionType(own, _fast_step.__globals__, _fast_step.__name__)
        # inductor (torch 2.13) miscompiles PlanarArm's step at batch 1 (qd off by ~1): the acceptance test catches it,
        # the step is recomputed eagerly (``fallbacks``) and after GIVE_UP such steps the env steps eagerly. Passing
        # inductor options (reorder_for_locality off fixes that graph) makes PointMass's batch-1 step silently wrong
        # instead, so none are passed.
        self._fast_step = torch.compile(fast_step, **{"dynamic": False, "fullgraph": True, **options})
        self.fallbacks = 0  # compiled steps recomputed eagerly (a row failed the acceptance test)
        self.gave_up = False  # GIVE_UP fallbacks in a row: every later step is the eager one
        self._in_a_row = 0
        self._specs: dict = {}  # the flattened (state, action, clipped) structures seen
        self._warm = False  # the first step runs eagerly: it fills the lazy caches (e.g. constants cast to the dtype)

    def __call__(self, state: State, action: Tensor) -> StepResult:
        """``FabricTask.step``'s result."""
        if not self._warm or self.gave_up:
            self._warm = True
            return self.task.step(state, action)
        a, clipped = self.task.check_action(action, state.q.shape[0])
        leaves, spec = tree.flatten((state, a, clipped))
        spec = self._specs.setdefault(spec, spec)  # one spec object per structure: the graph's guards hold
        with torch.no_grad(), unchecked():
            *flat, obs, reward, terminated, info, whole = self._fast_step(self.task, spec, *leaves)
        new = tree.unflatten(spec[2][0], flat)  # the new state has the state's structure
        q, qd = new.q, new.qd
        finite = torch.isfinite(torch.cat([q, qd, obs, reward[:, None], info["energy"][:, None]], -1)).all()
        if not bool(finite & whole.all()):
            self.fallbacks += 1
            self._in_a_row += 1
            if self._in_a_row == GIVE_UP:
                self.gave_up = True
                warnings.warn(
                    f"the compiled env step failed the safe step's acceptance test {GIVE_UP} steps in a row (a "
                    f"miscompiled graph, or rows that keep needing substeps) at batch {state.q.shape[0]}; this env "
                    "steps eagerly from now on (the same results)",
                    stacklevel=3,
                )
            return self.task.step(state, action)  # the eager safe step substeps the rows that need it
        self._in_a_row = 0
        return StepResult(new, obs, reward, terminated, info)
