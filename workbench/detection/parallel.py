"""Independent pieces of work on a few threads, their results in the order of the work.

The heavy parts of the workbench's analyses (compiled evaluations, BLAS products, the C kernels)
release the interpreter, so pieces that share nothing but their inputs run side by side. On one
thread the work runs in the calling thread itself: a pool thread would allocate from its own
malloc arena, whose freed blocks the main thread does not reuse (measured: a study's peak RSS per
second of data beyond the recorded signals 2.1 MB with one pool thread, 1.6 MB without).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

Job = TypeVar("Job")
Result = TypeVar("Result")


def ordered_map(
    work: Callable[[Job], Result], jobs: Iterable[Job], threads: int
) -> Iterator[Result]:
    """``work`` of every job, on up to ``threads`` threads, yielded in the jobs' order.

    Parameters
    ----------
    work : callable
        ``work(job) -> result``; safe to call from several threads at once.
    jobs : iterable
        The jobs.
    threads : int
        Threads to use; at most 1 runs every job in the calling thread.

    Yields
    ------
    object
        ``work(job)``, job by job.
    """
    if threads <= 1:
        yield from map(work, jobs)
        return
    with ThreadPoolExecutor(threads) as pool:
        yield from pool.map(work, jobs)
