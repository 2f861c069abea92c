"""The observation problem y = W χ + ρ of the base parameters (paper (5)–(6)).

The base regressor is stacked over the samples of a trajectory, rows ordered sample by sample
and, within a sample, equation by equation (the n joint equations of (5), or the n link then n
motor equations of (6)). :class:`ObservationProblem` is that stacked system;
:func:`observation_problem` builds it from a model and its states, and
:mod:`identification.conditioning` from measured data. :mod:`identification.least_squares`
solves it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from filters.errors import WorkbenchError


class IdentificationError(WorkbenchError, ValueError):
    """The data cannot identify the base parameters (too few rows, rank deficiency, bad values)."""


@dataclass(frozen=True)
class ObservationProblem:
    """A stacked linear identification problem y = W χ + ρ.

    Parameters
    ----------
    matrix : numpy.ndarray
        (m, n_b) observation matrix W.
    torque : numpy.ndarray
        (m,) observed left-hand sides y (motor torques; zeros for the link rows of (6)).
    equation : numpy.ndarray
        (m,) index of the equation of each row (0 … rows_per_sample − 1).
    names : tuple of str
        Base parameter names.
    model : str, optional
        ``"rigid"`` or ``"elastic"``.
    robot : str, optional
        Robot name.
    true_values : numpy.ndarray or None, optional
        The true base parameters when the data are simulated.
    metadata : dict, optional
        Provenance carried into the estimate.
    """

    matrix: np.ndarray
    torque: np.ndarray
    equation: np.ndarray
    names: tuple[str, ...]
    model: str = "rigid"
    robot: str = ""
    true_values: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)

    @property
    def n_rows(self) -> int:
        """Number of rows m."""
        return self.matrix.shape[0]


def observation_problem(model, states, torque, *, metadata=None) -> ObservationProblem:
    """Stack the base regressor of ``model`` over samples into an :class:`ObservationProblem`.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model whose base regressor (5) or (6) is used.
    states : sequence of numpy.ndarray
        ``(q, qd, qdd)`` (rigid) or ``(q, qd, qdd, theta, thetad, thetadd)`` (elastic), each
        (N, n).
    torque : numpy.ndarray
        (N, n) motor torques τ_m.
    metadata : dict, optional
        Provenance kept with the estimate.

    Returns
    -------
    ObservationProblem
        W and y stacked sample by sample, with the true base parameters of ``model``.
    """
    regressor = model.regressor(*states)
    count, rows, _ = regressor.shape
    torque = np.asarray(torque, dtype=float)
    if model.elastic:
        torque = np.hstack([np.zeros_like(torque), torque])
    return ObservationProblem(
        matrix=regressor.reshape(count * rows, -1),
        torque=torque.reshape(-1),
        equation=np.tile(np.arange(rows), count),
        names=model.base_names,
        model="elastic" if model.elastic else "rigid",
        robot=model.robot.name,
        true_values=model.base_values.copy(),
        metadata=dict(metadata or {}),
    )
