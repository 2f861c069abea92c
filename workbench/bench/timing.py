"""Timing for the benchmarks: the median of repeated runs after one warm-up."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_seconds(work: Callable[[], object], repeats: int) -> float:
    """Run ``work`` once to warm up, then ``repeats`` times; return the median duration.

    Parameters
    ----------
    work : callable
        The work to time, without arguments.
    repeats : int
        Timed runs (≥ 1).

    Returns
    -------
    float
        Median duration (s).
    """
    work()
    durations = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        durations.append(time.perf_counter() - start)
    return statistics.median(durations)
