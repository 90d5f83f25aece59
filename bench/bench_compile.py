"""Benchmark: the matched Panda problem eager, compiled (``torchfabrics.compile``) and exported (AOTInductor).

The matched problem (issue 11, the same as the compared symbolic planner's): 7 joints with limits, a TCP attractor,
5 obstacle spheres of radius 0.1 against 6 body spheres of radius 0.1 (one on each of link1, link3, link4, link5,
link7 and the hand), hand-vs-link1/link3 self-collision, posture, damping and speed control
(``presets.panda_fabric`` on these spheres). One torch thread; medians of thread CPU time.

Rows: eager float64 / float32, ``torch.compile(fabric)`` with torch's defaults (the naive way: the value checks
break the graph), ``tf.compile`` float32 and the exported package, at B = 1 (per call) and B = 4096 (per state);
compile times cold (an empty inductor cache, in a subprocess) and warm (the same cache, a second subprocess); the
exported package's load and call latency from a fresh process; each issue-11 target met or by how much it is not.

    python -m bench.bench_compile [--seconds 1.0] [--skip-cold]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

import torchfabrics as tf
from bench.timing import medians
from torchfabrics.compiled import export
from torchfabrics.components import Spheres
from torchfabrics.presets import panda_fabric
from torchfabrics.robots import CollisionSpheres, Robot, load_panda

LINKS = ("panda_link1", "panda_link3", "panda_link4", "panda_link5", "panda_link7", "panda_hand")
OBSTACLES = ((0.6, 0.35, 0.3), (0.6, -0.35, 0.3), (0.1, 0.55, 0.6), (0.1, -0.55, 0.6), (0.8, 0.0, 0.95))


def matched_robot() -> Robot:
    """The Panda with 6 spheres of radius 0.1 at the origins of ``LINKS``; the hand against link1 and link3."""
    panda = load_panda()
    spheres = CollisionSpheres(
        LINKS,
        torch.zeros(6, 3, dtype=torch.float64),
        torch.full((6,), 0.1, dtype=torch.float64),
        torch.tensor([[5, 0], [5, 1]]),
    )
    return Robot(panda.chain, panda.end_link, panda.ready, spheres, name="panda-matched")


def matched_problem(B: int, dtype=torch.float32, seed: int = 0):
    """(fabric, q, qd, inputs) for B states near the ready pose."""
    robot = matched_robot()
    g = torch.Generator().manual_seed(seed)
    q = (robot.ready + 0.2 * (2 * torch.rand(B, 7, generator=g, dtype=torch.float64) - 1)).to(dtype)
    qd = (0.4 * torch.randn(B, 7, generator=g, dtype=torch.float64)).to(dtype)
    centers = torch.tensor(OBSTACLES, dtype=dtype).expand(B, 5, 3)
    inputs = {
        "goal": torch.tensor([[0.45, 0.2, 0.4]], dtype=dtype).expand(B, 3).contiguous(),
        "obstacles": Spheres(centers.contiguous(), torch.full((B, 5), 0.1, dtype=dtype)),
    }
    return panda_fabric(robot).to(dtype), q, qd, inputs


def _cold_compile(cache: str) -> float:
    """Seconds to compile the float32 B = 1 graph in a fresh process with the inductor cache at ``cache``."""
    code = (
        "import time, torch; torch.set_num_threads(1)\n"
        "import torchfabrics as tf\nfrom bench.bench_compile import matched_problem\n"
        "fabric, q, qd, inputs = matched_problem(1)\nc = tf.compile(fabric); c(q, qd, **inputs)\n"
        "t = time.perf_counter(); c(q, qd, **inputs); print(time.perf_counter() - t)\n"
    )
    env = {"TORCHINDUCTOR_CACHE_DIR": cache, "PATH": "/usr/bin:/bin", "PYTHONPATH": str(Path(__file__).parent.parent)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(done.stdout.strip().splitlines()[-1])


def _exported_latency(path: Path, seconds: float) -> dict:
    """Load time and median call latency (CPU) of an exported package at B = 1, in a fresh process."""
    code = (
        "import json, sys, time, torch; torch.set_num_threads(1)\nt = time.perf_counter()\n"
        "run = torch._inductor.aoti_load_package(sys.argv[1]); load = time.perf_counter() - t\n"
        "from bench.bench_compile import matched_problem\nfrom bench.timing import medians\n"
        "from torchfabrics.compiled import _flatten\nfabric, q, qd, inputs = matched_problem(1)\n"
        "args = (q, qd, *_flatten(fabric, inputs))\n"
        "print(json.dumps({'load_s': load, 'call_s': medians(lambda: run(*args), float(sys.argv[2]))[1]}))\n"
    )
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(Path(__file__).parent.parent)}
    done = subprocess.run(
        [sys.executable, "-c", code, str(path), str(seconds)], capture_output=True, text=True, env=env, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(seconds: float = 1.0, cold: bool = True) -> dict:
    rows = {}
    with torch.no_grad():
        for B in (1, 4096):
            for name, dtype in (("eager float64", torch.float64), ("eager float32", torch.float32)):
                fabric, q, qd, inputs = matched_problem(B, dtype)
                rows[(name, B)] = medians(lambda: fabric(q, qd, **inputs), seconds)[1]  # noqa: B023
            fabric, q, qd, inputs = matched_problem(B)
            naive = torch.compile(fabric)
            naive(q, qd, **inputs)
            rows[("torch.compile float32", B)] = medians(lambda: naive(q, qd, **inputs), seconds)[1]  # noqa: B023
            compiled = tf.compile(fabric)
            compiled(q, qd, **inputs)
            start = time.perf_counter()
            compiled(q, qd, **inputs)
            rows[("compile s", B)] = time.perf_counter() - start
            rows[("compiled float32", B)] = medians(lambda: compiled(q, qd, **inputs), seconds)[1]  # noqa: B023
        with tempfile.TemporaryDirectory() as folder:
            fabric, q, qd, inputs = matched_problem(1)
            start = time.perf_counter()
            path = export(fabric, Path(folder) / "panda.pt2", q, qd, dynamic_batch=False, **inputs)
            rows[("export s", 1)] = time.perf_counter() - start
            rows.update({(k, 1): v for k, v in _exported_latency(path, seconds).items()})
            if cold:
                rows[("cold compile s", 1)] = _cold_compile(str(Path(folder) / "cache"))
                rows[("warm compile s", 1)] = _cold_compile(str(Path(folder) / "cache"))
    return rows


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description="compiled and exported fabrics on the matched Panda problem")
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--skip-cold", action="store_true", help="skip the cold/warm compile subprocesses")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = run(args.seconds, not args.skip_cold)
    us = lambda s: f"{s * 1e6:,.0f} µs"  # noqa: E731
    print("| matched Panda problem | B = 1, per call | B = 4096, per state |\n|---|---|---|")
    labels = {"torch.compile float32": "`torch.compile(fabric)` float32 (naive)", "compiled float32": "`tf.compile`"}
    for name in ("eager float64", "eager float32", "torch.compile float32", "compiled float32"):
        print(f"| {labels.get(name, name)} | {us(rows[(name, 1)])} | {rows[(name, 4096)] / 4096 * 1e6:.2f} µs |")
    print(f"| exported (AOTInductor, fresh process) | {us(rows[('call_s', 1)])} | |")
    print(
        f"\ncompile (first compiled call, this process): {rows[('compile s', 1)]:.1f} s at B = 1, "
        f"{rows[('compile s', 4096)]:.1f} s for the dynamic batch; export {rows[('export s', 1)]:.1f} s; "
        f"exported package load {rows[('load_s', 1)] * 1e3:.0f} ms"
    )
    if ("cold compile s", 1) in rows:
        print(
            f"compile in a fresh process, B = 1: cold cache {rows[('cold compile s', 1)]:.1f} s, "
            f"warm cache {rows[('warm compile s', 1)]:.1f} s"
        )
    targets = [  # issue 11: (what, measured, target, unit)
        ("tf.compile, B = 1", rows[("compiled float32", 1)] * 1e6, 150, "µs"),
        ("tf.compile, B = 4096, per state", rows[("compiled float32", 4096)] / 4096 * 1e6, 2, "µs"),
        ("exported, B = 1", rows[("call_s", 1)] * 1e6, 150, "µs"),
        ("eager float32, B = 1", rows[("eager float32", 1)] * 1e6, 1000, "µs"),
    ]
    if ("cold compile s", 1) in rows:
        targets += [
            ("compile, cold", rows[("cold compile s", 1)], 60, "s"),
            ("compile, warm", rows[("warm compile s", 1)], 5, "s"),
        ]
    print(
        "\ntargets: "
        + "; ".join(
            f"{what} {value:,.1f} {unit} (≤ {target} {unit}: {'met' if value <= target else f'{value / target:.1f}x'})"
            for what, value, target, unit in targets
        )
    )
    return rows


if __name__ == "__main__":
    main()
