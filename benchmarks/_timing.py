"""Timing helpers shared by the benchmark scripts (they run as ``python benchmarks/<name>.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_of(fn: Callable[[], object], repeat: int = 3,
            clock: Callable[[], float] = time.perf_counter) -> float:
    """Best time in s of ``repeat`` calls of ``fn`` (the least disturbed by other load), wall
    time by default."""
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def best_cpu(fn: Callable[[], object], repeat: int = 3) -> float:
    """Best CPU time in s (process time: other jobs on the machine do not count) of ``repeat``
    calls of ``fn``."""
    return best_of(fn, repeat, time.process_time)
