"""Per-sample arrays of finished runs kept in scratch files rather than in memory.

Once a run's tables are made, a study keeps its per-sample results only to write them and draw
them. Held in memory, they made the study's peak grow with the length of the record: about
0.25 MB per second of data for each kept run at 1 kHz on a 6-axis arm (``workbench bench
scale``). :func:`on_disk` writes an array to an anonymous scratch file (``tempfile``: under
``$TMPDIR``, removed by the system as soon as it is closed) and maps it back, so that its pages
are read from the file when they are used and the system may drop them from memory meanwhile.
Writing through the file, not through the mapping, keeps the pages out of the process until they
are read.
"""

from __future__ import annotations

import functools
import logging
import tempfile

import numpy as np

from workbench.detection.chunks import sample_chunks

logger = logging.getLogger(__name__)


def on_disk(array: np.ndarray, dtype: np.dtype | type = np.float32) -> np.ndarray:
    """``array`` converted to ``dtype`` and kept in an anonymous scratch file.

    Parameters
    ----------
    array : numpy.ndarray
        (N, …) per-sample array.
    dtype : numpy.dtype, optional
        The dtype kept (float32 by default: what a run's signals are written in).

    Returns
    -------
    numpy.ndarray
        The values, memory-mapped from the file copy-on-write (an in-place change stays in
        memory, the file is never written again). Where no scratch file can be written (no
        space, no temporary folder), the converted array in memory, with a warning (once per
        reason).
    """
    dtype = np.dtype(dtype)
    if array.size == 0:
        return array.astype(dtype)  # nothing to map
    try:
        with tempfile.TemporaryFile(prefix="impact-workbench-") as handle:
            for chunk in sample_chunks(len(array)):  # no full-size temporary copy
                handle.write(np.ascontiguousarray(array[chunk], dtype=dtype).data)
            handle.flush()
            return np.memmap(handle, dtype=dtype, mode="c", shape=array.shape)
    except OSError as error:
        _warn_once(f"{error.strerror or error} in {tempfile.gettempdir()}")
        return array.astype(dtype)


@functools.cache
def _warn_once(reason: str) -> None:
    """One warning per reason, not one per array."""
    logger.warning("per-sample results kept in memory: no scratch file (%s)", reason)
