"""Run every paper-figure example (and the Panda demo, the envs' trap figures) in turn; each writes its PNGs to
``--out``.

    python examples/run_all.py --out outputs/            # all of them
    python examples/run_all.py --only fig3 fig6_7        # a subset, by name prefix

Each example runs in its own Python process (its own argument parsing and plotting state); a failing
example is reported and the rest still run. The exit status is the number of failures.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent
EXAMPLES = (
    "fig1_path_consistency",
    "fig2_energization_commutes",
    "fig3_point_mass_layers",
    "fig4_5_planar_reaching",
    "fig6_7_floor_shaping",
    "panda_reach",
    "env_traps",
)


def selected(only: list[str] | None) -> list[str]:
    """The examples present in this folder whose names start with one of ``only`` (all when None)."""
    present = [name for name in EXAMPLES if (HERE / f"{name}.py").exists()]
    if not only:
        return present
    unknown = [p for p in only if not any(name.startswith(p) for name in present)]
    if unknown:
        raise SystemExit(f"--only {unknown}: no such example; valid: {present}")
    return [name for name in present if any(name.startswith(p) for p in only)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs"), help="folder for the PNGs (default: outputs/)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only the examples starting with these names")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # small batched linear algebra stalls with 2 threads on a loaded 2-core box
    failures = []
    for name in selected(args.only):
        print(f"== {name}", flush=True)
        start = time.perf_counter()
        done = subprocess.run([sys.executable, str(HERE / f"{name}.py"), "--out", str(args.out)], check=False)
        print(f"== {name}: {'ok' if done.returncode == 0 else 'FAILED'} in {time.perf_counter() - start:.0f} s")
        if done.returncode != 0:
            failures.append(name)
    if failures:
        print(f"failed: {failures}")
    return len(failures)


if __name__ == "__main__":
    sys.exit(main())
