"""The direct residual r = τ* − τ_m (16) and, where the truth is known, its error terms (20)–(21).

From the measured positions q* (quantized), the velocity and acceleration estimates q̇* = G q*,
q̈* = G² q* of a :mod:`filters` scheme, and the estimated base parameters χ*:

- τ* = M*(q*) q̈* + C*(q*, q̇*) q̇* + G*(q*) + F_v* q̇* + F_s* sign(q̇*)  (17), r = τ* − τ_m (16);
- in simulation, with the plant's q, q̇, q̈ and the true χ: the exact error δτ (20) (Coulomb
  friction left out, as the paper does), its parametric part δτ^p = φ(q, q̇, q̈) δχ and its
  differentiation part δτ^d = M*(q*) δq̈ + (C*(q*, q̇*) + F_v*) δq̇ (21), the approximation gap
  ε = |δτ − δτ^p − δτ^d|, and the Coulomb part F_s* sign(q̇*) − F_s sign(q̇) that the paper drops,
  so that r = τ_ext + δτ + δτ_Coulomb exactly when the plant is the model.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from filters import DiscreteFilter, acceleration_from_position, velocity_from_position
from identification import DynamicModel
from workbench.detection.chunks import kept_whole, sample_chunks
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording, frame_from_blocks


def coulomb_indices(names: Sequence[str]) -> list[int]:
    """Indices of the Coulomb-friction base parameters (``Fs…``, ``Fsa…``, ``Fsm…``).

    Parameters
    ----------
    names : sequence of str
        Base parameter names.

    Returns
    -------
    list of int
        Positions of the names starting with ``Fs``.
    """
    return list(_coulomb_indices(tuple(names)))


@functools.lru_cache(maxsize=64)  # every analysis asks for its model's
def _coulomb_indices(names: tuple[str, ...]) -> tuple[int, ...]:
    return tuple(i for i, name in enumerate(names) if name.startswith("Fs"))


def covariance_without_coulomb(covariance: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """A copy of Σ with the Coulomb-friction rows and columns set to zero.

    φ Σ φᵀ with it is φ' Σ φ'ᵀ of φ' with its Coulomb columns zeroed, as (21) leaves the Coulomb
    part out of σ_p, term for term: each left-out product is zero either way, so that φ itself
    (a read-only one a model shares) need not be changed.

    Parameters
    ----------
    covariance : numpy.ndarray
        (n_b, n_b) Σ_χ*.
    names : sequence of str
        The base parameter names.

    Returns
    -------
    numpy.ndarray
        (n_b, n_b) copy, Coulomb rows and columns zero.
    """
    covariance = np.array(covariance, dtype=float)
    coulomb = coulomb_indices(names)
    covariance[coulomb, :] = 0.0
    covariance[:, coulomb] = 0.0
    return covariance


def without_coulomb(params: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """A copy of ``params`` with the Coulomb-friction parameters set to zero.

    Parameters
    ----------
    params : numpy.ndarray
        (n_b,) base parameters.
    names : sequence of str
        Their names.

    Returns
    -------
    numpy.ndarray
        (n_b,) copy, Coulomb entries zero.
    """
    params = np.array(params, dtype=float)
    params[coulomb_indices(names)] = 0.0
    return params


@dataclass(frozen=True)
class EstimatedStates:
    """What a detector computes online from the measured positions.

    Parameters
    ----------
    q : numpy.ndarray
        (N, n) measured positions q* (rad).
    qd : numpy.ndarray
        (N, n) q̇* = G q* (rad/s), (14).
    qdd : numpy.ndarray
        (N, n) q̈* = G² q* (rad/s²), (15).
    scheme : str
        Name of the differentiation filter.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    scheme: str


def estimate_states(q_meas: np.ndarray, scheme: DiscreteFilter) -> EstimatedStates:
    """Causal velocity and acceleration estimates from measured positions, (14)–(15).

    The filters start at rest at the first sample: the arm is taken as standing still before t0.

    Parameters
    ----------
    q_meas : numpy.ndarray
        (N, n) measured positions q* (rad).
    scheme : filters.DiscreteFilter
        The differentiation filter G.

    Returns
    -------
    EstimatedStates
        q*, q̇* = G q*, q̈* = G² q*.
    """
    return EstimatedStates(
        q=np.asarray(q_meas, dtype=float),
        qd=velocity_from_position(scheme, q_meas),
        qdd=acceleration_from_position(scheme, q_meas),
        scheme=scheme.name,
    )


@dataclass(frozen=True)
class ResidualAnalysis:
    """The residual and, in simulation, its error terms, sample by sample (all (N, n), N·m).

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) time (s).
    residual : numpy.ndarray
        r = τ* − τ_m (16).
    exact_error : numpy.ndarray or None
        δτ (20); None without the truth (so are the next four).
    parametric_error : numpy.ndarray or None
        δτ^p (21).
    differentiation_error : numpy.ndarray or None
        δτ^d (21).
    gap : numpy.ndarray or None
        ε = |δτ − δτ^p − δτ^d|.
    coulomb_error : numpy.ndarray or None
        F_s* sign(q̇*) − F_s sign(q̇).
    states : EstimatedStates
        q*, q̇*, q̈* used.
    """

    timepts: np.ndarray
    residual: np.ndarray
    exact_error: np.ndarray | None
    parametric_error: np.ndarray | None
    differentiation_error: np.ndarray | None
    gap: np.ndarray | None
    coulomb_error: np.ndarray | None
    states: EstimatedStates

    def to_frame(self) -> pd.DataFrame:
        """The residual and its error terms as one table.

        Returns
        -------
        pandas.DataFrame
            Columns ``t``, ``r{j}``, and when known ``dtau{j}``, ``dtau_p{j}``, ``dtau_d{j}``,
            ``eps{j}``, ``dtau_c{j}``.
        """
        blocks = {
            "r": self.residual,
            "dtau": self.exact_error,
            "dtau_p": self.parametric_error,
            "dtau_d": self.differentiation_error,
            "eps": self.gap,
            "dtau_c": self.coulomb_error,
        }
        return frame_from_blocks(self.timepts, blocks)


def rigid_residual(
    model: DynamicModel,
    record: Recording,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    *,
    with_truth: bool = True,
    states: EstimatedStates | None = None,
) -> ResidualAnalysis:
    """Residual (16)–(17) of the rigid model and its error terms (20)–(21).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model (true parameters :attr:`base_values`).
    record : Recording
        Recorded signals with ``timepts``, ``q_meas``, ``tau_m`` and, for the error terms, the
        plant's ``q``, ``qd``, ``qdd`` (a :class:`workbench.simulation.recording.ClosedLoopResult`).
    uncertainty : ParameterUncertainty
        χ* (and the truth, for δχ).
    scheme : filters.DiscreteFilter
        The differentiation filter G.
    with_truth : bool
        Compute the error terms (needs the true states and parameters).
    states : EstimatedStates, optional
        Estimated states to use instead of filtering ``record.q_meas`` with ``scheme``.

    Returns
    -------
    ResidualAnalysis
        The residual r = τ* − τ_m and, with the truth, the error terms.
    """
    names = model.base_names
    chi_star = uncertainty.estimate
    states = states or estimate_states(record.q_meas, scheme)
    tau_star = model.inverse_dynamics(states.q, states.qd, states.qdd, chi_star)
    residual = tau_star - record.tau_m
    terms = dict.fromkeys(("exact", "parametric", "differentiation", "gap", "coulomb"))
    if with_truth:
        terms = _error_terms(model, record, states, chi_star, model.base_values, names)
    return ResidualAnalysis(
        timepts=np.asarray(record.timepts),
        residual=residual,
        exact_error=terms["exact"],
        parametric_error=terms["parametric"],
        differentiation_error=terms["differentiation"],
        gap=terms["gap"],
        coulomb_error=terms["coulomb"],
        states=states,
    )


def _error_terms(model, record, states, chi_star, chi, names) -> dict[str, np.ndarray]:
    """The error terms (20)–(21) chunk by chunk; the true motion's φ and τ, M* and C* are the
    model's shared evaluations on a record of one chunk (every χ* and filter of a record, and
    the envelopes' worst case (21), ask for them again)."""
    star, true = without_coulomb(chi_star, names), without_coulomb(chi, names)
    q, qd, qdd = record.q, record.qd, record.qdd
    chunks = sample_chunks(len(q))
    shared = kept_whole(chunks)
    exact = model.inverse_dynamics(states.q, states.qd, states.qdd, star) - model.inverse_dynamics(
        q, qd, qdd, true, shared=shared
    )
    dqd, dqdd = states.qd - qd, states.qdd - qdd
    parametric, differentiation = np.empty_like(exact), np.empty_like(exact)
    for chunk in chunks:
        true_regressor = model.regressor(q[chunk], qd[chunk], qdd[chunk], shared=shared)
        parametric[chunk] = true_regressor @ (star - true)
        differentiation[chunk] = _differentiation_error(
            model, states, chunk, star, dqd[chunk], dqdd[chunk], shared=shared
        )
    coulomb = (model.friction(states.qd, chi_star) - model.friction(states.qd, star)) - (
        model.friction(qd, chi) - model.friction(qd, true)
    )
    return {
        "exact": exact,
        "parametric": parametric,
        "differentiation": differentiation,
        "gap": np.abs(exact - parametric - differentiation),
        "coulomb": coulomb,
    }


def _differentiation_error(model, states, chunk, star, dqd, dqdd, *, shared) -> np.ndarray:
    """δτ^d (21) on a chunk of samples: M*(q*) δq̈ + C*(q*, q̇*) δq̇ + F_v* δq̇."""
    q, qd = states.q[chunk], states.qd[chunk]
    return (
        np.einsum("kij,kj->ki", model.mass_matrix(q, star, shared=shared), dqdd)
        + np.einsum("kij,kj->ki", model.coriolis_matrix(q, qd, star, shared=shared), dqd)
        + model.friction(dqd, star)
    )
