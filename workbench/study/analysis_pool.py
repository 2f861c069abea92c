"""The threads a study's independent analyses share.

The analyses of a study (a detector on a record, a Monte Carlo coverage) share nothing but their
inputs, and their heavy parts (compiled evaluations, BLAS products, the C kernels) release the
interpreter: two of them on two cores take little more than one. Each is computed by one thread
from its own inputs, so the numbers do not depend on how many threads there are (the study's
tables on one thread and on three are equal, a test).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

from identification import DynamicModel
from identification.compiled import evaluation_threads
from workbench.detection.parallel import Job, Result, ordered_map


def analysis_threads(model: DynamicModel, jobs: int) -> int:
    """Threads for ``jobs`` independent analyses of ``model``.

    Their heavy parts (compiled evaluations, BLAS, the C kernels) release the interpreter, so two
    analyses on two cores take little more than one. CasADi's own evaluation (a model without
    compiled functions) runs on one thread.

    Parameters
    ----------
    model : identification.DynamicModel
        The model the analyses evaluate.
    jobs : int
        Number of analyses.

    Returns
    -------
    int
        At least 1, at most ``jobs`` and :func:`identification.compiled.evaluation_threads`.
    """
    if model.evaluation != "compiled":
        return 1
    return max(1, min(jobs, evaluation_threads()))


def analysed_in_order(
    model: DynamicModel, work: Callable[[Job], Result], jobs: Sequence[Job]
) -> Iterator[Result]:
    """``work`` of every job on :func:`analysis_threads` threads, in the jobs' order.

    Parameters
    ----------
    model : identification.DynamicModel
        The model the analyses evaluate.
    work : callable
        ``work(job) -> result``, one analysis.
    jobs : sequence
        The analyses' inputs.

    Yields
    ------
    object
        Each job's result (:func:`workbench.detection.parallel.ordered_map`).
    """
    yield from ordered_map(work, jobs, analysis_threads(model, len(jobs)))
