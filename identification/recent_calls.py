"""The last evaluations of a model's functions, returned again for the same inputs.

An analysis evaluates the same function at the same states more than once: the observer's terms
for every gain, the true motion's regressor for every estimate χ* and filter, M* and C* for the
differentiation error (21) and its worst case. :class:`RecentCalls` keeps the last few
evaluations of each function with a copy of their inputs, and returns the same read-only outputs
when the inputs are equal value for value. It is bounded in calls and in bytes per function; a
caller whose evaluation will not be asked for again (a long record's chunk, an online block)
neither looks for it nor keeps it.
"""

from __future__ import annotations

import itertools
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping

import numpy as np

Fingerprint = tuple[tuple[tuple[int, ...], bytes], ...]
"""Each input's shape and the bytes of its last values (:func:`_fingerprint`)."""

Call = tuple[Fingerprint, list[np.ndarray], list[np.ndarray]]
"""A kept evaluation: its inputs' fingerprint, a copy of them, and its read-only outputs."""


class RecentCalls:
    """The last evaluations of some functions, by name, each with a copy of its inputs.

    Safe to use from several threads at once: two threads asking for the same new inputs at the
    same time both evaluate them (the lock is never held during an evaluation), and the second
    to finish returns and keeps the first's outputs, so that one copy is kept.

    Parameters
    ----------
    calls : mapping of str to int
        Evaluations kept per function.
    limit_bytes : mapping of str to int
        At most this many bytes (inputs and outputs) kept per function: the oldest evaluations
        go first; one larger than this is returned and not kept, and pushes none out.
    """

    def __init__(self, calls: Mapping[str, int], limit_bytes: Mapping[str, int]):
        self.calls = dict(calls)
        self.limit_bytes = dict(limit_bytes)
        self._kept: dict[str, OrderedDict[int, Call]] = {name: OrderedDict() for name in calls}
        self._order = itertools.count()
        self._lock = threading.Lock()

    def evaluated(
        self,
        name: str,
        inputs: list[np.ndarray],
        evaluate: Callable[[list[np.ndarray]], list[np.ndarray]],
        *,
        keep: bool = True,
    ) -> list[np.ndarray]:
        """``evaluate(inputs)``, or the outputs kept of a call of ``name`` with equal inputs.

        Parameters
        ----------
        name : str
            The function (a key of ``calls``).
        inputs : list of numpy.ndarray
            Its inputs; compared with the copies kept (shape and every value), so that a caller
            changing its arrays afterwards changes nothing kept.
        evaluate : callable
            ``evaluate(inputs) -> outputs``, the evaluation itself.
        keep : bool
            Look for and keep the call; False: evaluate it, and leave what is kept as it is (a
            call that will not be asked for again while it would be kept).

        Returns
        -------
        list of numpy.ndarray
            The outputs, read-only (the same arrays for every caller with equal inputs).
        """
        inputs = [np.ascontiguousarray(array, dtype=float) for array in inputs]
        kept = self._kept[name]
        fingerprint = _fingerprint(inputs) if keep else ()
        if keep:
            with self._lock:
                if (found := _found(kept, inputs, fingerprint)) is not None:
                    return found
        outputs = evaluate(inputs)
        for output in outputs:
            output.flags.writeable = False
        size = sum(array.nbytes for arrays in (inputs, outputs) for array in arrays)
        if not keep or size > self.limit_bytes[name]:
            return outputs
        call = (fingerprint, [array.copy() for array in inputs], outputs)
        with self._lock:
            if (earlier := _found(kept, inputs, fingerprint)) is not None:  # made meanwhile
                return earlier
            while kept and (  # room made first, so that the limit is never passed
                len(kept) >= self.calls[name] or _bytes(kept) + size > self.limit_bytes[name]
            ):
                kept.popitem(last=False)
            kept[next(self._order)] = call
        return outputs

    def clear(self) -> None:
        """Forget every kept evaluation."""
        with self._lock:
            for kept in self._kept.values():
                kept.clear()

    def kept_bytes(self, name: str) -> int:
        """Bytes kept for one function.

        Parameters
        ----------
        name : str
            The function (a key of ``calls``).

        Returns
        -------
        int
            Bytes of its kept inputs and outputs.
        """
        with self._lock:
            return _bytes(self._kept[name])


def _found(
    kept: OrderedDict[int, Call], inputs: list[np.ndarray], fingerprint: Fingerprint
) -> list[np.ndarray] | None:
    """The outputs of the kept call with these inputs, made the most recent; None if none.

    Only a call with the same fingerprint is compared whole, value for value.
    """
    for key, (kept_fingerprint, copies, outputs) in kept.items():
        if kept_fingerprint == fingerprint and all(
            np.array_equal(a, b) for a, b in zip(copies, inputs, strict=True)
        ):
            kept.move_to_end(key)
            return outputs
    return None


def _fingerprint(inputs: list[np.ndarray]) -> Fingerprint:
    """Each input's shape and the bytes of its last 16 values.

    The calls kept are mostly on other states or another χ*, which differ there: comparing
    fingerprints, one tuple each, leaves the whole comparison to the calls that may be equal
    (equal values with other bytes among the last 16, −0.0 for 0.0, are then a miss, evaluated
    again; elsewhere in the arrays the comparison is by value).
    """
    return tuple((array.shape, array.reshape(-1)[-16:].tobytes()) for array in inputs)


def _bytes(kept: OrderedDict[int, Call]) -> int:
    return sum(array.nbytes for _, *arrays in kept.values() for group in arrays for array in group)
