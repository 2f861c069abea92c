"""A report's figures drawn and encoded, in this process and, for a long list, in workers too.

A figure is a :class:`FigureJob`: a module-level drawing function with its arguments, so that
a worker process can draw it from a pickled copy. :func:`drawn_figures` returns the encoded
files in the jobs' order. With ``workers`` > 1 and at least :data:`POOLED_FIGURES` jobs it
starts up to ``workers − 1`` spawned worker processes (at most :data:`MOST_PROCESSES` drawing
in all): this process draws from the front of the list and the workers from the back, each
worker with its next figure already waiting, so that neither side waits while the other has
work left. matplotlib's drawing holds the interpreter, so threads would not help. A worker gets
a pickled copy of its figure's arguments: a report sends what its figures draw, decimated (the
error figures' curves, :func:`reports.study_figures.error_traces`), not the run's samples.

The workers ignore SIGINT: a Ctrl-C reaches the whole process group, and this process turns it
into the command's interruption. In the main thread they are started with SIGINT ignored here
for the few milliseconds of their start (an ignored signal stays ignored through ``exec``, and
Python then leaves it so), so that a Ctrl-C while a worker imports its libraries does not
print its traceback; a Ctrl-C in those milliseconds is not seen. On any exception here, an
interruption included, the figures not started are dropped and the workers end once the ones
in hand are drawn: none is left drawing for a folder given up. A worker whose parent process
dies without unwinding (killed) ends too, and a worker that dies fails the drawing with an
:class:`~filters.errors.OutputError` that names the figure.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as futures_wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TYPE_CHECKING

from filters.errors import OutputError
from reports.canvas import encoded_files

if TYPE_CHECKING:
    from matplotlib.figure import Figure

POOLED_FIGURES = 8
"""The fewest figures drawn with workers: starting one costs about 2 s of imports, about two
figures' drawing."""

MOST_PROCESSES = 4
"""The most processes drawing, this one included: each worker imports the reports' libraries
anew (about 170 MB), for a report of about twenty figures."""

_WAITING_PER_WORKER = 2
"""Jobs handed to each worker at a time: the one it draws and the next."""

_POLL_S = 0.2
"""How long a wait for a worker's figure blocks before it looks again (s)."""


@dataclass(frozen=True)
class FigureJob:
    """One figure of a report: ``draw(*args)`` gives it, saved as ``name``.

    Parameters
    ----------
    name : str
        The file stem.
    draw : callable
        A module-level function returning a :class:`matplotlib.figure.Figure`, or a
        :func:`functools.partial` of one (a worker imports it by name).
    args : tuple
        Its arguments (picklable: a worker gets a copy).
    svg : bool
        Also encode the SVG.
    """

    name: str
    draw: Callable[..., Figure]
    args: tuple
    svg: bool = True


def encoded_job(job: FigureJob, dpi: int) -> tuple[bytes, bytes | None]:
    """Draw ``job``'s figure and return its PNG and its SVG (None when not asked for).

    Parameters
    ----------
    job : FigureJob
        The figure.
    dpi : int
        The PNG's resolution.

    Returns
    -------
    png : bytes
    svg : bytes or None
    """
    return encoded_files(job.draw(*job.args), dpi=dpi, svg=job.svg)


def drawn_figures(
    jobs: Sequence[FigureJob],
    *,
    workers: int = 1,
    dpi: int = 150,
    done: Callable[[int, tuple[bytes, bytes | None]], None] | None = None,
) -> list[tuple[bytes, bytes | None]]:
    """Every job's PNG and SVG, in the jobs' order, drawn here and by ``workers − 1`` workers.

    Parameters
    ----------
    jobs : sequence of FigureJob
        The figures.
    workers : int, optional
        Processes drawing, this one included, at most :data:`MOST_PROCESSES`; 1 (the default)
        draws every figure here, as does a list shorter than :data:`POOLED_FIGURES`.
    dpi : int, optional
        The PNGs' resolution.
    done : callable, optional
        ``done(index, (png, svg))`` as each job's files are ready, in the order they are (in
        this process's thread: a report writes each figure as it comes).

    Returns
    -------
    list of (bytes, bytes or None)
        Per job, its PNG and its SVG.

    Raises
    ------
    OutputError
        When a worker process died (killed, out of memory) before its figure was drawn.
    """
    report = done if done is not None else (lambda index, files: None)
    processes = min(workers, MOST_PROCESSES)
    if processes <= 1 or len(jobs) < POOLED_FIGURES:
        results = []
        for index, job in enumerate(jobs):
            results.append(encoded_job(job, dpi))
            report(index, results[-1])
        return results
    return _drawn_beside_workers(list(jobs), processes - 1, dpi, report)


def _drawn_beside_workers(
    jobs: list[FigureJob], workers: int, dpi: int, done: Callable
) -> list[tuple[bytes, bytes | None]]:
    """:func:`drawn_figures` with ``workers`` worker processes: this process takes jobs from
    the front, the workers from the back, each worker with its next job waiting."""
    results: list = [None] * len(jobs)
    front, back, in_flight = 0, len(jobs), {}
    context = multiprocessing.get_context("spawn")  # no fork of a process with threads
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_start)
    try:
        while front < back or in_flight:
            while len(in_flight) < _WAITING_PER_WORKER * workers and front < back:
                back -= 1
                with _interrupts_ignored():  # a submit may start a worker
                    in_flight[pool.submit(encoded_job, jobs[back], dpi)] = back
            if front < back:
                results[front] = encoded_job(jobs[front], dpi)
                done(front, results[front])
                front += 1
            for future in _finished(in_flight, wait=front >= back):
                results[index := in_flight[future]] = _result(future, jobs, in_flight)
                del in_flight[future]
                done(index, results[index])
    finally:
        # on an error, the figures not started are dropped and the ones in hand finished and
        # dropped (a worker still starting first imports its libraries, a few seconds): the
        # workers then end, with nothing left to draw
        pool.shutdown(wait=True, cancel_futures=True)
    return results  # every index set: the loop ends when no job is left or in flight


def _result(
    future: Future, jobs: list[FigureJob], in_flight: dict[Future, int]
) -> tuple[bytes, bytes | None]:
    """A worker's files; its error raised here; a worker's death an :class:`OutputError`
    naming the figures the workers had in hand (which one it was drawing is not known)."""
    try:
        return future.result()
    except BrokenProcessPool as error:
        names = ", ".join(repr(jobs[index].name) for index in sorted(in_flight.values()))
        raise OutputError(
            f"a figure worker process died with the figures {names} in hand ({error}); "
            "IMPACT_WORKBENCH_THREADS=1 draws every figure in the command's own process"
        ) from error


def _finished(in_flight: dict[Future, int], *, wait: bool) -> set[Future]:
    """The jobs in flight that are done; with ``wait``, at least one (waiting in short steps,
    so that a signal's exception is raised here at once)."""
    while True:
        timeout = _POLL_S if wait else 0
        finished, _ = futures_wait(in_flight, timeout=timeout, return_when=FIRST_COMPLETED)
        if finished or not wait:
            return finished


@contextlib.contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """SIGINT ignored for the block, in the main thread and where its handler can be put back
    (elsewhere, the workers' start alone ignores it)."""
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)
    if previous is None:  # off the main thread, or a handler set outside Python
        yield
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _worker_start() -> None:
    """A worker's start: SIGINT is the drawing process's to handle, not the worker's; and the
    worker ends when that process does, however it ends (its work queue would not tell it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_end_with, args=(parent,), daemon=True).start()


def _end_with(parent) -> None:
    """Wait for the parent process to end, then end this one at once."""
    parent.join()
    os._exit(1)
