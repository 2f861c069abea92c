"""A study's co-simulations on a thread of their own, run ahead of the analyses that need them.

A study's co-simulations depend on its configuration alone: the collision scenario's and the
swept values' records are known before the first analysis starts. The closed loop's heavy part
(the plant's steps in the native loop) releases the interpreter, so one thread co-simulating
the records still to come beside the analysis pool keeps both cores busy where the study used to
co-simulate with one core idle (the collision scenario, then each swept value, before their
analyses). Each record is the same as when co-simulated in turn: the plant is instantiated per
co-simulation and the records are co-simulated one after another, in the order asked for. On
one analysis thread (records longer than
:data:`workbench.study.analysis_pool.LONG_RECORD_SAMPLES` among others), or with a detector FMU
stepped in the collision run's loop (a second plant instance: not beside the thread's), each
record is co-simulated when asked for: a co-simulation's working memory beyond its record,
about 0.4 MB per second of data at 1 kHz (the plant's inputs and outputs and the reference:
128 MB beside the 98 MB record of 300 s, measured with tracemalloc), would otherwise add to the
analyses' peak.

A co-simulation's time is the processor time of the thread that ran it
(:func:`time.thread_time`): alone in the process that is its wall time (measured: within 1 %
over the default study's eleven co-simulations), and beside the analyses it does not count the
time the cores gave to them.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Hashable, Iterable
from concurrent.futures import Future, ThreadPoolExecutor

from workbench.detection.parallel import tune_malloc
from workbench.simulation.recording import ClosedLoopResult

Cosimulate = Callable[[Hashable], ClosedLoopResult]


class Cosimulations:
    """Records co-simulated by ``cosimulate(key)``, ahead on a thread or when asked for.

    Parameters
    ----------
    cosimulate : callable
        ``cosimulate(key) -> ClosedLoopResult``, the record of one co-simulation.
    ahead : bool
        Whether :meth:`ahead` co-simulates on a thread of its own (False: every record when
        asked for, in the calling thread).
    """

    def __init__(self, cosimulate: Cosimulate, *, ahead: bool):
        self._cosimulate = cosimulate
        self._pool = None
        if ahead:
            tune_malloc()  # the thread's blocks in the arena the analyses reuse
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="cosimulation")
        self._pending: dict[Hashable, Future] = {}
        self._lock = threading.Lock()  # records may be asked for from several threads
        self.seconds = 0.0
        """Processor time of the co-simulations returned so far (s)."""

    @property
    def running_ahead(self) -> bool:
        """Whether :meth:`ahead` co-simulates on a thread of its own."""
        return self._pool is not None

    def _timed(self, key: Hashable) -> tuple[ClosedLoopResult, float]:
        start = time.thread_time()
        record = self._cosimulate(key)
        return record, time.thread_time() - start

    def ahead(self, keys: Iterable[Hashable]) -> None:
        """Start co-simulating ``keys``, in this order, on the co-simulation thread.

        Parameters
        ----------
        keys : iterable of hashable
            The co-simulations :meth:`record` will ask for; a key already pending is skipped.
        """
        if self._pool is None:
            return
        for key in keys:
            if key not in self._pending:
                self._pending[key] = self._pool.submit(self._timed, key)

    def record(self, key: Hashable) -> ClosedLoopResult:
        """The record of ``key``: the one co-simulated ahead, else co-simulated now.

        Parameters
        ----------
        key : hashable
            What to co-simulate.

        Returns
        -------
        ClosedLoopResult

        Raises
        ------
        Exception
            The co-simulation's own error (an :class:`fmus.FMUFault` holds the steps done).
        """
        with self._lock:
            pending = self._pending.pop(key, None)
        record, seconds = pending.result() if pending is not None else self._timed(key)
        with self._lock:
            self.seconds += seconds
        return record

    def close(self) -> None:
        """Drop the co-simulations not started; wait for the one running; make no more.

        ``cosimulate`` is let go too: a study's own method, it holds the study, which holds
        this object, and a reference cycle would keep the study's model, records and the
        evaluations they keep until the next collection of cycles instead of freeing them
        as the study returns.
        """
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        self._pending.clear()
        self._cosimulate = _closed


def _closed(key: Hashable) -> ClosedLoopResult:
    raise RuntimeError(f"co-simulation {key!r} asked for after its study's co-simulations closed")
