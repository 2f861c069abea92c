"""The stochastic detector: the Kalman estimate of τ_ext against k σ_τ̂ and what it cannot see.

:class:`KalmanResidual` is the third :class:`~workbench.detection.detector.Detector`, beside the
direct residual and the momentum observer, on the same inputs as the observer (q*, its velocity
estimate q̇*, τ_m). Its residual is τ̂_ext (:mod:`workbench.detection.kalman`), its threshold the
filter's band plus the errors it cannot represent (:mod:`workbench.detection.kalman_analysis`).
A run's lag (:attr:`DetectorOutput.lag`) is the steady-state filter's step response at that
record's nominal point (:class:`KalmanLag`).

Elastic-joint robots run in the link-side form: the link equation (2), driven by the spring
torque K̂ (θ* − q*) of both encoders and τ_ext, in place of the rigid model (1) driven by τ_m
(docs/kalman.md, *Elastic joints*); the filter, its state [q, q̇, τ_ext] and its measurement (the
link encoders) are unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from filters import DiscreteFilter, derivative_bounds, quantization_variance
from filters.errors import ConfigError, DimensionError, ModelKindError
from identification import DynamicModel
from workbench.detection.bounds import MotionBounds, estimated_bounds
from workbench.detection.detector import Detector, DetectorOutput
from workbench.detection.kalman import KalmanDesign, steady_state
from workbench.detection.kalman_analysis import (
    kalman_envelopes,
    kalman_estimate,
    kalman_signals,
    nominal_point,
)
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording

if TYPE_CHECKING:
    from workbench.detection.runs import DetectorRun

STEP_RESPONSE_SAMPLES = 4000
"""Samples of the steady-state step response kept by :class:`KalmanLag` (4 s at 1 kHz)."""

STEP_BLOCK = 64
"""Samples of the step response computed one by one; the rest by powers of the closed loop."""


@dataclass(frozen=True, eq=False)
class KalmanLag:
    """How τ̂ answers a step of τ_ext: the steady-state filter's step response on one axis.

    With the gain K of the algebraic Riccati equation at M̂⁻¹, the estimation error obeys
    e_k+1 = (I − K H) F e_k − (I − K H) G Δτ, so that τ̂ = τ_ext + e_τ follows a step F by
    F·s_k, s the response of the closed loop (I − K H) F to a unit step entering as τ_ext.

    Parameters
    ----------
    response : numpy.ndarray
        (S, n) the fraction of a unit step of τ_ext,j reached by τ̂_j after k samples.
    ts : float
        Sampling time (s).
    """

    response: np.ndarray
    ts: float

    @classmethod
    def of(cls, design: KalmanDesign, minv: np.ndarray, input_covariance: np.ndarray,
           measurement_variance: np.ndarray) -> KalmanLag:  # fmt: skip
        """The step response of the steady-state filter at one M̂⁻¹ and Σ_u.

        Parameters
        ----------
        design : KalmanDesign
            Model and intensity.
        minv, input_covariance : numpy.ndarray
            (n, n) M̂⁻¹ and Σ_u of the nominal point.
        measurement_variance : numpy.ndarray
            (n,) κ²/12.

        Returns
        -------
        KalmanLag
        """
        n = minv.shape[0]
        _, gain, _ = steady_state(design, minv, input_covariance, measurement_variance)
        f = design.transition(minv)
        a = np.eye(f.shape[0])
        a[:, :n] -= gain
        closed = a @ f
        # τ_ext jumps by 1 at sample 0, unseen by the estimate: e = x − x̂ starts at [0, 0, 1];
        # e_k = A^k e_0, a block of BLOCK powers at a time.
        block = np.empty((STEP_BLOCK, f.shape[0], n))
        block[0] = 0.0
        block[0, 2 * n : 3 * n] = np.eye(n)
        for k in range(1, STEP_BLOCK):
            block[k] = closed @ block[k - 1]
        jump = np.linalg.matrix_power(closed, STEP_BLOCK)
        parts = []
        for _ in range(-(-STEP_RESPONSE_SAMPLES // STEP_BLOCK)):
            parts.append(1.0 - np.diagonal(block[:, 2 * n : 3 * n], axis1=1, axis2=2))
            block = jump @ block
        response = np.concatenate(parts)[:STEP_RESPONSE_SAMPLES]
        return cls(response, design.ts)

    def settling_samples(self, tolerance: float = 0.01) -> int:
        """Samples after which every axis's response stays within ``tolerance`` of 1.

        Parameters
        ----------
        tolerance : float
            Share of the step still missing (or overshooting).

        Returns
        -------
        int
            The settling time in samples (the response's length when it never settles).
        """
        outside = np.any(np.abs(1.0 - self.response) > tolerance, axis=1)
        last = np.nonzero(outside)[0]
        return int(last[-1] + 1) if last.size else 0

    def step_fraction(self, duration) -> np.ndarray:
        """The largest part of a step τ̂ surely reaches within ``duration``: the slowest axis's.

        Parameters
        ----------
        duration : float or array_like
            Time since the step (s).

        Returns
        -------
        numpy.ndarray
            One fraction per duration, at least 1-D (as the observer's lag answers).
        """
        reached = np.maximum.accumulate(self.response, axis=0).min(axis=1)
        samples = np.rint(np.atleast_1d(np.asarray(duration, dtype=float)) / self.ts)
        return reached[np.minimum(samples.astype(int), reached.size - 1)]

    def step_delay(self, amplitude, threshold) -> np.ndarray:
        """When the step response of amplitude F first reaches h on the slowest axis (inf: never).

        Parameters
        ----------
        amplitude : float
            Step amplitude F (N·m).
        threshold : float
            Threshold h (N·m).

        Returns
        -------
        numpy.ndarray
            (1,) delay (s).
        """
        ratio = abs(float(threshold)) / max(abs(float(amplitude)), 1e-300)
        reached = np.maximum.accumulate(self.response, axis=0).min(axis=1) >= ratio
        delay = float(np.argmax(reached)) * self.ts if reached.any() else np.inf
        return np.array([delay])


def coulomb_memory(design: KalmanDesign, minv: np.ndarray, measurement_variance) -> int:
    """How long τ̂ remembers a Coulomb error of the reversal zone: the slowest filter's settling.

    The steady-state filter at M̂⁻¹ of the first sample with no input noise (Σ_u = 0: the least
    process noise, the lowest bandwidth, the longest memory) settles within 1 % in this many
    samples; the threshold's Coulomb part keeps 2|F̂_s| that long after the zone. Causal: the
    online form takes the same first sample.

    Parameters
    ----------
    design : KalmanDesign
        Model and intensity.
    minv : numpy.ndarray
        (n, n) M̂⁻¹ of the first sample.
    measurement_variance : numpy.ndarray
        (n,) κ²/12.

    Returns
    -------
    int
        Samples.
    """
    none = np.zeros_like(minv)
    return KalmanLag.of(design, minv, none, measurement_variance).settling_samples()


@dataclass(frozen=True)
class KalmanResidual(Detector):
    """The Kalman detector (module docstring) of one design, with the velocity filter ``scheme``.

    Its run gives τ̂_ext, its error split with the truth and its threshold parts; its bounds are
    those of the estimated motion, taken on a collision record from the collision-free one (as
    the observer's); its coverage rows are
    :func:`workbench.detection.kalman_coverage.kalman_coverage_rows`.

    Parameters
    ----------
    design : KalmanDesign
        Intensity q_τ, model, gain and T.
    scheme : filters.DiscreteFilter
        Velocity estimates q̇* = G q* of ĥ and of the reversal zone.
    differentiation : str
        The filter's name in the tables.
    elastic : bool
        The link-side form of an elastic-joint model (formulation ``"link-side"``): the free
        acceleration a* = M̂⁻¹(K̂ (θ* − q*) − Ĉ q̇* − Ĝ − τ̂_fa) of (2) with the motor encoders θ*
        (the filter's input over a step its trapezoid, the spring torque not being held);
        Σ_u = φ Σ_χ* φᵀ of the link rows of (6) (the stiffness column included), the joint-side
        Coulomb terms (F_sa; the motor side's F_sm does not enter (2)) and the encoders'
        quantization through the spring, 2 K̂² κ²/12 (white, taken independent of the link
        encoder's measurement noise κ²/12). Why link-side and not the total momentum (4): (4)
        holds J_mot θ̈, which needs a second derivative of θ* or the momentum as a measurement
        (differentiated, correlated, not κ²/12); the link side keeps the state, the measurement
        and the exact error split of the rigid filter.
    """

    design: KalmanDesign
    scheme: DiscreteFilter
    differentiation: str
    elastic: bool = False
    family = "kalman"
    bounds_from_free_run = True
    error_symbol = "δτ̂"

    @property
    def label(self) -> str:
        """``kalman-rw-Q100`` (:attr:`KalmanDesign.label`)."""
        return self.design.label

    @property
    def formulation(self) -> str:
        """``"link-side"`` for elastic joints, else ``"rigid"``."""
        return "link-side" if self.elastic else "rigid"

    def run_label(self, trajectory: str, uncertainty: str) -> str:
        label = f"{trajectory}_{uncertainty}_{self.differentiation}"
        if self.elastic:
            label = f"{label}_{self.formulation}"
        return f"{label}_{self.label}"

    def bounds(
        self, model: DynamicModel, record: Recording, settings: AnalysisSettings
    ) -> MotionBounds:
        return estimated_bounds(record, self.scheme, settings, motor=False)

    def check_model(self, model: DynamicModel) -> None:
        """Refuse a model of the other kind than the detector's form.

        Parameters
        ----------
        model : identification.DynamicModel
            The model to run on.

        Raises
        ------
        ModelKindError
            When the model is elastic and the detector rigid, or the other way round.
        """
        if model.elastic != self.elastic:
            kind = "elastic" if model.elastic else "rigid"
            raise ModelKindError(
                f"{self.label}: the detector's form is {self.formulation!r} but the model of "
                f"{model.robot.name!r} is {kind} (build it with elastic={model.elastic})"
            )

    def run(
        self,
        model: DynamicModel,
        record: Recording,
        uncertainty: ParameterUncertainty,
        settings: AnalysisSettings,
        *,
        bounds: MotionBounds | None = None,
        with_truth: bool = True,
    ) -> DetectorOutput:
        self.check_model(model)
        check_kalman_inputs(model, record, self.design, self.scheme, with_truth=with_truth)
        bounds = bounds or self.bounds(model, record, settings)
        v_max, a_max = bounds.joint
        envelope = kalman_envelope_bounds(self.scheme, v_max, a_max, settings)
        signals = kalman_signals(
            model, record, uncertainty, self.scheme, kappa=settings.kappa,
            bound_d=envelope.total_d,
        )  # fmt: skip
        nominal = nominal_point(signals, settings.window)
        analysis = kalman_estimate(
            model, record, signals, uncertainty, self.design, with_truth=with_truth,
            nominal=nominal,
        )  # fmt: skip
        memory = coulomb_memory(self.design, signals.minv[0], signals.measurement_variance)
        env = kalman_envelopes(
            model, analysis, signals, uncertainty, self.scheme, v_max=v_max, a_max=a_max,
            kappa=settings.kappa, k=settings.k, memory=memory,
        )  # fmt: skip
        lag = KalmanLag.of(self.design, *nominal, signals.measurement_variance)
        return DetectorOutput(analysis, env, lag=lag)

    def coverage(
        self, model: DynamicModel, record: Recording, run: DetectorRun, settings: AnalysisSettings
    ) -> list[dict]:
        from workbench.detection.kalman_coverage import kalman_coverage_rows

        head = run.head() | {"detector": self.label}
        rows = kalman_coverage_rows(model, record, run, self.design, self.scheme, settings)
        return [head | row for row in rows]


def check_kalman_inputs(
    model: DynamicModel,
    record: Recording,
    design: KalmanDesign,
    scheme: DiscreteFilter,
    *,
    with_truth: bool,
) -> None:
    """Refuse a record the Kalman detector cannot run on, before any work.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model.
    record : Recording
        The signals to check.
    design : KalmanDesign
        Its sampling time must be the record's and the velocity filter's.
    scheme : filters.DiscreteFilter
        The velocity filter.
    with_truth : bool
        Also require the plant's ``q``, ``qd``, ``tau_ext`` (and ``theta``, elastic).

    Raises
    ------
    DimensionError
        A signal the run needs is missing (``theta_meas`` of an elastic model), or ``q_meas``,
        ``tau_m`` (or ``theta_meas``) is not (N, n).
    ConfigError
        The record, the velocity filter and the design do not share one sampling time.
    """
    needed = ["timepts", "q_meas", "tau_m"] + (["q", "qd", "tau_ext"] if with_truth else [])
    if model.elastic:
        needed += ["theta_meas"] + (["theta"] if with_truth else [])
    missing = [name for name in needed if getattr(record, name, None) is None]
    if missing:
        raise DimensionError(
            f"{design.label}: the record has no {', '.join(missing)} (needed: {', '.join(needed)})"
        )
    timepts = np.asarray(record.timepts, dtype=float)
    for name in ("q_meas", "tau_m") + (("theta_meas",) if model.elastic else ()):
        shape = np.shape(getattr(record, name))
        if shape != (timepts.size, model.n):
            raise DimensionError(f"{name} has shape {shape}, expected ({timepts.size}, {model.n})")
    step = float(timepts[1] - timepts[0]) if timepts.size > 1 else design.ts
    for what, ts in (("the record's time step", step), (f"filter {scheme.name}'s ts", scheme.ts)):
        if not math.isclose(ts, design.ts, rel_tol=1e-6):
            raise ConfigError(
                f"{what} is {ts:g} s but {design.label}'s ts is {design.ts:g} s: they must agree"
            )


def kalman_envelope_bounds(scheme: DiscreteFilter, v_max, a_max, settings: AnalysisSettings):
    """b_d = A_d + kσ_d of the velocity estimate at the motion bounds (rad/s).

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        The velocity filter.
    v_max, a_max : numpy.ndarray
        (n,) motion bounds.
    settings : AnalysisSettings
        κ and k.

    Returns
    -------
    filters.DerivativeBounds
    """
    return derivative_bounds(
        scheme, v_max=v_max, a_max=a_max,
        noise_variance=quantization_variance(settings.kappa), k=settings.k,
    )  # fmt: skip
