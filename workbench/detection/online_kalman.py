"""The Kalman detector in causal form: the filter's state, covariance and every stream between
chunks.

Per chunk: q̇* from the velocity filter's taps and the reversal zone
(:class:`~workbench.detection.online.DerivativeStream`,
:class:`~workbench.detection.online.ReversalZone`);
M̂⁻¹, a*, Σ_u on the chunk (:func:`workbench.detection.kalman_analysis.signals_on`); then the
covariance and state passes of :mod:`workbench.detection.kalman`, continued from the previous
chunk's last sample (its M̂⁻¹, a*, Σ_u, x̂ and P kept). The steady-state gain needs its nominal
point given, since a stream cannot average a record it has not seen.
"""

from __future__ import annotations

import numpy as np

from filters import derivative_bounds, quantization_variance
from filters.errors import ConfigError, DimensionError
from workbench.detection.bounds import MotionBounds
from workbench.detection.envelopes import differentiation_halfwidth, filter_memory
from workbench.detection.kalman import KalmanDesign, kalman_gains, kalman_states
from workbench.detection.kalman_analysis import KalmanSignals, signals_on
from workbench.detection.kalman_detector import KalmanResidual, coulomb_memory
from workbench.detection.kalman_model import link_coulomb_constants, step_inputs
from workbench.detection.online import DerivativeStream, ReversalZone, StreamOutput
from workbench.detection.residuals import EstimatedStates


def _joined(previous: KalmanSignals | None, current: KalmanSignals) -> KalmanSignals:
    """The chunk's signals with the previous chunk's last sample first (none at the start)."""
    if previous is None:
        return current
    fields = ("q", "qd", "minv", "acceleration", "sigma_p", "input_covariance", "zone")
    joined = {f: np.concatenate([getattr(previous, f)[-1:], getattr(current, f)]) for f in fields}
    return KalmanSignals(**joined, measurement_variance=current.measurement_variance)


class KalmanStream:
    """The Kalman detector's estimate and threshold, sample k from the samples ≤ k.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model, or an elastic one (the link-side form: each chunk also needs the motor
        encoders θ*).
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The velocity filter of q̇*.
    design : KalmanDesign
        Intensity, model, gain and T.
    bounds : MotionBounds
        v_max, a_max of the joints (b_d of the reversal zone and of the velocity term).
    kappa : float
        Encoder resolution κ (rad).
    k : float
        Coverage factor.
    nominal : tuple of numpy.ndarray, optional
        (M̂⁻¹, Σ_u) of the steady-state gain; required when ``design.gain`` is steady-state.

    Raises
    ------
    ConfigError
        A steady-state design without its nominal point.
    """

    def __init__(self, model, uncertainty, scheme, design: KalmanDesign, *,
                 bounds: MotionBounds, kappa: float, k: float, nominal=None):  # fmt: skip
        KalmanResidual(design, scheme, scheme.name, model.elastic).check_model(model)
        if design.gain == "steady-state" and nominal is None:
            raise ConfigError(f"{design.label}: a steady-state stream needs its nominal point")
        self.model, self.uncertainty, self.design, self.k = model, uncertainty, design, k
        self.kappa, self.nominal = kappa, nominal
        noise = quantization_variance(kappa)
        v_max, a_max = bounds.joint
        self.velocity_bound = derivative_bounds(
            scheme, v_max=v_max, a_max=a_max, noise_variance=noise, k=k
        ).total_d
        self.coulomb_level, self.coulomb_std = link_coulomb_constants(model, uncertainty)
        self.filter = DerivativeStream(scheme, accelerations=False)
        self.memory = filter_memory(scheme)
        self.zone = ReversalZone(self.velocity_bound, self.memory)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample."""
        self.filter.reset()
        self.zone.reset()
        self._threshold_zone: ReversalZone | None = None  # its width known at the first sample
        self._previous: KalmanSignals | None = None
        self._state: np.ndarray | None = None
        self._covariance: np.ndarray | None = None

    def run(
        self, q_meas: np.ndarray, tau_m: np.ndarray, theta_meas: np.ndarray | None = None
    ) -> StreamOutput:
        """Estimate and threshold on a chunk of encoder positions and motor torques.

        Parameters
        ----------
        q_meas, tau_m : numpy.ndarray
            (N, n) positions (rad) and motor torques (N·m).
        theta_meas : numpy.ndarray, optional
            (N, n) motor encoders θ* (rad); required for an elastic model.

        Returns
        -------
        StreamOutput
            ``residual`` τ̂_ext; ``differentiation`` k σ_τ̂ plus the velocity term.

        Raises
        ------
        DimensionError
            An elastic model's chunk without ``theta_meas``.
        """
        model, n = self.model, self.model.n
        if model.elastic and theta_meas is None:
            raise DimensionError(f"{self.design.label}: an elastic model's chunk needs theta_meas")
        theta = None if theta_meas is None else np.asarray(theta_meas, dtype=float)
        q = np.asarray(q_meas, dtype=float)
        qd, _ = self.filter.run(q)
        current = signals_on(
            model, q, qd, np.asarray(tau_m, dtype=float), self.uncertainty, self.zone.run(qd),
            kappa=self.kappa, theta=theta if model.elastic else None,
        )  # fmt: skip
        if self._threshold_zone is None:
            extra = coulomb_memory(self.design, current.minv[0], current.measurement_variance)
            self._threshold_zone = ReversalZone(self.velocity_bound, self.memory + extra)
        threshold_zone = self._threshold_zone.run(qd)
        joined = _joined(self._previous, current)
        gains = kalman_gains(
            self.design, joined.minv, joined.input_covariance, joined.measurement_variance,
            nominal=self.nominal, initial=self._covariance, keep_covariance=True,
        )  # fmt: skip
        initial = None if self._state is None else self._state[:, None]
        states = kalman_states(
            gains,
            joined.minv,
            step_inputs(model, joined.acceleration[..., None]),
            joined.q,
            initial=initial,
        ).states[..., 0]
        skip = 0 if self._previous is None else 1
        self._previous, self._state = current, states[-1]
        self._covariance = gains.state_covariance[-1]
        sigma = gains.torque_sigma(n)[skip:]
        velocity = differentiation_halfwidth(
            model, EstimatedStates(q, qd, current.acceleration, "kalman"),
            self.uncertainty.estimate, self.velocity_bound, np.zeros(n),
        )  # fmt: skip
        band = self.k * sigma + velocity
        coulomb = self.k * self.coulomb_std + 2.0 * self.coulomb_level * threshold_zone
        parametric = self.k * current.sigma_p
        return StreamOutput(
            residual=states[skip:, 2 * n : 3 * n],
            threshold=parametric + band + coulomb,
            sigma_p=current.sigma_p,
            differentiation=band,
            coulomb=coulomb,
        )
