"""Independent pieces of work on a few threads, their results in the order of the work.

The heavy parts of the workbench's analyses (compiled evaluations, BLAS products, the C kernels)
release the interpreter, so pieces that share nothing but their inputs run side by side.

glibc's malloc gives each thread an arena of its own, and the blocks freed in one are not reused
by the others: a study's peak RSS per second of data beyond the recorded signals was 2.9 MB on
two pool threads, 1.6 MB in the calling thread alone (``workbench bench scale``). So on one thread
the work runs in the calling thread itself, and before a pool starts the process is held to one
arena (``mallopt(M_ARENA_MAX, 1)``; measured: 2.0 MB/s on two threads, in the same time). The
large arrays are a few per analysis, so the threads hardly ever wait on the arena's lock.

glibc maps each block above its mmap threshold (at most 32 MB, however it adapts) from the system
and unmaps it when freed: a study's arrays of tens of megabytes were each new pages, faulted in
and zeroed by the kernel, and every unmapping stopped the other core to flush its address cache.
The same process then also keeps blocks up to :data:`MMAP_THRESHOLD` in its heap, and keeps
up to :data:`TRIM_THRESHOLD` of free heap for the next analysis rather than returning it.
Measured on the 2-core machine of the README, medians of ten studies alternating with the
build before: the default study 6 % less time and 9 % less processor time (with a 256 MB
threshold 9 % and 10 %, its co-simulations alone 4 %); ``workbench bench scale``'s peak RSS
579, 543 and 735 MB at 10, 60 and 300 s against 569, 568 and 733 MB (with a 256 MB threshold
the 60 s study's rose to 703 MB: holes in the heap). A setting the environment makes
(``MALLOC_ARENA_MAX``, ``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_``, or
``GLIBC_TUNABLES``'s ``glibc.malloc.*``) is left as it is.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

M_ARENA_MAX = -8
"""glibc's ``mallopt`` parameter number of the arena count (``malloc.h``)."""

M_MMAP_THRESHOLD, M_TRIM_THRESHOLD = -3, -1
"""glibc's ``mallopt`` parameter numbers of the mmap and the trim thresholds (``malloc.h``)."""

MMAP_THRESHOLD = 64 * 2**20
"""Blocks up to this size come from the heap (module docstring): a record's largest arrays in
an analysis, the observer terms of a chunk of samples (Y_p's and Y_u's non-zeros, 9.5 and 11.2
MiB on 10 s of a 6-axis arm)."""

TRIM_THRESHOLD = 2 * MMAP_THRESHOLD
"""Free heap kept before any is returned to the system (twice the mmap threshold, as glibc's
own adaptive rule keeps it)."""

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
    tune_malloc()
    with ThreadPoolExecutor(threads) as pool:
        yield from pool.map(work, jobs)


@functools.cache
def tune_malloc() -> bool:
    """Hold glibc's malloc to one arena and its large blocks in the heap, from now on.

    For the rest of the process (module docstring).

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
    settings = (
        (M_ARENA_MAX, 1, "arena_max"),
        (M_MMAP_THRESHOLD, MMAP_THRESHOLD, "mmap_threshold"),
        (M_TRIM_THRESHOLD, TRIM_THRESHOLD, "trim_threshold"),
    )
    accepted = [  # each one tried; one the environment sets is left as it says
        _set_in_environment(name) or bool(mallopt(parameter, value))
        for parameter, value, name in settings
    ]
    return all(accepted)


def _set_in_environment(name: str) -> bool:
    """Whether glibc's malloc setting ``name`` is set by the environment (``MALLOC_ARENA_MAX``,
    ``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_`` or ``GLIBC_TUNABLES``)."""
    variable = "MALLOC_ARENA_MAX" if name == "arena_max" else f"MALLOC_{name.upper()}_"
    return variable in os.environ or f"glibc.malloc.{name}=" in os.environ.get("GLIBC_TUNABLES", "")
