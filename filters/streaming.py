"""Sample-by-sample application of a filter with kept state (for closed loops and streams)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from filters.application import InitialState, check_initial
from filters.discrete import DiscreteFilter, check_passes, state_space, steady_state
from filters.errors import DimensionError, NumericalError


class FilterStepper:
    """Sample-by-sample application of G(z)^passes with kept state.

    Feeding x[0], x[1], … one at a time to :meth:`step` gives the same outputs as
    :func:`~filters.application.apply_filter` on the whole array with the same ``passes`` and
    ``initial`` (to rounding: both run the transposed direct form II recursion of
    :func:`~filters.discrete.state_space`).

    Parameters
    ----------
    filt : DiscreteFilter
        The filter.
    passes : int, optional
        1 for velocity, 2 for acceleration estimates.
    initial : {"hold", "zero"}, optional
        How the state is started at the first sample, as in
        :func:`~filters.application.apply_filter`.
    """

    def __init__(
        self, filt: DiscreteFilter, *, passes: int = 1, initial: InitialState = "hold"
    ) -> None:
        check_initial(initial)
        self.filter = filt
        self.passes = check_passes(passes)
        self.initial: InitialState = initial
        self._model = state_space(filt)
        self._states: list[np.ndarray] | None = None
        self._shape: tuple[int, ...] | None = None

    def reset(self) -> None:
        """Forget the state; the next sample starts the filter again."""
        self._states = None
        self._shape = None

    @property
    def states(self) -> tuple[np.ndarray, ...]:
        """Copies of the state of each pass, shape (m,) + sample shape (empty before a step)."""
        return tuple(s.copy() for s in self._states or ())

    def step(self, x: float | npt.ArrayLike) -> np.ndarray:
        """Filter one sample and return the output of the last pass.

        Parameters
        ----------
        x : float or array_like, shape (n,)
            The sample at the current instant (one value per axis).

        Returns
        -------
        ndarray
            The output, with the shape of ``x`` (0-d for a scalar sample).

        Raises
        ------
        DimensionError
            If the sample's shape differs from the first sample's.
        NumericalError
            If the sample holds NaN or Inf.
        """
        u = np.asarray(x, dtype=float)
        if self._shape is not None and u.shape != self._shape:
            raise DimensionError(
                f"sample has shape {u.shape}: the stepper started with {self._shape}"
            )
        if not np.all(np.isfinite(u)):
            raise NumericalError(f"sample = {u!r}: samples must be finite")
        if self._states is None:
            self._shape = u.shape
            self._states = self._start_states(u)
        matrix, gain, output, direct = self._model
        for index, state in enumerate(self._states):
            y = direct * u + (np.tensordot(output, state, axes=1) if state.size else 0.0)
            self._states[index] = np.tensordot(matrix, state, axes=1) + np.multiply.outer(gain, u)
            u = y
        return np.asarray(u)

    def _start_states(self, u: np.ndarray) -> list[np.ndarray]:
        matrix, _, output, direct = self._model
        states = []
        for _ in range(self.passes):
            if self.initial == "zero":
                state = np.zeros((matrix.shape[0], *u.shape))
            else:
                state = steady_state(self.filter, u)
            states.append(state)
            # The next pass starts from the steady output of this one.
            u = direct * u + (np.tensordot(output, state, axes=1) if state.size else 0.0)
        return states
