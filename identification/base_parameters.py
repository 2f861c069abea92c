"""Base parameters by QR decomposition of a regressor sampled at random states (Gautier's method).

Gautier (1990), "Numerical calculation of the base inertial parameters of robots": the columns of
an observation matrix W stacked from the standard regressor at random states span the same space
as those of the base regressor. Columns that depend on earlier ones are dropped and their
parameters regrouped into the kept ones: χ_b = X_kept + β X_dropped with W_dropped = W_kept β.

The numerical rank comes from a column-pivoted QR of W with a relative tolerance on |R_ii| (the
LAPACK default eps·max(m, n)·|R_11| finds spurious columns); the kept columns are then chosen in the
standard order, each kept when it is not in the span of the columns kept before it, which yields the
usual regrouped names (``ZZ1R``, ``XX2R`` …, Khalil & Dombre [15]).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg

RANK_TOLERANCE = 1e-8
"""Relative tolerance on |R_ii| / |R_11| of the pivoted QR below which a column is dependent."""

COEFFICIENT_ROUNDING = 1e-10
"""Regrouping coefficients smaller than this are exact zeros lost to rounding."""


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a model: which standard parameters are kept, and how others regroup.

    Parameters
    ----------
    standard_names : tuple of str
        Names of the standard parameters (columns of the standard regressor).
    kept : numpy.ndarray
        (n_b,) indices of the standard columns kept as base columns, increasing.
    names : tuple of str
        Base parameter names: the kept standard name, suffixed ``R`` when other parameters were
        regrouped into it (``ZZ1R``).
    regrouping : numpy.ndarray
        (n_b, n_s) matrix K with χ_b = K X for any standard parameter vector X (identity on the
        kept columns, β on the dropped ones).
    rank_gap : float
        |R_nb,nb| / |R_nb+1,nb+1| of the pivoted QR (inf when no column is dropped): how clearly the
        numerical rank stands out.
    """

    standard_names: tuple[str, ...]
    kept: np.ndarray
    names: tuple[str, ...]
    regrouping: np.ndarray
    rank_gap: float

    @property
    def count(self) -> int:
        """Number of base parameters n_b."""
        return len(self.kept)

    def from_standard(self, standard: np.ndarray) -> np.ndarray:
        """Base parameter values χ_b = K X of a standard parameter vector X.

        Parameters
        ----------
        standard : numpy.ndarray
            (n_s,) standard parameters X.

        Returns
        -------
        numpy.ndarray
            (n_b,) base parameters χ_b.
        """
        return self.regrouping @ np.asarray(standard, dtype=float)

    def standard_equivalent(self, base: np.ndarray) -> np.ndarray:
        """A standard vector with the same dynamics as base values χ_b: χ_b on kept, 0 elsewhere.

        Parameters
        ----------
        base : numpy.ndarray
            (n_b,) base parameters χ_b.

        Returns
        -------
        numpy.ndarray
            (n_s,) standard parameters.
        """
        standard = np.zeros(len(self.standard_names))
        standard[self.kept] = base
        return standard

    def to_frame(self) -> pd.DataFrame:
        """The regrouping as a table.

        Returns
        -------
        pandas.DataFrame
            One row per base parameter: its ``name`` and its ``combination`` of standard
            parameters (e.g. ``+1·ZZ1 +1·YY2``).
        """
        combinations = []
        for row in self.regrouping:
            terms = [
                f"{coefficient:+.6g}·{name}"
                for coefficient, name in zip(row, self.standard_names, strict=True)
                if coefficient != 0.0
            ]
            combinations.append(" ".join(terms))
        return pd.DataFrame({"name": self.names, "combination": combinations})


def rank_of(matrix: np.ndarray, *, tolerance: float = RANK_TOLERANCE) -> tuple[int, float]:
    """Numerical rank of ``matrix`` by pivoted QR, with the gap |R_rr| / |R_r+1,r+1|.

    Parameters
    ----------
    matrix : numpy.ndarray
        (m, p) matrix.
    tolerance : float, optional
        Relative tolerance on |R_ii| / |R_11| (see :data:`RANK_TOLERANCE`).

    Returns
    -------
    rank : int
        Number of |R_ii| above ``tolerance`` · |R_11|.
    gap : float
        |R_rr| / |R_r+1,r+1| (inf at full rank or for a zero matrix).
    """
    diagonal = np.abs(np.diag(scipy.linalg.qr(matrix, mode="r", pivoting=True)[0]))
    if diagonal.size == 0 or diagonal[0] == 0.0:
        return 0, np.inf
    rank = int(np.sum(diagonal > tolerance * diagonal[0]))
    gap = np.inf if rank == diagonal.size else diagonal[rank - 1] / max(diagonal[rank], 1e-300)
    return rank, float(gap)


def base_parameters_from_observations(
    observations: np.ndarray,
    standard_names: Sequence[str],
    *,
    tolerance: float = RANK_TOLERANCE,
) -> BaseParameters:
    """Find the base parameters from an observation matrix of the standard regressor.

    Parameters
    ----------
    observations : numpy.ndarray
        (m, n_s) standard regressor stacked over random states (m ≫ n_s).
    standard_names : sequence of str
        (n_s,) names of the standard parameters.
    tolerance : float
        Relative rank tolerance (see :data:`RANK_TOLERANCE`).

    Returns
    -------
    BaseParameters
    """
    scale = np.linalg.norm(observations, axis=0)
    # Columns at rounding level (e.g. cos(π/2) ≈ 6e-17 in a placement) carry no parameter.
    negligible = scale <= tolerance * np.max(scale)
    scale[negligible] = 1.0
    normalized = observations / scale
    normalized[:, negligible] = 0.0
    rank, gap = rank_of(normalized, tolerance=tolerance)
    # The greedy trials below test column subsets of the (m, n_s) matrix A = QR; A[:, S] and
    # R[:, S] have the same pivoted-QR diagonal (Q has orthonormal columns), so the trials run
    # on the (n_s, n_s) factor R instead of the m ≫ n_s rows.
    triangular = scipy.linalg.qr(normalized, mode="r")[0][: normalized.shape[1]]
    kept: list[int] = []
    for column in range(normalized.shape[1]):
        if negligible[column]:
            continue
        trial = triangular[:, [*kept, column]]
        if rank_of(trial, tolerance=tolerance)[0] == len(kept) + 1:
            kept.append(column)
        if len(kept) == rank:
            break
    kept_array = np.array(kept, dtype=int)
    beta = np.linalg.lstsq(observations[:, kept_array], observations, rcond=None)[0]
    beta[np.abs(beta) < COEFFICIENT_ROUNDING] = 0.0
    beta[:, kept_array] = np.eye(len(kept))
    names = []
    for row, column in zip(beta, kept_array, strict=True):
        regrouped = np.count_nonzero(row) > 1
        names.append(standard_names[column] + ("R" if regrouped else ""))
    return BaseParameters(
        standard_names=tuple(standard_names),
        kept=kept_array,
        names=tuple(names),
        regrouping=beta,
        rank_gap=gap,
    )
