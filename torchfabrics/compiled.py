"""Compiled and exported fabrics: the eager fabric's results, with its value checks moved to the edges.

``torchfabrics.compile(fabric)`` is a callable with the fabric's signature, ``(q, qd, return_info=False, **inputs)``.
The compiled region is the whole fabric call without its value checks (each would break the graph); instead it
returns one flag per row, ``ok``: the state, inputs and qdd finite, every barrier distance > 0 (inside the limits,
outside obstacles and self-collision), every gain input >= 0 and the root metric well conditioned. Where ``ok``
holds, that *is* the eager result (up to rounding); where it fails, the call runs eagerly, which raises the eager
error (or, for a state that is merely unusual, returns the eager result). Shapes, dtypes and input names are
checked before, as eagerly.

Graphs: one for batch 1 (torch specialises sizes 0 and 1) and one with a dynamic batch for every B >= 2, per kind of
call (grad mode, device, each input's dtype and trailing shape); ``compiled.compiles`` counts them
(``compiled.compile_seconds`` their compile times, also logged at INFO level; ``compiled.fallbacks`` the calls
whose edge check failed and that ran eagerly). Each has its own torch.compile cache entry, so its guards are
skipped after the first compiled call. Inductor's caches (on by default, in the system temp folder) make a second
process compile faster (bench/bench_compile.py).

``export(fabric, path, q, qd, **inputs)`` writes an AOTInductor package (``.pt2``) that a control loop loads with
``load_exported(path)`` (or ``torch._inductor.aoti_load_package``) and calls without Python fabric code or
recompiling: ``(q, qd, *inputs) -> (qdd, ok)``, the inputs flattened in ``fabric.inputs`` order by
``torchfabrics.tree.flatten`` (an obstacle set field by field, its None fields left out but a missing mask given as
all True; a tuple of sets set by set).
Obstacle sets are padded: a change in how many slots are active changes no shape and recompiles nothing.
"""

from __future__ import annotations

import dataclasses
import logging
import time
import types
from pathlib import Path

import torch
from torch import Tensor, nn

from . import tree
from .checks import check_inputs, check_state, unchecked
from .components.shapes import Obstacles
from .fabric import Fabric, FabricInfo, broadcast_inputs
from .spec import NEAR_SINGULAR, condition_estimate

__all__ = ["CompiledFabric", "compile", "export", "load_exported"]

_LOG = logging.getLogger(__name__)


def _flatten(fabric: Fabric, inputs: dict) -> list[Tensor]:
    """The inputs as a flat list of tensors, in ``fabric.inputs`` order (``_leaves``)."""
    return _leaves(fabric, inputs)[0]


def _leaves(fabric: Fabric, inputs: dict) -> tuple[list[Tensor], tuple]:
    """``tree.flatten`` of the inputs in ``fabric.inputs`` order, an obstacle set's missing mask as all True (so a
    padded set has one layout whether or not it was given a mask)."""

    def masked(value):
        if isinstance(value, tuple | list):
            return type(value)(masked(v) for v in value)
        if isinstance(value, Obstacles) and value.mask is None:
            return tree.rebuild(value, mask=value.active)
        return value

    return tree.flatten([masked(inputs[name]) for name in fabric.inputs])


class _Flat(nn.Module):
    """``fabric`` on flat tensors (call it inside ``unchecked()``): (q, qd, *flat inputs) -> (qdd, ok (B,) bool and,
    with ``info``, the ``FabricInfo`` fields). ``ok``: the state and inputs finite, qdd finite, every barrier > 0,
    every gain >= 0 and the root metric well conditioned (the eager value checks, as one flag per row)."""

    def __init__(self, fabric: Fabric, like: dict, info: bool):
        super().__init__()
        self.fabric, self.info = fabric, info
        self.spec = _leaves(fabric, like)[1]
        self.gains = [t.gain_input for t in fabric.forcing if t.gain_input is not None]

    def forward(self, q: Tensor, qd: Tensor, *flat: Tensor):
        inputs = dict(zip(self.fabric.inputs, tree.unflatten(self.spec, list(flat)), strict=True))
        qdd, info = self.fabric(q, qd, return_info=True, **inputs)
        limit = NEAR_SINGULAR / torch.finfo(q.dtype).eps
        ok = torch.isfinite(torch.cat([q, qd, qdd], -1)).all(-1) & (info.barriers > 0).all(-1)
        ok = ok & (condition_estimate(info.M) <= limit)
        for t in flat:
            if t.is_floating_point():
                ok = ok & torch.isfinite(t).reshape(t.shape[0], -1).all(-1)
        for name in self.gains:
            ok = ok & (inputs[name] >= 0)
        if not self.info:
            return qdd, ok
        return qdd, ok, *(getattr(info, f.name) for f in dataclasses.fields(info))


def _run(flat: _Flat, *args: Tensor):
    return flat(*args)


class CompiledFabric:
    """``fabric`` compiled: call it as the fabric (see the module docstring). Compile a finished fabric: a later
    change to a component's Python constant is not seen (learnable parameters are tensors and are)."""

    def __init__(self, fabric: Fabric, **options):
        if not isinstance(fabric, Fabric):
            raise TypeError(f"fabric must be a torchfabrics.Fabric; got {type(fabric).__name__}")
        # inductor's C++ wrapper: about 130 us less per call than its Python one (bench/bench_compile.py)
        self.fabric = fabric
        self.options = {"fullgraph": True, **options, "options": {"cpp_wrapper": True, **options.get("options", {})}}
        self._graphs: dict = {}  # key -> [flat module, compiled function, compiled once?]
        self._names = frozenset(fabric.inputs)
        self.compiles = 0  # graphs compiled (one per kind of call)
        self.compile_seconds: list[float] = []  # each graph's first compiled call (compilation included)
        self.fallbacks = 0  # compiled calls whose edge check failed and that ran eagerly

    def __call__(self, q: Tensor, qd: Tensor, return_info: bool = False, **inputs):
        """qdd (B, n) (and a ``FabricInfo`` with ``return_info``), as ``fabric(q, qd, **inputs)``."""
        with unchecked():  # shapes, dtypes and names here; the values in the graph's ok flag
            q, qd = check_state(q, qd)
            check_inputs(inputs, self._names, "CompiledFabric")
            leaves, spec = _leaves(self.fabric, broadcast_inputs(inputs, q.shape[0]))
            args = [t.contiguous() for t in (q, qd, *leaves)]
        # everything a graph depends on besides the batch size: each key has its own graph and torch.compile cache
        # (one entry), so its guards need not run (skip_guard_eval_unsafe below)
        key = (
            bool(return_info),
            torch.is_grad_enabled(),
            q.shape[0] == 1,
            q.device,
            spec,
            *((t.dtype, t.shape[1:], t.requires_grad) for t in args),
        )
        graph = self._graphs.get(key)
        if graph is None:  # the first call of a kind runs eagerly (all checks; it fills lazy caches), then compiles
            result = self.fabric(q, qd, return_info=return_info, **inputs)
            run = types.FunctionType(_run.__code__.replace(), _run.__globals__, _run.__name__)  # its own cache
            flat = _Flat(self.fabric, broadcast_inputs(inputs, q.shape[0]), bool(return_info))
            self._graphs[key] = [flat, torch.compile(run, **self.options), False]
            self.compiles += 1
            return result
        if q.shape[0] > 1:
            for t in args:
                torch._dynamo.mark_dynamic(t, 0)
        start = None if graph[2] else time.perf_counter()
        with unchecked(), torch.compiler.set_stance(skip_guard_eval_unsafe=graph[2]):
            out = graph[1](graph[0], *args)
        if start is not None:  # this call compiled the graph
            graph[2] = True
            self.compile_seconds.append(time.perf_counter() - start)
            batch = "batch 1" if q.shape[0] == 1 else "every batch >= 2"
            _LOG.info(
                "compiled %s for %s, %s in %.1f s", type(self.fabric).__name__, batch, q.dtype, self.compile_seconds[-1]
            )
        if not bool(out[1].all()):  # an edge check failed: the eager call raises (or returns) what eager does
            self.fallbacks += 1
            return self.fabric(q, qd, return_info=return_info, **inputs)
        if not return_info:
            return out[0]
        return out[0], FabricInfo(*out[2:])


def compile(fabric: Fabric, **options) -> CompiledFabric:  # noqa: A001  (torchfabrics.compile, as torch.compile)
    """``fabric`` as a ``CompiledFabric``; ``options`` go to ``torch.compile`` (e.g. ``mode="max-autotune"``)."""
    return CompiledFabric(fabric, **options)


def export(fabric: Fabric, path, q: Tensor, qd: Tensor, dynamic_batch: bool = True, **inputs) -> Path:
    """Write ``fabric`` as an AOTInductor package at ``path`` (``.pt2``) for states like q, qd (B, n) and the inputs
    (their shapes beyond the batch are fixed; ``dynamic_batch``: any B >= 2, else exactly this B). Returns the path."""
    q, qd = check_state(q, qd)
    check_inputs(inputs, set(fabric.inputs), "export")
    inputs = broadcast_inputs(inputs, q.shape[0])
    fabric(q, qd, **inputs)  # checks the example and fills the lazy caches
    flat = _flatten(fabric, inputs)
    args = (q, qd, *flat)
    shapes = None
    if dynamic_batch:
        batch = torch.export.Dim("batch", min=2)
        shapes = ({0: batch}, {0: batch}, tuple({0: batch} for _ in flat))  # q, qd and the *flat varargs
    with torch.no_grad(), unchecked():
        program = torch.export.export(_Flat(fabric, inputs, False), args, dynamic_shapes=shapes, strict=True)
        out = torch._inductor.aoti_compile_and_package(program, package_path=str(path))
    return Path(out)


def load_exported(path):
    """The callable of an ``export``ed package: ``(q, qd, *flat inputs) -> (qdd, ok)``."""
    return torch._inductor.aoti_load_package(str(path))
