"""The timing helper of the benchmarks (run as scripts, they find it beside them)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_time(
    fn: Callable[[], object],
    repeats: int,
    *,
    number: int = 1,
    warmup: int = 0,
    clock: Callable[[], float] = time.perf_counter,
) -> float:
    """Median seconds per call of ``fn``: ``repeats`` rounds of ``number`` calls each, timed
    with ``clock`` (wall time by default, e.g. ``time.thread_time`` for CPU time), after
    ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = clock()
        for _ in range(number):
            fn()
        times.append((clock() - start) / number)
    return statistics.median(times)
