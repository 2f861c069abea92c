"""Samples in chunks: per-sample work whose intermediate arrays grow with the record.

A regressor (N, n, n_b), a mass or Coriolis matrix (N, n, n) of a whole record would take memory
in proportion to its length; evaluated a chunk at a time, only a chunk's is held, and every
per-sample result is the same as in one pass.
"""

from __future__ import annotations

SAMPLE_CHUNK = 10240
"""Samples whose regressor is evaluated at once where only a per-sample reduction of it is kept
(σ_p, the Monte Carlo excursions): the memory then stays that of a chunk, whatever the length.

A chunk costs the interpreter a few milliseconds per detector on top of its compiled and BLAS
work, so a 10 s record at 1 kHz is one chunk: the default study took 10–17 % less time than
in chunks of 4096 samples (one and two threads), and a chunk's largest arrays, the observer's
momentum terms of a 6-axis arm, take 54 MB."""


def sample_chunks(count: int) -> list[slice]:
    """Consecutive slices of at most :data:`SAMPLE_CHUNK` samples covering ``0 … count − 1``.

    Parameters
    ----------
    count : int
        Number of samples N.

    Returns
    -------
    list of slice
        The chunks, in order.
    """
    starts = range(0, count, SAMPLE_CHUNK)
    return [slice(start, min(count, start + SAMPLE_CHUNK)) for start in starts]


def kept_whole(chunks: list[slice]) -> bool:
    """Whether a record's evaluations may be kept for its next analysis: when it is one chunk.

    ``shared=True`` of :class:`identification.DynamicModel` keeps them. A longer record's
    chunks are asked for again only after all its other chunks, by the next analysis of the
    record, so keeping them would hold memory (:data:`identification.dynamics.SHARED_BYTES` of
    it) and save nothing.

    Parameters
    ----------
    chunks : list of slice
        :func:`sample_chunks` of the record.

    Returns
    -------
    bool
    """
    return len(chunks) == 1
