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


def interleaved_seconds(works: dict[str, Callable[[], object]], repeats: int) -> dict[str, list]:
    """Time several works in rounds, each round running every work once in turn.

    On a machine whose speed drifts (other work beside, frequency changes) a slow spell then
    falls on every work of its round, so the ratios of one round compare like with like.

    Parameters
    ----------
    works : dict
        Name → the work to time, without arguments (each run once to warm up first).
    repeats : int
        Rounds (≥ 1).

    Returns
    -------
    dict
        Name → the list of its ``repeats`` durations (s), round by round.
    """
    for work in works.values():
        work()
    durations: dict[str, list] = {name: [] for name in works}
    for _ in range(repeats):
        for name, work in works.items():
            start = time.perf_counter()
            work()
            durations[name].append(time.perf_counter() - start)
    return durations
