"""Least-squares estimation of the base parameters with covariance (paper (5)–(8)).

The estimators solve an :class:`~identification.observation.ObservationProblem`, y = W χ + ρ, the
base regressor stacked over the samples of a trajectory. Two strategies, one method each:

- :class:`OrdinaryLeastSquares`: χ* = argmin ‖y − W χ‖², Σ = σ² (WᵀW)⁻¹, σ² = ‖ρ‖²/(m − n_b).
- :class:`WeightedLeastSquares`: Gautier & Poignet's per-equation weighting: each equation's rows
  weighted by 1/σ_j, σ_j from an ordinary fit of that equation alone, then the same formulas on the
  weighted system.

Both solve the column-scaled normal equations with CasADi's QR linear solver.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from filters.errors import NumericalError
from identification.base_parameters import rank_of
from identification.estimate import Estimate
from identification.observation import IdentificationError, ObservationProblem


def check_problem(problem: ObservationProblem, *, rows_per_sample: int | None = None) -> None:
    """Refuse problems that cannot identify every base parameter.

    Parameters
    ----------
    problem : ObservationProblem
        The problem.
    rows_per_sample : int, optional
        Equations per sample; by default the largest equation index plus one.

    Raises
    ------
    IdentificationError
        With fewer rows than parameters; with NaN or Inf rows (their count and first positions);
        with a rank below n_b (naming the base parameters the data do not excite).
    """
    matrix, torque = problem.matrix, problem.torque
    n_b = matrix.shape[1]
    per_sample = rows_per_sample or int(problem.equation.max()) + 1
    bad = ~(np.all(np.isfinite(matrix), axis=1) & np.isfinite(torque))
    if bad.any():
        samples = np.unique(np.flatnonzero(bad) // per_sample)
        shown = ", ".join(str(s) for s in samples[:10]) + (" …" if samples.size > 10 else "")
        raise IdentificationError(
            f"{samples.size} samples hold NaN or Inf ({bad.sum()} rows), at samples {shown}"
        )
    if problem.n_rows <= n_b:
        raise IdentificationError(
            f"{problem.n_rows} rows for {n_b} base parameters: too few samples "
            f"(need more than {n_b // per_sample + 1})"
        )
    scale = np.linalg.norm(matrix, axis=0)
    scaled = matrix / np.where(scale > 0, scale, 1.0)
    rank, _ = rank_of(scaled)
    if rank < n_b:
        pivots = _pivot_order(scaled)
        unexcited = [problem.names[i] for i in pivots[rank:]]
        raise IdentificationError(
            f"the observation matrix has rank {rank} < {n_b}: the trajectory does not excite "
            f"{', '.join(unexcited)}"
        )


def _independent_columns(block: np.ndarray) -> np.ndarray:
    """Indices of a full-rank set of the columns of one equation's rows (an equation alone does
    not see every base parameter, and may not separate those it sees)."""
    scale = np.linalg.norm(block, axis=0)
    present = np.flatnonzero(scale > 0.0)
    scaled = block[:, present] / scale[present]
    rank, _ = rank_of(scaled)
    return np.sort(present[_pivot_order(scaled)[:rank]])


def _pivot_order(matrix: np.ndarray) -> np.ndarray:
    import scipy.linalg

    return scipy.linalg.qr(matrix, mode="r", pivoting=True)[1]


def solve_least_squares(matrix: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve min ‖target − matrix χ‖² with CasADi; return χ and (WᵀW)⁻¹.

    The columns are scaled to unit norm before forming the normal equations, which CasADi's QR
    linear solver then solves; the inverse is formed the same way.

    Parameters
    ----------
    matrix : numpy.ndarray
        (m, p) observation matrix W.
    target : numpy.ndarray
        (m,) observed left-hand sides.

    Returns
    -------
    values : numpy.ndarray
        (p,) least-squares solution χ.
    inverse : numpy.ndarray
        (p, p) (WᵀW)⁻¹, symmetrized.

    Raises
    ------
    NumericalError
        When the solution is not finite (a singular W).
    """
    scale = np.linalg.norm(matrix, axis=0)
    scale[scale == 0.0] = 1.0
    n = matrix.shape[1]
    normal = ca.MX.sym("normal", n, n)
    rhs = ca.MX.sym("rhs", n, n + 1)
    solver = ca.Function("least_squares", [normal, rhs], [ca.solve(normal, rhs, "qr")])
    scaled = matrix / scale
    gram = scaled.T @ scaled
    solution = np.asarray(solver(gram, np.column_stack([scaled.T @ target, np.eye(n)])))
    values = solution[:, 0] / scale
    inverse = solution[:, 1:] / np.outer(scale, scale)
    if not np.all(np.isfinite(values)):
        raise NumericalError("least squares gave non-finite parameters (singular W)")
    return values, 0.5 * (inverse + inverse.T)


class Estimator(Protocol):
    """A least-squares strategy: ``estimate(problem) -> Estimate``."""

    def estimate(self, problem: ObservationProblem) -> Estimate:
        """Estimate the base parameters and their covariance.

        Parameters
        ----------
        problem : ObservationProblem
            The stacked problem.

        Returns
        -------
        Estimate
            χ*, its covariance and quality figures.
        """


def _record(problem, values, covariance, residual, method, extra=None) -> Estimate:
    per_equation = [
        np.sqrt(np.mean(residual[problem.equation == j] ** 2))
        for j in range(int(problem.equation.max()) + 1)
    ]
    return Estimate(
        names=problem.names,
        values=values,
        covariance=covariance,
        residual_std=np.array(per_equation),
        condition_number=float(np.linalg.cond(problem.matrix)),
        method=method,
        model=problem.model,
        robot=problem.robot,
        n_rows=problem.n_rows,
        true_values=problem.true_values,
        metadata={**problem.metadata, **(extra or {})},
    )


@dataclass(frozen=True)
class OrdinaryLeastSquares:
    """Ordinary least squares with covariance σ² (WᵀW)⁻¹, σ² = ‖ρ‖²/(m − n_b) (paper §II-B)."""

    def estimate(self, problem: ObservationProblem) -> Estimate:
        """Estimate χ* and its covariance σ² (WᵀW)⁻¹ (see the module docstring).

        Parameters
        ----------
        problem : ObservationProblem
            The stacked problem.

        Returns
        -------
        Estimate
            Method ``"ols"``.

        Raises
        ------
        IdentificationError
            When the problem cannot identify every base parameter (:func:`check_problem`).
        NumericalError
            When the solution is not finite.
        """
        check_problem(problem)
        values, inverse = solve_least_squares(problem.matrix, problem.torque)
        residual = problem.torque - problem.matrix @ values
        variance = residual @ residual / (problem.n_rows - len(values))
        return _record(problem, values, variance * inverse, residual, "ols")


@dataclass(frozen=True)
class WeightedLeastSquares:
    """Per-equation weighted least squares (Gautier & Poignet 2001).

    Each equation j (joint, or link/motor equation of (6)) is first fitted alone by ordinary least
    squares on the parameters it involves, σ_j² = ‖ρ_j‖²/(m_j − p_j); its rows are then weighted by
    1/σ_j, and χ* and Σ = σ_w² (W_wᵀ W_w)⁻¹ follow from the weighted system. An equation whose
    observed side is identically zero (the link equation (2) of (6)) cannot be fitted alone (its own
    fit is χ = 0): its σ_j comes from the residual of an ordinary fit of the whole system instead,
    σ_j² = ‖ρ_j‖² / (m_j (1 − n_b/m)).
    """

    def equation_std(self, problem: ObservationProblem) -> np.ndarray:
        """Return σ_j of every equation (see the class docstring).

        Parameters
        ----------
        problem : ObservationProblem
            The stacked problem.

        Returns
        -------
        numpy.ndarray
            (rows_per_sample,) standard deviations (N·m), floored at 1e-12 times the largest.
        """
        overall = None
        stds = []
        for j in range(int(problem.equation.max()) + 1):
            rows = problem.equation == j
            block, target = problem.matrix[rows], problem.torque[rows]
            if np.any(target != 0.0):
                columns = _independent_columns(block)
                values, _ = solve_least_squares(block[:, columns], target)
                residual = target - block[:, columns] @ values
                dof = max(rows.sum() - columns.size, 1)
            else:
                if overall is None:
                    values, _ = solve_least_squares(problem.matrix, problem.torque)
                    overall = problem.torque - problem.matrix @ values
                residual = overall[rows]
                dof = rows.sum() * (1.0 - problem.matrix.shape[1] / problem.n_rows)
            stds.append(np.sqrt(residual @ residual / dof))
        stds = np.array(stds)
        floor = 1e-12 * max(np.max(stds), 1e-300)
        return np.maximum(stds, floor)

    def estimate(self, problem: ObservationProblem) -> Estimate:
        """Estimate χ* and its covariance on the weighted system.

        Parameters
        ----------
        problem : ObservationProblem
            The stacked problem.

        Returns
        -------
        Estimate
            Method ``"wls"``, with the σ_j in its metadata (``equation_std``).

        Raises
        ------
        IdentificationError
            When the problem cannot identify every base parameter (:func:`check_problem`).
        NumericalError
            When a solution is not finite.
        """
        check_problem(problem)
        stds = self.equation_std(problem)
        weights = 1.0 / stds[problem.equation]
        matrix, target = problem.matrix * weights[:, None], problem.torque * weights
        values, inverse = solve_least_squares(matrix, target)
        weighted_residual = target - matrix @ values
        variance = weighted_residual @ weighted_residual / (problem.n_rows - len(values))
        residual = problem.torque - problem.matrix @ values
        return _record(
            problem, values, variance * inverse, residual, "wls", {"equation_std": stds.tolist()}
        )


def estimate(problem: ObservationProblem, *, method: Estimator | None = None) -> Estimate:
    """Identify the base parameters of ``problem`` (weighted least squares by default).

    Parameters
    ----------
    problem : ObservationProblem
        From :func:`identification.observation.observation_problem`.
    method : Estimator, optional
        :class:`WeightedLeastSquares` (default) or :class:`OrdinaryLeastSquares`.

    Returns
    -------
    Estimate
        χ*, its covariance (%σ (8)) and, for simulated data, the errors δχ (7).

    Raises
    ------
    IdentificationError
        When the problem cannot identify every base parameter (:func:`check_problem`).
    NumericalError
        When the solution is not finite.
    """
    return (method or WeightedLeastSquares()).estimate(problem)


@dataclass(frozen=True)
class CrossValidation:
    """Torque prediction error of an estimate on another trajectory, per equation.

    Parameters
    ----------
    rms : numpy.ndarray
        (rows_per_sample,) RMS prediction error (N·m).
    relative : numpy.ndarray
        RMS error divided by the RMS of the measured torque.
    """

    rms: np.ndarray
    relative: np.ndarray


def cross_validate(estimate_: Estimate, problem: ObservationProblem) -> CrossValidation:
    """Predict the torques of ``problem`` with ``estimate_`` and measure the error per equation.

    Parameters
    ----------
    estimate_ : Estimate
        The estimate to validate.
    problem : ObservationProblem
        Observations of another trajectory.

    Returns
    -------
    CrossValidation
        RMS and relative prediction errors per equation.
    """
    residual = problem.torque - problem.matrix @ estimate_.values
    equations = range(int(problem.equation.max()) + 1)
    rms = np.array([np.sqrt(np.mean(residual[problem.equation == j] ** 2)) for j in equations])
    scale = np.array(
        [np.sqrt(np.mean(problem.torque[problem.equation == j] ** 2)) for j in equations]
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(scale > 0, rms / scale, np.nan)
    return CrossValidation(rms=rms, relative=relative)
