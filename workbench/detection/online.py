"""Causal forms of the direct residuals: at sample k from the samples ≤ k only, chunk by chunk.

The offline analysis (:mod:`workbench.detection.detectors`) filters a whole record at once; the
streams here hold what a controller would hold between samples — the differentiation filter's
taps (:func:`filters.discrete.state_space` start in the ``"hold"`` steady state, as
:func:`filters.velocity_from_position` does), the samples since the last velocity reversal —
and compute, per chunk of samples, the same residual r = τ* − τ_m (16)–(17) (rigid) or (23)
(elastic fl2) and the same threshold k σ_p + envelope of δτ^d + Coulomb envelope, with the
model's compiled functions and the envelopes' own building blocks
(:func:`workbench.detection.envelopes.differentiation_halfwidth`,
:func:`workbench.detection.elastic_envelopes.link_halfwidth`).

σ_p uses a factor L of Σ_χ* (L Lᵀ = Σ_χ*, Cholesky where Σ_χ* is definite):
σ_p² = row sums of (φ L)², so no n_b × n_b product is formed per sample. The bounds v_max,
a_max are fixed before the first sample (:class:`workbench.detection.bounds.MotionBounds`),
which is what makes the threshold causal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from filters import DiscreteFilter, derivative_bounds, quantization_variance
from filters.discrete import steady_state
from filters.errors import ConfigError
from identification import DynamicModel
from workbench.detection.bounds import MotionBounds
from workbench.detection.elastic import formulation_rows, viscous_levels
from workbench.detection.elastic_envelopes import link_halfwidth, side_coulomb_constants
from workbench.detection.envelopes import (
    coulomb_constants,
    differentiation_halfwidth,
    filter_memory,
)
from workbench.detection.residuals import EstimatedStates, coulomb_indices


def covariance_factor(covariance: np.ndarray) -> np.ndarray:
    """A factor L with L Lᵀ = Σ: the Cholesky factor, or V √Λ where Σ is only semi-definite.

    Parameters
    ----------
    covariance : numpy.ndarray
        (n_b, n_b) symmetric positive semi-definite Σ_χ*.

    Returns
    -------
    numpy.ndarray
        (n_b, n_b) L; σ_p² = row sums of (φ L)² equals diag(φ Σ φᵀ).
    """
    covariance = np.asarray(covariance, dtype=float)
    diagonal = np.diag(covariance)
    if np.array_equal(covariance, np.diag(diagonal)):
        return np.diag(np.sqrt(np.maximum(diagonal, 0.0)))
    try:
        return np.linalg.cholesky(covariance)
    except np.linalg.LinAlgError:
        values, vectors = np.linalg.eigh(covariance)
        return vectors * np.sqrt(np.maximum(values, 0.0))


def lfilter_chunk(b, a, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.lfilter`` along axis 0 with a carried state (a pure gain has none).

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator in powers of z⁻¹.
    x : numpy.ndarray
        (N, …) chunk.
    zi : numpy.ndarray
        (order, …) state at the chunk's start.

    Returns
    -------
    tuple of numpy.ndarray
        The output and the state at the chunk's end.
    """
    if zi.shape[0] == 0:
        return x * (np.asarray(b, dtype=float)[0] / np.asarray(a, dtype=float)[0]), zi
    return scipy.signal.lfilter(b, a, x, axis=0, zi=zi)


class DerivativeStream:
    """q̇* = G q* (14) and q̈* = G² q* (15) chunk by chunk, the filter's taps kept between chunks.

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        The differentiation filter G.
    accelerations : bool
        Also the second pass q̈* (the observer needs q̇* only).
    """

    def __init__(self, scheme: DiscreteFilter, *, accelerations: bool = True):
        self.scheme = scheme
        self.passes = 2 if accelerations else 1
        self.reset()

    def reset(self) -> None:
        """Forget the taps: the next sample starts the filter at rest, as at t0."""
        self._states: list[np.ndarray] | None = None
        self._inputs: list[np.ndarray] = []
        self._seen = 0

    def run(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The estimates of a chunk of positions.

        Parameters
        ----------
        q : numpy.ndarray
            (N, n) measured positions (rad).

        Returns
        -------
        tuple
            q̇* (N, n) and q̈* (N, n) or None.
        """
        scheme, outputs, signal = self.scheme, [], np.asarray(q, dtype=float)
        if self._states is None:
            self._states, first = [], signal[:1]
            for _ in range(self.passes):
                state = steady_state(scheme, first[0])
                self._states.append(state)
                first, _ = lfilter_chunk(scheme.b, scheme.a, first, state)
                self._inputs.append(signal[:0])
        for index in range(self.passes):
            signal = self._pass(index, signal)
            outputs.append(signal)
        self._seen += signal.shape[0]
        return outputs[0], outputs[1] if self.passes == 2 else None

    def _pass(self, index: int, signal: np.ndarray) -> np.ndarray:
        """One pass of G on the chunk, bit for bit as ``lfilter`` on the whole record.

        For an FIR filter scipy convolves (and adds the start state to the first outputs), so
        the chunk is filtered with the last ``order`` inputs before it (all of them while fewer
        than ``order`` were seen); a recursive filter carries its state exactly.
        """
        scheme = self.scheme
        if not scheme.is_fir:
            out, state = lfilter_chunk(scheme.b, scheme.a, signal, self._states[index])
            self._states[index] = state
            return out
        order = len(scheme.b) - 1
        if order == 0:
            return signal * scheme.b[0]
        history = self._inputs[index]
        extended = np.concatenate([history, signal])
        # Padded at the end: numpy convolves a signal not longer than b in another order.
        padded = np.concatenate([extended, np.zeros((order + 1, *extended.shape[1:]))])
        if self._seen < order:
            out, _ = lfilter_chunk(scheme.b, scheme.a, padded, self._states[index])
        else:
            out = scipy.signal.lfilter(scheme.b, scheme.a, padded, axis=0)
        out = out[: extended.shape[0]]
        early = self._seen + signal.shape[0] < order
        self._inputs[index] = extended if early else extended[-order:]
        return out[history.shape[0] :]


class ReversalZone:
    """:func:`workbench.detection.envelopes.reversal_zone` chunk by chunk.

    Parameters
    ----------
    bound_d : numpy.ndarray
        (n_v,) b_d (rad/s).
    memory : int
        Samples the zone lasts after |q̇*| ≤ b_d.
    """

    def __init__(self, bound_d: np.ndarray, memory: int):
        self.bound_d = np.asarray(bound_d, dtype=float)
        self.memory = int(memory)
        self.reset()

    def reset(self) -> None:
        """No reversal seen yet."""
        self._since = np.full(self.bound_d.shape, np.iinfo(np.int64).max // 2, dtype=np.int64)

    def run(self, velocity: np.ndarray) -> np.ndarray:
        """Whether each sample of the chunk lies within ``memory`` samples after a near-zero one.

        Parameters
        ----------
        velocity : numpy.ndarray
            (N, n_v) velocity estimates (rad/s).

        Returns
        -------
        numpy.ndarray
            (N, n_v) boolean mask.
        """
        count = velocity.shape[0]
        index = np.arange(count)[:, None]
        near = np.abs(velocity) <= self.bound_d
        last = np.where(near, index, -1 - self._since[None, :])
        last = np.maximum.accumulate(last, axis=0)
        self._since = (count - 1) - last[-1]
        return (index - last) <= self.memory


@dataclass(frozen=True)
class StreamOutput:
    """What a stream computes on a chunk (all (N, n), N·m).

    Parameters
    ----------
    residual : numpy.ndarray
        r.
    threshold : numpy.ndarray
        k σ_p + differentiation + Coulomb envelopes.
    sigma_p : numpy.ndarray
        σ_p.
    differentiation : numpy.ndarray
        The envelope of δτ^d (δr^d).
    coulomb : numpy.ndarray
        The Coulomb envelope.
    """

    residual: np.ndarray
    threshold: np.ndarray
    sigma_p: np.ndarray
    differentiation: np.ndarray
    coulomb: np.ndarray


def factor_rows(model: DynamicModel, covariance: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """The rows ``columns`` of a factor of Σ_χ* (the others do not reach σ_p).

    Parameters
    ----------
    model : identification.DynamicModel
        The model (for n_b).
    covariance : numpy.ndarray
        (n_b, n_b) Σ_χ*.
    columns : numpy.ndarray
        Regressor columns kept (Coulomb and unused ones left out).

    Returns
    -------
    numpy.ndarray
        (m, n_b) rows of L.

    Raises
    ------
    ConfigError
        When Σ_χ* is not (n_b, n_b).
    """
    if covariance.shape != (model.n_b, model.n_b):
        raise ConfigError(
            f"covariance is {covariance.shape}; the model has {model.n_b} base parameters"
        )
    return covariance_factor(covariance)[columns]


def sigma_from_factor(regressor: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """σ_p = sqrt(row sums of (φ L)²) sample by sample.

    One matrix product for the whole chunk; a diagonal Σ_χ* (the U-configurations) scales the
    columns instead.

    Parameters
    ----------
    regressor : numpy.ndarray
        (N, n, m) φ on the kept columns.
    factor : numpy.ndarray
        (m, n_b) rows of L.

    Returns
    -------
    numpy.ndarray
        (N, n) σ_p (N·m).
    """
    flat = regressor.reshape(-1, regressor.shape[2])
    diagonal = np.all(np.count_nonzero(factor, axis=1) <= 1)  # one entry a row
    product = flat * factor.sum(axis=1) if diagonal else flat @ factor
    return np.sqrt(np.einsum("ij,ij->i", product, product)).reshape(regressor.shape[:2])


class DirectStream:
    """The direct residual of a rigid model (16)–(17) or of the elastic fl2 formulation (23).

    Parameters
    ----------
    model : identification.DynamicModel
        The detector's model, rigid or elastic.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The differentiation filter of both encoders.
    bounds : MotionBounds
        v_max, a_max of the joints (and of the motors, elastic).
    kappa : float
        Encoder resolution κ (rad) of both encoders.
    k : float
        Coverage factor.
    """

    def __init__(self, model, uncertainty, scheme, *, bounds: MotionBounds, kappa: float, k: float):
        self.model, self.uncertainty, self.k = model, uncertainty, float(k)
        noise = quantization_variance(kappa)
        v_max, a_max = bounds.joint
        self.joint_bounds = derivative_bounds(
            scheme, v_max=v_max, a_max=a_max, noise_variance=noise, k=k
        )
        self.memory = memory = filter_memory(scheme)
        self.columns = np.setdiff1d(np.arange(model.n_b), coulomb_indices(model.base_names))
        self.factor = factor_rows(model, uncertainty.covariance, self.columns)
        self.filters = [DerivativeStream(scheme)]
        self.zones = [ReversalZone(self.joint_bounds.total_d, memory)]
        if model.elastic:
            motor = bounds.motor or bounds.joint
            self.motor_bounds = derivative_bounds(
                scheme, v_max=motor[0], a_max=motor[1], noise_variance=noise, k=k
            )
            self.filters.append(DerivativeStream(scheme))
            self.zones.append(ReversalZone(self.motor_bounds.total_d, memory))
            self.levels = [side_coulomb_constants(model, uncertainty, s) for s in ("a", "m")]
        else:
            self.levels = [coulomb_constants(model, uncertainty)]
        bounds_list = [self.joint_bounds] + ([self.motor_bounds] if model.elastic else [])
        self._bounds = tuple(np.concatenate([getattr(b, f"total_{d}") for b in bounds_list])
                             for d in ("d", "dd"))  # fmt: skip
        self.terms = None
        """Optional fused evaluation ``terms(sides, b_d, b_dd) -> (τ*, σ_p, δτ^d envelope)``
        of the same expressions (one compiled pass instead of one per model function)."""

    def reset(self) -> None:
        """Back to the state before the first sample."""
        for item in (*self.filters, *self.zones):
            item.reset()

    def run(
        self, q_meas: np.ndarray, tau_m: np.ndarray, theta_meas: np.ndarray | None = None
    ) -> StreamOutput:
        """The residual and its threshold on the next chunk of samples.

        Parameters
        ----------
        q_meas : numpy.ndarray
            (N, n) joint encoders (rad).
        tau_m : numpy.ndarray
            (N, n) motor torques (N·m).
        theta_meas : numpy.ndarray, optional
            (N, n) motor encoders (rad), elastic models.

        Returns
        -------
        StreamOutput
        """
        model, chi_star = self.model, self.uncertainty.estimate
        qd, qdd = self.filters[0].run(q_meas)
        velocities = [qd]
        if model.elastic:
            thetad, thetadd = self.filters[1].run(theta_meas)
            velocities.append(thetad)
        if self.terms is not None:
            sides = [(q_meas, qd, qdd)] + ([(theta_meas, thetad, thetadd)] if model.elastic else [])
            tau_star, sigma_p, differentiation = self.terms(sides, *self._bounds)
            return self._finish(tau_star, tau_m, sigma_p, differentiation, velocities)
        if model.elastic:
            states = (q_meas, qd, qdd, theta_meas, thetad, thetadd)
            tau_star = model.link_torque(q_meas, qd, qdd, theta_meas, chi_star)
            tau_star = tau_star + model.motor_torque(q_meas, theta_meas, thetad, thetadd, chi_star)
            phi = formulation_rows(model, states, "fl2")[:, :, self.columns]
            differentiation = self._elastic_halfwidth(q_meas, qd, chi_star)
        else:
            tau_star = model.inverse_dynamics(q_meas, qd, qdd, chi_star)
            phi = model.regressor(q_meas, qd, qdd)[:, :, self.columns]
            differentiation = differentiation_halfwidth(
                model, EstimatedStates(q_meas, qd, qdd, "online"), chi_star,
                self.joint_bounds.total_d, self.joint_bounds.total_dd,
            )  # fmt: skip
        sigma_p = sigma_from_factor(phi, self.factor)
        return self._finish(tau_star, tau_m, sigma_p, differentiation, velocities)

    def _finish(self, tau_star, tau_m, sigma_p, differentiation, velocities) -> StreamOutput:
        """The Coulomb envelope, the residual and the threshold from the model's terms."""
        coulomb = 0.0
        for zone, velocity, (level, std) in zip(self.zones, velocities, self.levels, strict=True):
            coulomb = coulomb + (self.k * std + 4.0 * level * zone.run(velocity))
        residual = tau_star - tau_m
        threshold = self.k * sigma_p + differentiation + coulomb
        return StreamOutput(residual, threshold, sigma_p, differentiation, coulomb)

    def _elastic_halfwidth(self, q, qd, chi_star) -> np.ndarray:
        """fl2's envelope of δτ^d: the link side's, plus |J_mot*| b_dd,θ + |F_vm*| b_d,θ."""
        inertia, _ = self.model.drive_constants(chi_star)
        motor_viscous = viscous_levels(self.model, chi_star, motor=True)
        return (
            link_halfwidth(self.model, q, qd, chi_star, self.joint_bounds)
            + np.abs(inertia) * self.motor_bounds.total_dd
            + np.abs(motor_viscous) * self.motor_bounds.total_d
        )
