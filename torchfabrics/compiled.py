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
whose edge check failed and that ran eagerly). A graph compiles on the second call of its kind (the first runs
eagerly); ``warmup(q, qd, **inputs)`` compiles it at once, before a control loop's first tick. Each graph has its
own torch.compile cache entry, so its guards are skipped after the first compiled call. Inductor's caches (on by
default, in the system temp folder) make a second process compile faster (bench/bench_compile.py).

``export(fabric, path, q, qd, **inputs)`` writes an AOTInductor package (``.pt2``) that a control loop loads with
``load_exported(path)`` and calls without Python fabric code or recompiling: ``(q, qd, *inputs) -> (qdd, ok)``, the
inputs flattened in ``fabric.inputs`` order by ``torchfabrics.tree.flatten`` (an obstacle set field by field, its
None fields left out but a missing mask given as all True; a tuple of sets set by set). The package records its
signature (each tensor's name, dtype and trailing shape; the batch: any, or the exported one), and
``load_exported``'s ``ExportedFabric`` checks every call against it (TypeError / ValueError naming the tensor), and
serves B = 0 and B = 1 from a dynamic-batch package. ``torch._inductor.aoti_load_package`` runs it unchecked.
Obstacle sets are padded: a change in how many slots are active changes no shape and recompiles nothing.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import sys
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

__all__ = ["CompiledFabric", "ExportedFabric", "compile", "export", "load_exported"]

_LOG = logging.getLogger(__name__)


def _masked(value):
    """An input with each obstacle set's missing mask given as all True."""
    if isinstance(value, tuple | list):
        return type(value)(_masked(v) for v in value)
    if isinstance(value, Obstacles) and value.mask is None:
        return tree.rebuild(value, mask=value.active)
    return value


def _leaves(fabric: Fabric, inputs: dict) -> tuple[list[Tensor], tuple]:
    """``tree.flatten`` of the inputs in ``fabric.inputs`` order, an obstacle set's missing mask as all True (so a
    padded set has one layout whether or not it was given a mask)."""
    return tree.flatten([_masked(inputs[name]) for name in fabric.inputs])


class _Flat(nn.Module):
    """``fabric`` on flat tensors (call it inside ``unchecked()``): (q, qd, *flat inputs) -> (qdd, ok (B,) bool and,
    with ``info``, the ``FabricInfo`` fields). ``ok``: the state and inputs finite, qdd finite, every barrier > 0,
    every gain and weight >= 0 and the root metric well conditioned (the eager value checks, as one flag per row)."""

    def __init__(self, fabric: Fabric, like: dict, info: bool):
        super().__init__()
        self.fabric, self.info = fabric, info
        self.spec = _leaves(fabric, like)[1]
        self.gains = fabric.scales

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
        if isinstance(q, Tensor) and q.ndim == 2 and q.shape[0] == 0:  # no graph for an empty batch: eager's
            return self.fabric(q, qd, return_info=return_info, **inputs)
        inputs = self.fabric.with_defaults(inputs)
        with unchecked():  # shapes, dtypes and names here; the values in the graph's ok flag
            q, qd = check_state(q, qd)
            check_inputs(inputs, self._names, "CompiledFabric")
            leaves, spec = _leaves(self.fabric, broadcast_inputs(inputs, q.shape[0]))
            args = [t.contiguous() for t in (q, qd, *leaves)]
        graph = self._graphs.get(key := _key(return_info, spec, args))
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

    def warmup(self, q: Tensor, qd: Tensor, return_info: bool = False, **inputs) -> float:
        """Compile now the graph that calls like this one use (same batch kind: 1 or >= 2, dtypes, devices, shapes
        beyond the batch, grad mode, ``return_info``), so that no later call pays for it: a control loop calls it
        once before its first tick. Returns the compile time in seconds (0.0: already compiled, or B = 0, which
        runs eagerly). Raises what the eager call raises on an invalid example."""
        before, inputs = len(self.compile_seconds), self.fabric.with_defaults(inputs)
        with unchecked():
            args = [t.contiguous() for t in check_state(q, qd)]
            check_inputs(inputs, self._names, "CompiledFabric.warmup")
            leaves, spec = _leaves(self.fabric, broadcast_inputs(inputs, args[0].shape[0]))
        graph = self._graphs.get(_key(return_info, spec, [*args, *leaves]))
        if args[0].shape[0] == 0 or (graph is not None and graph[2]):
            return 0.0
        for _ in range(1 if graph is not None else 2):  # the first call of a kind runs eagerly, the next compiles
            self(q, qd, return_info=return_info, **inputs)
        return self.compile_seconds[-1] if len(self.compile_seconds) > before else 0.0


def _key(return_info: bool, spec, args: list[Tensor]) -> tuple:
    """Everything a graph depends on besides the batch size: each key has its own graph and torch.compile cache (one
    entry), so its guards need not run (``skip_guard_eval_unsafe``)."""
    q = args[0]
    kinds = tuple((t.dtype, t.shape[1:], t.requires_grad) for t in args)
    return (bool(return_info), torch.is_grad_enabled(), q.shape[0] == 1, q.device, spec, *kinds)


def compile(fabric: Fabric, **options) -> CompiledFabric:  # noqa: A001  (torchfabrics.compile, as torch.compile)
    """``fabric`` as a ``CompiledFabric``; ``options`` go to ``torch.compile`` (e.g. ``mode="max-autotune"``)."""
    return CompiledFabric(fabric, **options)


def export(
    fabric: Fabric, path, q: Tensor, qd: Tensor, dynamic_batch: bool = True, progress: bool = True, **inputs
) -> Path:
    """Write ``fabric`` as an AOTInductor package at ``path`` (``.pt2``) for states like q, qd (B, n) and the inputs
    (their shapes beyond the batch are fixed; ``dynamic_batch``: any B >= 2, else exactly this B). Returns the path.
    ``progress``: one line per stage on stderr (tracing, then the C++ compilation, which takes minutes for an arm's
    fabric), each with its time (also logged at INFO level)."""
    report = _Stages(progress, f"export {type(fabric).__name__} to {path}")
    q, qd = check_state(q, qd)
    inputs = fabric.with_defaults(inputs)
    check_inputs(inputs, set(fabric.inputs), "export")
    inputs = broadcast_inputs(inputs, q.shape[0])
    fabric(q, qd, **inputs)  # checks the example and fills the lazy caches
    masked = [_masked(inputs[name]) for name in fabric.inputs]
    flat = tree.flatten(masked)[0]  # as _leaves
    args = (q, qd, *flat)
    shapes = None
    if dynamic_batch:
        batch = torch.export.Dim("batch", min=2)
        shapes = ({0: batch}, {0: batch}, tuple({0: batch} for _ in flat))  # q, qd and the *flat varargs
    names = ["q", "qd", *(_input_name(fabric.inputs, p) for p in tree.paths(masked))]
    signature = {
        "batch": None if dynamic_batch else q.shape[0],
        "tensors": [[name, str(t.dtype), list(t.shape[1:])] for name, t in zip(names, args, strict=True)],
    }
    configs = {"aot_inductor.metadata": {SIGNATURE: json.dumps(signature)}}
    with torch.no_grad(), unchecked():
        report("1/2 tracing the fabric (torch.export)")
        program = torch.export.export(_Flat(fabric, inputs, False), args, dynamic_shapes=shapes, strict=True)
        report("2/2 compiling the package (AOTInductor, C++)")
        out = torch._inductor.aoti_compile_and_package(program, package_path=str(path), inductor_configs=configs)
    report("done")
    return Path(out)


class _Stages:
    """``stages(message)`` reports a stage of a long task with the seconds since its start."""

    def __init__(self, show: bool, task: str):
        self.show, self.task, self.start = show, task, time.perf_counter()

    def __call__(self, message: str) -> None:
        line = f"{self.task}: {message} (at {time.perf_counter() - self.start:.1f} s)"
        _LOG.info(line)
        if self.show:
            print(line, file=sys.stderr, flush=True)


SIGNATURE = "torchfabrics.signature"  # the package metadata key of an export's signature (JSON)


def _input_name(names, path: str) -> str:
    """``[i].field`` of the flattened input list as ``name.field`` (``fabric.inputs[i]``)."""
    index, _, rest = path[1:].partition("]")
    return names[int(index)] + rest


class ExportedFabric:
    """An ``export``ed package, every call checked against its recorded signature: ``(q, qd, *flat inputs) ->
    (qdd (B, n), ok (B,) bool)``. ``names``: the tensors it takes, in order."""

    def __init__(self, path):
        self.path = Path(path)
        self.package = torch._inductor.aoti_load_package(str(path))
        meta = self.package.get_metadata().get(SIGNATURE)
        if meta is None:
            raise ValueError(f"{path} has no torchfabrics signature (export it with torchfabrics.compiled.export)")
        signature = json.loads(meta)
        self.batch: int | None = signature["batch"]
        self.names = [name for name, _, _ in signature["tensors"]]
        self._dtypes = [getattr(torch, dtype.removeprefix("torch.")) for _, dtype, _ in signature["tensors"]]
        self._shapes = [tuple(shape) for _, _, shape in signature["tensors"]]

    def __call__(self, *args: Tensor) -> tuple[Tensor, Tensor]:
        if len(args) != len(self.names):
            raise TypeError(f"the package takes {len(self.names)} tensors ({', '.join(self.names)}); got {len(args)}")
        q = args[0]
        B = q.shape[0] if isinstance(q, Tensor) and q.ndim >= 1 else "B"
        for name, dtype, shape, t in zip(self.names, self._dtypes, self._shapes, args, strict=True):
            want = f"({B}, {', '.join(map(str, shape))})" if shape else f"({B},)"
            if not isinstance(t, Tensor):
                raise TypeError(f"{name} must be a torch.Tensor of shape {want}; got {type(t).__name__}")
            if t.dtype != dtype:
                raise TypeError(f"{name} must have dtype {dtype} (the exported one); got {t.dtype}")
            if tuple(t.shape) != (B, *shape):
                raise ValueError(f"{name} must have shape {want}; got {tuple(t.shape)}")
        if self.batch is not None and B != self.batch:
            raise ValueError(f"q must have batch {self.batch} (exported with dynamic_batch=False); got {B}")
        if B == 0:
            return q.new_zeros(q.shape), torch.zeros(0, dtype=torch.bool, device=q.device)
        if B == 1 and self.batch is None:  # the dynamic graph takes B >= 2: the row twice
            qdd, ok = self.package(*(torch.cat([t, t]) for t in args))
            return qdd[:1], ok[:1]
        return self.package(*(t.contiguous() for t in args))


def load_exported(path) -> ExportedFabric:
    """An ``export``ed package, checked: ``(q, qd, *flat inputs) -> (qdd, ok)`` (``ExportedFabric``)."""
    return ExportedFabric(path)
