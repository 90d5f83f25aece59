"""Benchmark: the thread trap. One eager fabric call with torch's default thread count vs one thread, side by side.

A fabric's batched small-matrix products and factorizations (MKL bmm, LU) synchronize threads per call, which
costs more than the work at small batches; ``Fabric`` warns once when called with several threads below
``fabric.SMALL_BATCH`` states. Rows: the matched Panda problem (bench_compile) and the point-mass fabric, wall time
(threads use other cores).

    python -m bench.bench_threads [--seconds 0.5] [--threads N]
"""

from __future__ import annotations

import argparse
import os
import warnings

import torch

from bench.bench_compile import matched_problem
from bench.timing import medians
from torchfabrics.components import Spheres
from torchfabrics.presets import point_mass_fabric


def point_mass_problem(B: int):
    g = torch.Generator().manual_seed(0)
    q = 3.0 * torch.rand(B, 2, generator=g) - 1.5 + torch.tensor([2.0, 2.0])
    centers = torch.tensor([[-1.0, 0.0], [0.0, -1.5], [-2.0, -2.0]]).expand(B, 3, 2)
    inputs = {
        "goal": torch.tensor([[-2.5, -3.75]]).expand(B, 2),
        "obstacles": Spheres(centers, torch.full((B, 3), 0.3)),
    }
    return point_mass_fabric(), q, torch.randn(B, 2, generator=g), inputs


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description="fabric calls with several torch threads vs one")
    parser.add_argument("--seconds", type=float, default=0.5)
    parser.add_argument("--threads", type=int, default=os.cpu_count(), help="the many-threads case (default: cores)")
    args = parser.parse_args(argv)
    rows = []
    print(f"| fabric | B | {args.threads} threads | 1 thread | ratio |\n|---|---|---|---|---|")
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, problem in (("matched Panda", matched_problem), ("point mass", point_mass_problem)):
            for B in (1, 64, 1024):
                fabric, q, qd, inputs = problem(B)
                times = []
                for threads in (args.threads, 1):
                    torch.set_num_threads(threads)
                    times.append(medians(lambda: fabric(q, qd, **inputs), args.seconds)[0])  # noqa: B023
                rows.append({"fabric": name, "B": B, "many_s": times[0], "one_s": times[1]})
                print(
                    f"| {name} | {B} | {times[0] * 1e3:.2f} ms | {times[1] * 1e3:.2f} ms | {times[0] / times[1]:.1f}x |"
                )
    torch.set_num_threads(1)
    return rows


if __name__ == "__main__":
    main()
