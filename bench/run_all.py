"""Run every ``bench/bench_*.py`` module's ``main()`` in name order: ``python -m bench.run_all``."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path


def main() -> None:
    for path in sorted(Path(__file__).parent.glob("bench_*.py")):
        print(f"\n## {path.stem}\n", flush=True)
        module = importlib.import_module(f"bench.{path.stem}")
        argv, sys.argv = sys.argv, [str(path)]  # each benchmark parses its own (default) arguments
        try:
            module.main()
        finally:
            sys.argv = argv


if __name__ == "__main__":
    main()
