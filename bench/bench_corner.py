"""Report: a bounded pull into a boundary, and starts at a boundary: what the safe step's energy exemption and a rest
potential change.

1. The corner case: psi = g |q - (5, 5)|^2 (gains 0.1, 1, 10, 100: one row each), ``BaseInertia`` + ``JointLimits``
   on [-1, 1]^2, damping 0.5, from (0.5, -0.5) at rest, 200 safe steps of dt 0.05: the final margin per gain, the
   smallest, stalled row-steps, the most substeps in one step, the worst / median step time and the largest rise of
   He + psi in one step (relative to 1 + |He + psi|).
2. Starts at rest 1e-4, 1e-6 and 1e-9 from a limit (the pull 0.1 |q|^2 lets them leave): the margin after 10 steps and
   the stalled row-steps and the steps that did not move at all (0 accepted substeps: frozen).

Each row: ``Safety(exemption=1)`` (the default) or ``inf`` (a turned barrier's energy all left out, the rule before
it), and the limits' rest potential (``JointLimits(rest=...)``): ``default`` (``RestPotential()``: bounded, energy 10,
zero beyond x = 0.1), ``none`` (the paper's barriers alone) or ``inverse-square`` (psi = 0.002 / x^2, the PointMass
env's ``rest_barrier``), side by side.

    python -m bench.bench_corner [--methods semi_implicit euler rk4] [--rests default none inverse-square]
"""

from __future__ import annotations

import argparse
import math
import time

import torch

import torchfabrics as tf
from torchfabrics.components import BarrierPotential, BaseInertia, JointLimits
from torchfabrics.integrate import INTEGRATORS, Safety, evaluate

D = torch.float64
GAINS = (0.1, 1.0, 10.0, 100.0)
EXEMPTIONS = (1.0, math.inf)  # the default; unbounded (the rule before it)
RESTS = {"default": lambda: "default", "none": lambda: None, "inverse-square": lambda: BarrierPotential(0.002, 0.0)}


def box(goal, rest: str) -> tf.Fabric:
    """BaseInertia + JointLimits on [-1, 1]^2 (rest potential ``RESTS[rest]``) + the pull gain |q - goal|^2 (input
    ``gain`` (B,)), damping 0.5."""
    pull = tf.Forcing(tf.Identity(), tf.FunctionPotential(lambda x: ((x - goal) ** 2).sum(-1)), gain_input="gain")
    limits = JointLimits([-1.0, -1.0], [1.0, 1.0], rest=RESTS[rest]())
    return tf.Fabric([BaseInertia(), limits], [pull], tf.Damping(0.5, 0.0)).double()


def run(fabric, q, gain, steps: int, method: str, safety: Safety) -> dict:
    """Safe steps of dt 0.05 from rest: margins, stalled row-steps, substeps, step times and energy rises."""
    qd, most, times, rise = torch.zeros_like(q), 0, [], 0.0
    stalled, frozen = torch.zeros(q.shape[0], dtype=torch.long), torch.zeros(q.shape[0], dtype=torch.long)
    first = evaluate(fabric, q, qd, {"gain": gain})
    smallest = (1 - q.abs()).amin(-1)
    for _ in range(steps):
        start, clock = first, time.perf_counter()
        q, qd, first, report = tf.integrate.safe_step(fabric, q, qd, 0.05, method, safety, first, gain=gain)
        times.append(time.perf_counter() - clock)
        smallest = torch.minimum(smallest, (1 - q.abs()).amin(-1))
        stalled, frozen = stalled + report.stalled.long(), frozen + (report.substeps == 0).long()
        most = max(most, int(report.substeps.max()))
        rise = max(rise, float(((first.energy - start.energy) / (1 + start.energy.abs())).max()))
    times = torch.tensor(times)
    return {"final": (1 - q.abs()).amin(-1), "smallest": float(smallest.min()), "stalled": stalled,
            "frozen": frozen, "most": most, "ratio": float(times.max() / times.median()), "total": float(times.sum()),
            "rise": rise}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=sorted(INTEGRATORS), choices=sorted(INTEGRATORS))
    parser.add_argument("--exemptions", nargs="+", type=float, default=EXEMPTIONS)
    parser.add_argument("--rests", nargs="+", default=list(RESTS), choices=list(RESTS))
    args = parser.parse_args()
    torch.set_num_threads(1)
    gains = torch.tensor(GAINS, dtype=D)
    print("| integrator | safe step | rest | final margin, gain " + " / ".join(f"{g:g}" for g in GAINS)
          + " | smallest | stalled row-steps (of 200 per gain) | most substeps | worst / median step | total s"
          " | largest rise of He + psi |")
    print("|---|---|---|---|---:|---|---:|---:|---:|---:|")
    for method in args.methods:
        for exemption in args.exemptions:
            name = f"exemption {exemption:g}"
            for rest in args.rests:
                fabric, q = box(torch.tensor([5.0, 5.0], dtype=D), rest), torch.tensor([[0.5, -0.5]] * 4, dtype=D)
                r = run(fabric, q, gains, 200, method, Safety(exemption=exemption))
                final = " / ".join(f"{m:.2g}" for m in r["final"].tolist())
                stalled = " / ".join(str(k) for k in r["stalled"].tolist())
                print(f"| {method} | {name} | {rest} | {final} | {r['smallest']:.2g} | {stalled} | {r['most']} "
                      f"| {r['ratio']:.1f} | {r['total']:.1f} | {r['rise']:.2g} |", flush=True)
    print("\n| integrator | safe step | rest | start margin | margin after 10 steps | stalled row-steps (of 20) "
          "| frozen row-steps (of 20) |")
    print("|---|---|---|---:|---:|---:|---:|")
    for method in args.methods:
        for exemption in args.exemptions:
            name = f"exemption {exemption:g}"
            for rest in args.rests:
                fabric = box(torch.zeros(2, dtype=D), rest)
                for margin in (1e-4, 1e-6, 1e-9):
                    q = torch.tensor([[1 - margin, 0.0], [0.0, -1 + margin]], dtype=D)
                    r = run(fabric, q, torch.full((2,), 0.1, dtype=D), 10, method, Safety(exemption=exemption))
                    print(f"| {method} | {name} | {rest} | {margin:g} | {float(r['final'].min()):.3g} "
                          f"| {int(r['stalled'].sum())} | {int(r['frozen'].sum())} |", flush=True)


if __name__ == "__main__":
    main()
