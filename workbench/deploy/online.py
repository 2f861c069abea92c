"""The online detector: a streaming object a controller steps once per sample.

:class:`OnlineDetector` wraps the causal residual streams of :mod:`workbench.detection.online`
(direct residual, rigid or elastic fl2), :mod:`workbench.detection.online_observer` (the
momentum observer) and :mod:`workbench.detection.online_kalman` (the Kalman detector, rigid or
elastic in its link-side form, time-varying gain) and adds the alarm: axis j is in alarm once
|r_j| has been beyond its threshold for ``persistence`` consecutive samples.
:func:`detector_parts` resolves a :class:`~workbench.deploy.config.DetectorConfig` into the
model, χ* and Σ_χ*, the filter, the observer and the bounds — the same objects the offline study
builds from the same names.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from filters import DiscreteFilter
from filters.errors import DimensionError
from identification import DynamicModel, load_robot
from workbench.deploy.config import DetectorConfig
from workbench.detection.bounds import MotionBounds, trajectory_bounds, velocity_limits
from workbench.detection.kalman import KalmanDesign
from workbench.detection.observer import MomentumObserver
from workbench.detection.online import DirectStream
from workbench.detection.online_kalman import KalmanStream
from workbench.detection.online_observer import ObserverStream
from workbench.detection.settings import settle_samples
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.runs import robot_trajectory
from workbench.study.configuration import draw_parameters, estimate_parameters
from workbench.study.validation import filter_named


@dataclass(frozen=True)
class DetectorParts:
    """What a detector configuration resolves to.

    Parameters
    ----------
    config : DetectorConfig
        The configuration.
    model : identification.DynamicModel
        The detector's model.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The differentiation filter.
    bounds : MotionBounds
        The causal v_max, a_max.
    observer : MomentumObserver or None
        The observer (``kind = "observer"``).
    kalman : KalmanDesign or None
        The Kalman filter's design (``kind = "kalman"``; time-varying gain).
    """

    config: DetectorConfig
    model: DynamicModel
    uncertainty: ParameterUncertainty
    scheme: DiscreteFilter
    bounds: MotionBounds
    observer: MomentumObserver | None
    kalman: KalmanDesign | None = None

    @property
    def label(self) -> str:
        """``direct-D1``, ``direct-fl2-D1``, ``observer-K30``, ``kalman-rw-Q100`` (the study's)."""
        if self.kalman is not None:
            return self.kalman.label
        if self.observer is not None:
            return self.observer.label
        fl2 = "fl2-" if self.model.elastic else ""
        return f"direct-{fl2}{self.config.differentiation}"


def causal_bounds(config: DetectorConfig, model: DynamicModel) -> MotionBounds:
    """v_max, a_max of the configuration's ``bounds`` (module docstring of the config).

    Parameters
    ----------
    config : DetectorConfig
        ``bounds`` and what it needs.
    model : identification.DynamicModel
        The model (its robot's limits and axis count).

    Returns
    -------
    MotionBounds
        The joint bounds and, elastic, the same for the motors (both sides follow one
        trajectory, as the study's ``"reference"`` source has it).
    """
    robot, n = model.robot, model.n
    if config.bounds == "trajectory":
        steps = round(config.duration / config.ts)
        reference = robot_trajectory(config.trajectory, robot).at_speed(config.speed)
        q_ref = reference.sample(np.arange(steps) * config.ts).q
        joint = trajectory_bounds(q_ref, config.ts)
    elif config.bounds == "limits":
        limits = velocity_limits(robot, source=config.source, key="detector.bounds",
                                 robot_name=config.robot)  # fmt: skip
        joint = (limits, config.axis_values("a_max", n))
    else:
        joint = (config.axis_values("v_max", n), config.axis_values("a_max", n))
    return MotionBounds(joint, joint if model.elastic else None)


def detector_parts(config: DetectorConfig) -> DetectorParts:
    """Resolve a configuration: load the robot, build the model, read or draw χ*.

    Parameters
    ----------
    config : DetectorConfig
        The ``[detector]`` table.

    Returns
    -------
    DetectorParts

    Raises
    ------
    ConfigError
        An unknown robot, filter or estimate of another model (named with the key).
    """
    robot = load_robot(config.robot)
    model = DynamicModel(robot, elastic=config.model == "elastic")
    if config.estimate:
        uncertainty = estimate_parameters(config.estimate, model, "estimate")
    else:
        uncertainty = draw_parameters(config.uncertainty_configuration(), model, config.seed)
    scheme = filter_named(config.differentiation, ts=config.ts, filters_file=config.filters_file)
    observer = None
    if config.kind == "observer":
        observer = MomentumObserver(config.gain, ts=config.ts, form=config.observer_form)
    kalman = None
    if config.kind == "kalman":
        kalman = KalmanDesign(config.intensity, ts=config.ts, model=config.kalman_model)
    bounds = causal_bounds(config, model)
    return DetectorParts(config, model, uncertainty, scheme, bounds, observer, kalman)


@dataclass(frozen=True)
class DetectorSamples:
    """The detector's outputs on a chunk of samples (all (N, n)).

    Parameters
    ----------
    residual : numpy.ndarray
        r (N·m).
    threshold : numpy.ndarray
        The adaptive threshold (N·m).
    alarm : numpy.ndarray
        Boolean: |r| beyond the threshold for ``persistence`` samples.
    """

    residual: np.ndarray
    threshold: np.ndarray
    alarm: np.ndarray


class OnlineDetector:
    """The causal residual, its threshold and the alarm, sample by sample or chunk by chunk.

    Parameters
    ----------
    parts : DetectorParts
        The resolved configuration (:func:`detector_parts`).
    k : float, optional
        Coverage factor (default the configuration's).
    persistence : int, optional
        Samples beyond the threshold before an alarm (default the configuration's).
    fused : bool
        Evaluate a direct residual's model terms in one compiled pass per chunk
        (:func:`workbench.deploy.codegen.fused_direct_terms`, the generated C's function)
        instead of one pass per model function; the same expressions either way.
    """

    def __init__(self, parts: DetectorParts, *, k: float | None = None,
                 persistence: int | None = None, fused: bool = True):  # fmt: skip
        self.parts = parts
        config = parts.config
        self.k = float(config.k if k is None else k)
        self.persistence = int(config.persistence if persistence is None else persistence)
        self.settle = settle_samples(config.settle_time, config.ts)
        common = {"bounds": parts.bounds, "kappa": config.kappa, "k": self.k}
        if parts.kalman is not None:
            self.stream = KalmanStream(
                parts.model, parts.uncertainty, parts.scheme, parts.kalman, **common
            )
        elif parts.observer is None:
            self.stream = DirectStream(parts.model, parts.uncertainty, parts.scheme, **common)
            if fused:
                from workbench.deploy.codegen import fused_direct_terms

                self.stream.terms = fused_direct_terms(parts, self.stream)
        else:
            self.stream = ObserverStream(
                parts.model, parts.uncertainty, parts.scheme, parts.observer, **common
            )
        self.reset()

    @classmethod
    def from_config(cls, config: DetectorConfig | str | Path) -> OnlineDetector:
        """The detector of a ``[detector]`` table (a record, or the TOML file holding it).

        Parameters
        ----------
        config : DetectorConfig or str or pathlib.Path
            The configuration or its file.

        Returns
        -------
        OnlineDetector
        """
        if not isinstance(config, DetectorConfig):
            config = DetectorConfig.from_file(config)
        return cls(detector_parts(config))

    @property
    def n(self) -> int:
        """Number of axes."""
        return self.parts.model.n

    @property
    def elastic(self) -> bool:
        """Whether the motor encoders are inputs too (elastic model)."""
        return self.parts.model.elastic

    @property
    def label(self) -> str:
        """The detector's label (:attr:`DetectorParts.label`)."""
        return self.parts.label

    @property
    def ts(self) -> float:
        """Sampling time (s)."""
        return self.parts.config.ts

    def reset(self) -> None:
        """Back to the state before the first sample (filters at rest, no alarm)."""
        self.stream.reset()
        self._beyond = np.zeros(self.n, dtype=np.int64)
        self._samples = 0

    def run(self, q_meas, tau_m, theta_meas=None) -> DetectorSamples:
        """The next chunk of samples.

        Parameters
        ----------
        q_meas : array_like
            (N, n) joint encoders (rad).
        tau_m : array_like
            (N, n) motor torques (N·m).
        theta_meas : array_like, optional
            (N, n) motor encoders (rad), required for an elastic model.

        Returns
        -------
        DetectorSamples

        Raises
        ------
        DimensionError
            An input that is not (N, n), or no motor encoders for an elastic model.
        """
        arrays = [self._checked(q_meas, "q_meas"), self._checked(tau_m, "tau_m")]
        if self.elastic:
            if theta_meas is None:
                raise DimensionError("the elastic detector needs theta_meas (motor encoders)")
            arrays.append(self._checked(theta_meas, "theta_meas"))
        if len({a.shape[0] for a in arrays}) > 1:
            raise DimensionError("q_meas, tau_m (and theta_meas) have different sample counts")
        out = self.stream.run(*arrays)
        return DetectorSamples(out.residual, out.threshold, self._alarm(out))

    def step(self, q_meas, tau_m, theta_meas=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One sample.

        Parameters
        ----------
        q_meas : array_like
            (n,) joint encoders (rad).
        tau_m : array_like
            (n,) motor torques (N·m).
        theta_meas : array_like, optional
            (n,) motor encoders (rad), elastic models.

        Returns
        -------
        tuple of numpy.ndarray
            (r, threshold, alarm), each (n,).
        """
        extra = None if theta_meas is None else np.atleast_2d(theta_meas)
        out = self.run(np.atleast_2d(q_meas), np.atleast_2d(tau_m), extra)
        return out.residual[0], out.threshold[0], out.alarm[0]

    def _checked(self, values, name: str) -> np.ndarray:
        array = np.asarray(values, dtype=float)
        if array.ndim != 2 or array.shape[1] != self.n or array.shape[0] == 0:
            raise DimensionError(f"{name} has shape {array.shape}; expected (N, {self.n})")
        return array

    def _alarm(self, out) -> np.ndarray:
        """Run lengths of |r| > threshold per axis, carried between chunks, ≥ persistence;
        none in the first :attr:`settle` samples after a reset (the runs count from the
        start all the same)."""
        beyond = np.abs(out.residual) > out.threshold
        index = np.arange(beyond.shape[0])[:, None]
        last_within = np.maximum.accumulate(np.where(beyond, -1 - self._beyond, index), axis=0)
        count = index - last_within
        self._beyond = count[-1]
        settled = self._samples + index >= self.settle
        self._samples += beyond.shape[0]
        return (count >= self.persistence) & settled
