"""Report: a bounded pull into a boundary, and starts at a boundary: what the safe step's energy exemption and a rest
potential change.

1. The corner case: psi = g |q - (5, 5)|^2 (gains 0.1, 1, 10, 100: one row each), ``BaseInertia`` + ``JointLimits``
   on [-1, 1]^2, damping 0.5, from (0.5, -0.5) at rest, 200 safe steps of dt 0.05: the final margin per gain, the
   smallest, stalled row-steps, the most substeps in one step, the worst / median step time and the largest rise of
   He + psi in one step (relative to 1 + |He + psi|).
2. Starts at rest 1e-4 and 1e-6 from a limit (the pull 0.1 |q|^2 lets them leave): the margin after 10 steps and
   the stalled row-steps.

Each row: ``Safety(exemption=1)`` (the default) or ``inf`` (a turned barrier's energy all left out, the rule before
it), without and with a rest potential psi = 0.002 / x^2 on the limits (``RestBarrier``, the PointMass env's
``rest_barrier``), side by side.

    python -m bench.bench_corner [--methods semi_implicit euler rk4]
"""

from __future__ import annotations

import argparse
import math
import time

import torch

import torchfabrics as tf
from torchfabrics.components import BaseInertia, JointLimits, RestBarrier
from torchfabrics.integrate import INTEGRATORS, Safety, evaluate

D = torch.float64
GAINS = (0.1, 1.0, 10.0, 100.0)
EXEMPTIONS = (1.0, math.inf)  # the default; unbounded (the rule before it)
RESTS = (0.0, 0.002)


def box(goal, rest: float) -> tf.Fabric:
    """BaseInertia + JointLimits on [-1, 1]^2 + the pull gain |q - goal|^2 (input ``gain`` (B,)), damping 0.5."""
    pull = tf.Forcing(tf.Identity(), tf.FunctionPotential(lambda x: ((x - goal) ** 2).sum(-1)), gain_input="gain")
    limits = JointLimits([-1.0, -1.0], [1.0, 1.0])
    forcing = [pull] + ([RestBarrier(limits, rest)] if rest > 0 else [])
    return tf.Fabric([BaseInertia(), limits], forcing, tf.Damping(0.5, 0.0)).double()


def run(fabric, q, gain, steps: int, method: str, safety: Safety) -> dict:
    """Safe steps of dt 0.05 from rest: margins, stalled row-steps, substeps, step times and energy rises."""
    qd, stalled, most, times, rise = torch.zeros_like(q), 0, 0, [], 0.0
    first = evaluate(fabric, q, qd, {"gain": gain})
    smallest = (1 - q.abs()).amin(-1)
    for _ in range(steps):
        start, clock = first, time.perf_counter()
        q, qd, first, report = tf.integrate.safe_step(fabric, q, qd, 0.05, method, safety, first, gain=gain)
        times.append(time.perf_counter() - clock)
        smallest = torch.minimum(smallest, (1 - q.abs()).amin(-1))
        stalled, most = stalled + int(report.stalled.sum()), max(most, int(report.substeps.max()))
        rise = max(rise, float(((first.energy - start.energy) / (1 + start.energy.abs())).max()))
    times = torch.tensor(times)
    return {"final": (1 - q.abs()).amin(-1), "smallest": float(smallest.min()), "stalled": stalled, "most": most,
            "ratio": float(times.max() / times.median()), "total": float(times.sum()), "rise": rise}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=sorted(INTEGRATORS), choices=sorted(INTEGRATORS))
    parser.add_argument("--exemptions", nargs="+", type=float, default=EXEMPTIONS)
    parser.add_argument("--rests", nargs="+", type=float, default=RESTS)
    args = parser.parse_args()
    torch.set_num_threads(1)
    gains = torch.tensor(GAINS, dtype=D)
    print("| integrator | safe step | rest a1 | final margin, gain " + " / ".join(f"{g:g}" for g in GAINS)
          + " | smallest | stalled row-steps (of 800) | most substeps | worst / median step | total s"
          " | largest rise of He + psi |")
    print("|---|---|---:|---|---:|---:|---:|---:|---:|---:|")
    for method in args.methods:
        for exemption in args.exemptions:
            name = f"exemption {exemption:g}"
            for rest in args.rests:
                fabric, q = box(torch.tensor([5.0, 5.0], dtype=D), rest), torch.tensor([[0.5, -0.5]] * 4, dtype=D)
                r = run(fabric, q, gains, 200, method, Safety(exemption=exemption))
                final = " / ".join(f"{m:.2g}" for m in r["final"].tolist())
                print(f"| {method} | {name} | {rest:g} | {final} | {r['smallest']:.2g} | {r['stalled']} | {r['most']} "
                      f"| {r['ratio']:.1f} | {r['total']:.1f} | {r['rise']:.2g} |", flush=True)
    print("\n| integrator | safe step | rest a1 | start margin | margin after 10 steps | stalled row-steps (of 20) |")
    print("|---|---|---:|---:|---:|---:|")
    for method in args.methods:
        for exemption in args.exemptions:
            name = f"exemption {exemption:g}"
            for rest in args.rests:
                fabric = box(torch.zeros(2, dtype=D), rest)
                for margin in (1e-4, 1e-6):
                    q = torch.tensor([[1 - margin, 0.0], [0.0, -1 + margin]], dtype=D)
                    r = run(fabric, q, torch.full((2,), 0.1, dtype=D), 10, method, Safety(exemption=exemption))
                    print(f"| {method} | {name} | {rest:g} | {margin:g} | {float(r['final'].min()):.3g} "
                          f"| {r['stalled']} |", flush=True)


if __name__ == "__main__":
    main()
