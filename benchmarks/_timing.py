"""The one timing helper of the benchmark scripts (run as ``python benchmarks/NAME.py``, so this
module is importable as ``_timing``)."""

from __future__ import annotations

import statistics
import time


def median_time(fn, repeats: int, warmup: bool = False, cpu: bool = False):
    """``(median seconds, last result)`` of ``repeats`` calls of ``fn()``: wall time, or this
    process's CPU time with ``cpu``; ``warmup`` makes one untimed call first (page cache,
    allocations, lazy imports)."""
    clock = time.process_time if cpu else time.perf_counter
    if warmup:
        fn()
    times, result = [], None
    for _ in range(repeats):
        start = clock()
        result = fn()
        times.append(clock() - start)
    return statistics.median(times), result
