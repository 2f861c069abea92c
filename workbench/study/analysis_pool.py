"""The threads a study's independent analyses share.

The analyses of a study (a detector on a record, a Monte Carlo coverage) share nothing but their
inputs, and their heavy parts (compiled evaluations, BLAS products, the C kernels) release the
interpreter: two of them on two cores take little more than one. Each is computed by one thread
from its own inputs, so the numbers do not depend on how many threads there are (the study's
tables on one thread and on three are equal, a test).

Beside one another, each analysis makes its compiled evaluations and its Monte Carlo blocks on
its own thread (:func:`identification.compiled.one_thread`, for the whole process while any of
the pool's jobs runs): the pool's threads are then the only parallelism. Each splitting its
batches over the cores as well oversubscribed them: the default study took 6 % more time and
7 % more processor time that way (medians of ten studies alternating with this, on the 2-core
machine of the README).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable, Iterator, Sequence
from typing import Any

from identification import DynamicModel
from identification.compiled import evaluation_threads, one_thread
from workbench.detection.parallel import Job, Result, ordered_map

LONG_RECORD_SAMPLES = 60_000
"""Longest record, in samples, whose analyses share the pool's threads (a minute at 1 kHz).

On longer records each compiled batch call is long enough to keep the cores busy on its own
(:func:`identification.compiled.evaluation_threads`), and two analyses side by side hold two
sets of whole-record arrays whose frees fragment glibc's heap. ``workbench bench scale``'s
300 s study, three runs of each in one series on the 2-core machine of the README: 15.1–16.1 s
and a peak RSS of 853–869 MB on one analysis thread, 16.2–18.9 s and 837–1167 MB on two. So
the analyses of a longer record run one after another, and its co-simulations are made when
asked for (:mod:`workbench.study.cosimulations`)."""


def analysis_threads(model: DynamicModel, jobs: int, samples: int) -> int:
    """Threads for ``jobs`` independent analyses of ``model`` on records of ``samples``.

    Their heavy parts (compiled evaluations, BLAS, the C kernels) release the interpreter, so two
    analyses on two cores take little more than one. CasADi's own evaluation (a model without
    compiled functions) runs on one thread, as do the analyses of records longer than
    :data:`LONG_RECORD_SAMPLES`.

    Parameters
    ----------
    model : identification.DynamicModel
        The model the analyses evaluate.
    jobs : int
        Number of analyses.
    samples : int
        Samples of the longest record analysed.

    Returns
    -------
    int
        At least 1, at most ``jobs`` and :func:`identification.compiled.evaluation_threads`.
    """
    if model.evaluation != "compiled" or samples > LONG_RECORD_SAMPLES:
        return 1
    return max(1, min(jobs, evaluation_threads()))


def analysed_in_order(
    model: DynamicModel,
    work: Callable[[Job], Result],
    jobs: Sequence[Job],
    *,
    samples: int,
    together: Callable[[Job], Hashable] | None = None,
    start: Callable[[Hashable], Any] | None = None,
) -> Iterator[Result]:
    """``work`` of every job on :func:`analysis_threads` threads, in the jobs' order.

    Jobs with the same ``together`` key run one after another on one thread, in their order:
    those that evaluate the same states (the observers of one record and χ*, whose momentum
    terms the model keeps: :class:`identification.momentum.MomentumModel`) then find what
    the first evaluated, instead of evaluating it again beside it on the other thread. Fewer
    groups than threads would leave a thread idle: then each job runs on its own. On several
    threads the groups of more jobs start first, then as ``start`` orders their keys. Results
    come in the jobs' order: a job's once its whole group, every group started before it and
    every job before it are done. A failed job, or the iterator closed (an error in the
    caller), lets no group start another job.

    Parameters
    ----------
    model : identification.DynamicModel
        The model the analyses evaluate.
    work : callable
        ``work(job) -> result``, one analysis.
    jobs : sequence
        The analyses' inputs.
    samples : int
        Samples of the longest record analysed.
    together : callable, optional
        ``together(job) -> key``; default: every job on its own.
    start : callable, optional
        ``start(key)``, a sort key of the groups of one size (default: the order of their
        first jobs): groups on other records first, side by side, so that a later group on
        one of them finds what an earlier one kept rather than evaluating it beside it.

    Yields
    ------
    object
        Each job's result (:func:`workbench.detection.parallel.ordered_map`).
    """
    threads = analysis_threads(model, len(jobs), samples)
    if threads > 1:
        work = _alone(work)
    groups: dict[Hashable, list[int]] = {}
    for index, job in enumerate(jobs if together is not None else ()):
        groups.setdefault(together(job), []).append(index)
    if len(groups) < threads:
        yield from ordered_map(work, jobs, threads)
        return
    tasks = list(groups.values())  # on one thread: in the order of their first jobs
    if threads > 1:  # the larger groups first, then in ``start``'s order: the last group to
        # start is then a short one, and the threads finish together
        rank = {key: start(key) if start else index for index, key in enumerate(groups)}
        order = sorted(groups, key=lambda key: (-len(groups[key]), rank[key]))
        tasks = [groups[key] for key in order]
    stopped = threading.Event()

    def run(indices: list[int]) -> list[Result]:
        results = []
        for index in indices:
            if stopped.is_set():  # a job failed, or the caller has gone: no more are made
                break
            try:
                results.append(work(jobs[index]))
            except BaseException:
                stopped.set()  # before the pool waits for the groups under way
                raise
        return results

    done: dict[int, Result] = {}
    following = 0
    try:
        for indices, results in zip(tasks, ordered_map(run, tasks, threads), strict=True):
            done.update(zip(indices, results, strict=True))
            while following in done:  # every job before it is done too
                yield done.pop(following)
                following += 1
    finally:
        stopped.set()


def _alone(work: Callable[[Job], Result]) -> Callable[[Job], Result]:
    """``work`` with its own evaluations on one thread (module docstring)."""

    def alone(job: Job) -> Result:
        with one_thread():
            return work(job)

    return alone
