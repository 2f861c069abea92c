"""Independent pieces of work on a few threads, their results in the order of the work.

The heavy parts of the workbench's analyses (compiled evaluations, BLAS products, the C kernels)
release the interpreter, so pieces that share nothing but their inputs run side by side.

glibc's malloc gives each thread an arena of its own, and the blocks freed in one are not reused
by the others: a study's peak RSS per second of data beyond the recorded signals was 2.9 MB on
two pool threads, 1.6 MB in the calling thread alone (``workbench bench scale``). So on one thread
the work runs in the calling thread itself, and before a pool starts the process is held to one
arena (``mallopt(M_ARENA_MAX, 1)``; measured: 2.0 MB/s on two threads, in the same time). The
large arrays are a few per analysis, so the threads hardly ever wait on the arena's lock.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

M_ARENA_MAX = -8
"""glibc's ``mallopt`` parameter number of the arena count (``malloc.h``)."""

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
    one_malloc_arena()
    with ThreadPoolExecutor(threads) as pool:
        yield from pool.map(work, jobs)


@functools.cache
def one_malloc_arena() -> bool:
    """Hold glibc's malloc to one arena for the rest of the process (module docstring).

    Returns
    -------
    bool
        Whether it was set (False off Linux, or with another C library).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
        libc.gnu_get_libc_version  # noqa: B018  (glibc only: musl has no such arenas)
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_ARENA_MAX, 1))
