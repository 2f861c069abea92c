"""Envelopes of the uncertainty-induced errors along a trajectory (paper Section III-C).

- Parametric: δτ^p = φ δχ with δχ ~ N(0, Σ_χ*) is Gaussian with standard deviation
  σ_p = sqrt(diag(φ Σ_χ* φᵀ)); the envelope is ±k σ_p (k = 3: 99.7 %). Full covariance.
- Differentiation: with |δq̇_j| ≤ b_d,j = A_d,j + kσ_d,j and |δq̈_j| ≤ b_dd,j = A_dd,j + kσ_dd,j
  (:func:`filters.derivative_bounds`), the worst case of δτ^d = M* δq̈ + (C* + F_v*) δq̇ is,
  per row i, ± Σ_j (|M*_ij| b_dd,j + |C*_ij + F_v*,ij| b_d,j) (paper-notes).
- Coulomb friction, which the paper drops: F_s* sign(q̇*) − F_s sign(q̇) = δF_s sign(q̇) +
  F_s*(sign(q̇*) − sign(q̇)). Its first part is bounded by k σ_Fs, its second by 2|F_s*| in the
  reversal zone and 0 elsewhere. The friction's flip at a reversal (and a stop or breakaway,
  where the plant sticks) also makes q̈ jump by up to 2F_s/M, which no smooth-trajectory
  bound A_dd covers: the filter's acceleration error then reaches about M⁻¹·2F_s and δτ^d about
  2|F_s*|, so the zone's bound is k σ_Fs + 4|F_s*|. The reversal zone: the samples where
  |q̇*| ≤ b_d (the sign may be wrong), widened by the length of G²'s impulse response (the
  filter's memory of the jump).

The threshold of the detector is the sum of the envelopes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd

from filters import (
    DerivativeBounds,
    DiscreteFilter,
    derivative_bounds,
    impulse_response,
    quantization_variance,
)
from identification import DynamicModel
from workbench.detection.chunks import kept_whole, sample_chunks
from workbench.detection.residuals import (
    EstimatedStates,
    coulomb_indices,
    covariance_without_coulomb,
    without_coulomb,
)
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import frame_from_blocks


@dataclass(frozen=True)
class Envelopes:
    """The envelopes of the residual's error terms along a trajectory (all (N, n), N·m).

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) time (s).
    k : float
        Coverage factor.
    sigma_p : numpy.ndarray
        σ_p, the standard deviation of δτ^p.
    parametric : numpy.ndarray
        k σ_p.
    differentiation : numpy.ndarray
        Half-width of the [δτ^d_min, δτ^d_max] envelope.
    coulomb : numpy.ndarray
        Bound on the Coulomb part and on the acceleration jumps of velocity reversals (module
        docstring): k σ_Fs, plus 4|F_s*| in the reversal zone.
    derivative_bounds : filters.DerivativeBounds
        b_d = A_d + kσ_d and b_dd = A_dd + kσ_dd per axis, with their parts.
    position : numpy.ndarray or None
        Bound on the position-quantization term K*(δq − δθ) of the elastic link equation (2)
        (fl1), which (22) leaves out; None for the other formulations.
    """

    timepts: np.ndarray
    k: float
    sigma_p: np.ndarray
    parametric: np.ndarray
    differentiation: np.ndarray
    coulomb: np.ndarray
    derivative_bounds: DerivativeBounds
    position: np.ndarray | None = None

    def threshold(self, *, include_coulomb: bool = True) -> np.ndarray:
        """The adaptive detection threshold: the sum of the envelopes.

        Parameters
        ----------
        include_coulomb : bool
            Add the Coulomb envelope.

        Returns
        -------
        numpy.ndarray
            (N, n) threshold (N·m).
        """
        total = self.parametric + self.differentiation
        if self.position is not None:
            total = total + self.position
        return total + self.coulomb if include_coulomb else total

    def dominant(self) -> np.ndarray:
        """Which of the parametric and differentiation envelopes is the larger, sample by sample.

        Returns
        -------
        numpy.ndarray
            (N, n) strings ``"parametric"`` or ``"differentiation"``.
        """
        return np.where(self.parametric >= self.differentiation, "parametric", "differentiation")

    def to_frame(self) -> pd.DataFrame:
        """The envelopes and the threshold as one table.

        Returns
        -------
        pandas.DataFrame
            Columns ``t``, ``env_p{j}``, ``env_d{j}``, ``env_c{j}``, ``threshold{j}`` and, for
            fl1, ``env_q{j}``.
        """
        blocks = {
            "env_p": self.parametric,
            "env_d": self.differentiation,
            "env_c": self.coulomb,
            "threshold": self.threshold(),
            "env_q": self.position,
        }
        return frame_from_blocks(self.timepts, blocks)


SIGMA_ROWS = 8192
"""Rows (sample × axis) of φ whose σ_p is computed at once: a block's products (3.4 MB for 52
base parameters) stay in the cache, where those of a whole chunk of samples did not (measured:
the diagonal case 30 % faster on 10 000 samples of a 6-axis arm)."""


def parametric_sigma(regressor: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """σ_p = sqrt(diag(φ Σ φᵀ)) sample by sample (Section III-C-a), with the full covariance.

    Parameters
    ----------
    regressor : numpy.ndarray
        (N, n, n_b) φ.
    covariance : numpy.ndarray
        (n_b, n_b) Σ_χ*.

    Returns
    -------
    numpy.ndarray
        (N, n) σ_p (N·m).
    """
    flat = regressor.reshape(-1, regressor.shape[2])
    diagonal = np.diag(covariance)
    is_diagonal = np.array_equal(covariance, np.diag(diagonal))  # U-configurations: O(N n n_b)
    variance = np.empty(len(flat))
    for start in range(0, len(flat), SIGMA_ROWS):  # each block's products stay in the cache
        rows = flat[start : start + SIGMA_ROWS]
        if is_diagonal:
            variance[start : start + SIGMA_ROWS] = (rows * rows) @ diagonal
        else:
            variance[start : start + SIGMA_ROWS] = np.einsum("ij,ij->i", rows @ covariance, rows)
    return np.sqrt(np.maximum(variance, 0.0)).reshape(regressor.shape[:2])


def regressor_sigma(
    model: DynamicModel, states: tuple[np.ndarray, ...], covariance: np.ndarray
) -> np.ndarray:
    """σ_p of (21) along ``states``: the base regressor without its Coulomb part, chunk by chunk.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model.
    states : tuple of numpy.ndarray
        q, q̇, q̈, each (N, n), where φ is evaluated.
    covariance : numpy.ndarray
        (n_b, n_b) Σ_χ*.

    Returns
    -------
    numpy.ndarray
        (N, n) σ_p (N·m), as :func:`parametric_sigma` of the whole regressor.
    """
    covariance = covariance_without_coulomb(covariance, model.base_names)
    chunks = sample_chunks(len(states[0]))
    if kept_whole(chunks):  # the same φ for every χ* of these states: the model's shared one
        return parametric_sigma(model.regressor(*states, shared=True), covariance)
    sigma = np.empty(np.shape(states[0]))
    buffer = np.empty((chunks[0].stop if chunks else 0, model.n, model.n_b))
    for chunk in chunks:
        regressor = model.regressor(
            *(np.asarray(state)[chunk] for state in states),
            out=buffer[: chunk.stop - chunk.start],
        )
        sigma[chunk] = parametric_sigma(regressor, covariance)
    return sigma


def differentiation_halfwidth(
    model: DynamicModel,
    states: EstimatedStates,
    params: np.ndarray,
    bound_d: np.ndarray,
    bound_dd: np.ndarray,
    *,
    shared: bool = False,
) -> np.ndarray:
    """Worst case of δτ^d (21): Σ_j |M*_ij| b_dd,j + |C*_ij + F_v*,ij| b_d,j along the states.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model.
    states : EstimatedStates
        q*, q̇* where M* and C* are evaluated.
    params : numpy.ndarray
        (n_b,) χ* (its Coulomb part is left out).
    bound_d : numpy.ndarray
        (n,) b_d = A_d + kσ_d (rad/s).
    bound_dd : numpy.ndarray
        (n,) b_dd = A_dd + kσ_dd (rad/s²).
    shared : bool
        Share M* and C* with the model's other callers (``shared=True`` of
        :class:`identification.DynamicModel`) when the states are one chunk: a record's whole
        analysis, whose error terms and other filters ask for them again (an online block's
        are never asked for again).

    Returns
    -------
    numpy.ndarray
        (N, n) half-width (N·m).
    """
    plain = without_coulomb(params, model.base_names)  # M*, C* as the error terms ask for them
    viscous = model.friction(np.eye(model.n), plain, shared=True)  # constants of each χ*
    halfwidth = np.empty(np.shape(states.q))
    chunks = sample_chunks(len(halfwidth))
    shared = shared and kept_whole(chunks)  # the error terms' M*, C*, and M* of every filter
    with_mass = bool(np.any(bound_dd))  # b_dd = 0 (the Kalman filter's): the M* term is zero
    for chunk in chunks:
        damping = model.coriolis_matrix(states.q[chunk], states.qd[chunk], plain, shared=shared)
        damping = damping + viscous.T[None, :, :]
        if with_mass:
            mass = model.mass_matrix(states.q[chunk], plain, shared=shared)
            halfwidth[chunk] = np.abs(mass) @ bound_dd + np.abs(damping) @ bound_d
        else:
            halfwidth[chunk] = np.abs(damping) @ bound_d
    return halfwidth


def envelopes(
    model: DynamicModel,
    states: EstimatedStates,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    *,
    timepts: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    kappa: float | np.ndarray,
    k: float = 3.0,
    parametric_states: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Envelopes:
    """Parametric, differentiation and Coulomb envelopes of the rigid residual (21).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model.
    states : EstimatedStates
        q*, q̇*, q̈* along the trajectory (where M*, C* are evaluated).
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The differentiation filter.
    timepts : numpy.ndarray
        (N,) time (s).
    v_max, a_max : numpy.ndarray
        (n,) velocity (rad/s) and acceleration (rad/s²) bounds of the trajectory
        (:mod:`workbench.detection.bounds`).
    kappa : float or numpy.ndarray
        Encoder resolution κ (rad); position noise variance κ²/12.
    k : float
        Coverage factor (3 in the paper).
    parametric_states : tuple, optional
        States where φ is evaluated for σ_p; default the estimated states (what runs online).

    Returns
    -------
    Envelopes
        ±kσ_p, the half-width of [δτ^d_min, δτ^d_max] and the Coulomb bound.
    """
    bounds = derivative_bounds(
        scheme, v_max=v_max, a_max=a_max, noise_variance=quantization_variance(kappa), k=k
    )
    sigma_p = regressor_sigma(
        model,
        parametric_states or (states.q, states.qd, states.qdd),
        uncertainty.covariance,
    )
    differentiation = differentiation_halfwidth(
        model, states, uncertainty.estimate, bounds.total_d, bounds.total_dd, shared=True
    )
    return Envelopes(
        timepts=np.asarray(timepts),
        k=k,
        sigma_p=sigma_p,
        parametric=k * sigma_p,
        differentiation=differentiation,
        coulomb=_coulomb_bound(
            model, states, uncertainty, bounds.total_d, k, filter_memory(scheme)
        ),
        derivative_bounds=bounds,
    )


def reversal_zone(qd_estimate: np.ndarray, bound_d: np.ndarray, memory: int) -> np.ndarray:
    """Mask of the samples within ``memory`` samples after |q̇*| ≤ b_d (see the module docstring).

    Parameters
    ----------
    qd_estimate : numpy.ndarray
        (N, n) velocity estimates q̇* (rad/s).
    bound_d : numpy.ndarray
        (n,) b_d (rad/s): where |q̇*| ≤ b_d the sign of q̇ may be wrong.
    memory : int
        Samples the zone is widened by (:func:`filter_memory`).

    Returns
    -------
    numpy.ndarray
        (N, n) boolean mask.
    """
    near_zero = np.abs(qd_estimate) <= bound_d
    zone = near_zero.copy()
    for shift in range(1, memory + 1):
        zone[shift:] |= near_zero[:-shift]
    return zone


@functools.lru_cache(maxsize=64)  # a study asks for it in every run of each filter
def filter_memory(scheme: DiscreteFilter, *, fraction: float = 1e-3) -> int:
    """Samples of G²'s impulse response until its tail holds less than ``fraction`` of Σ|g|.

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        The differentiation filter G.
    fraction : float
        Share of the impulse response's absolute sum left in the tail.

    Returns
    -------
    int
        The filter's memory (samples), within the first 200.
    """
    response = np.abs(impulse_response(scheme, 200, passes=2))
    tail = np.cumsum(response[::-1])[::-1]
    return int(np.argmax(tail < fraction * tail[0]))


def coulomb_constants(
    model: DynamicModel, uncertainty: ParameterUncertainty
) -> tuple[np.ndarray, np.ndarray]:
    """|F_s*| and σ_Fs per axis of the rigid model: the constants of the Coulomb envelope.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.

    Returns
    -------
    tuple of numpy.ndarray
        (|F_s*|, σ_Fs), each (n,) in N·m; the envelope is k σ_Fs + 4|F_s*| in the reversal zone.
    """
    names = model.base_names
    star = uncertainty.estimate
    eye = np.eye(model.n)
    plain = without_coulomb(star, names)
    levels = model.friction(eye, star, shared=True) - model.friction(eye, plain, shared=True)
    std = np.zeros(model.n)
    for index in coulomb_indices(names):
        joint = int("".join(ch for ch in names[index] if ch.isdigit())) - 1
        std[joint] = np.sqrt(uncertainty.covariance[index, index])
    return np.abs(np.diag(levels)), std


def _coulomb_bound(model, states, uncertainty, bound_d, k, memory) -> np.ndarray:
    coulomb_star, std = coulomb_constants(model, uncertainty)
    zone = reversal_zone(states.qd, bound_d, memory)
    return k * std + 4.0 * coulomb_star * zone
