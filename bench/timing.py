"""Timing for the benchmarks: medians of wall and thread CPU time over repeats."""

from __future__ import annotations

import statistics
import time


def medians(fn, seconds: float) -> tuple[float, float]:
    """Median (wall, thread CPU) seconds of ``fn()`` over repeats filling about ``seconds`` (at least 5)."""
    fn()
    start = time.perf_counter()
    fn()
    reps = max(5, int(seconds / max(time.perf_counter() - start, 1e-6)))
    wall, cpu = [], []
    for _ in range(reps):
        w, c = time.perf_counter(), time.thread_time()
        fn()
        cpu.append(time.thread_time() - c)
        wall.append(time.perf_counter() - w)
    return statistics.median(wall), statistics.median(cpu)
