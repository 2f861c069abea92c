"""The detector strategy: one object per way of turning a record into a residual and a threshold.

Every detector of the workbench is a :class:`Detector`
(:mod:`workbench.detection.detectors`, :mod:`workbench.detection.kalman_detector`): on a record
and with χ* it gives its analysis (the residual and, in simulation, its error terms) and its
:class:`~workbench.detection.envelopes.Envelopes`; it has its ``label`` (``direct-D1``,
``direct-fl1-D1``, ``observer-K30``, ``kalman-rw-Q1``) and the coverage rows of its envelopes;
each run also says the lag it puts between a collision and its residual
(:attr:`DetectorOutput.lag`). A detector added later is one more class, never one more dispatch
in the study.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from identification import DynamicModel
from workbench.detection.bounds import MotionBounds
from workbench.detection.envelopes import Envelopes
from workbench.detection.kalman_analysis import KalmanAnalysis
from workbench.detection.momentum import ObserverAnalysis
from workbench.detection.residuals import ResidualAnalysis
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording

if TYPE_CHECKING:
    from workbench.detection.runs import DetectorRun


class Lag(Protocol):
    """How a residual follows a step of τ_ext.

    The observer's first-order lag (:class:`~workbench.detection.observer.MomentumObserver`),
    the Kalman filter's step response (:class:`~workbench.detection.kalman_detector.KalmanLag`).
    """

    def step_fraction(self, duration) -> np.ndarray:
        """The part of a unit step of τ_ext the residual has surely reached after ``duration``.

        Parameters
        ----------
        duration : float or array_like
            Time since the step (s).

        Returns
        -------
        numpy.ndarray
            At least 1-D fractions in [0, 1].
        """

    def step_delay(self, amplitude, threshold) -> np.ndarray:
        """When the residual's answer to a step of ``amplitude`` first reaches ``threshold``.

        Parameters
        ----------
        amplitude, threshold : float or array_like
            F and h (N·m).

        Returns
        -------
        numpy.ndarray
            Delays (s), inf where it never does.
        """


@dataclass(frozen=True)
class DetectorOutput:
    """What a detector computes on one record.

    Parameters
    ----------
    analysis : ResidualAnalysis or ObserverAnalysis or KalmanAnalysis
        The residual and, with the truth, its error terms.
    envelopes : Envelopes
        The envelopes of those errors; their sum is the adaptive threshold.
    position_error : numpy.ndarray or None
        K*(δq − δθ) of the elastic formulations (zero for fl2), with the truth; else None.
    lag : Lag or None
        How the residual follows a step of τ_ext on this record (``step_fraction``,
        ``step_delay``): the observer's first-order lag, the Kalman filter's steady-state step
        response at this record's nominal point; None where r follows τ_ext (direct residual).
    """

    analysis: ResidualAnalysis | ObserverAnalysis | KalmanAnalysis
    envelopes: Envelopes
    position_error: np.ndarray | None = None
    lag: Lag | None = None


class Detector(Protocol):
    """A collision detector: a residual and the envelopes of its uncertainty-induced errors.

    The implementations (:mod:`workbench.detection.detectors`) derive from this class, so that
    its methods' documentation is theirs.

    Attributes
    ----------
    label : str
        The ``detector`` column of every table (``direct-D1``, ``observer-K30`` …).
    family : str
        What kind of detector it is, for people (``"direct"``, ``"observer"``): the report's
        figures and the benchmarks' counts are grouped by it.
    differentiation : str
        Name of the filter of its velocity (and acceleration) estimates.
    formulation : str
        ``"rigid"``, ``"fl1"``, ``"fl2"`` or ``"total-momentum"``.
    bounds_from_free_run : bool
        Whether its thresholds on a collision record take the motion bounds of the
        collision-free record (the observer's, in the study's comparison), or the record's own.
    error_symbol : str
        How its error terms are written (δτ for the direct residual, δr for the observer).
    """

    label: str
    family: str
    differentiation: str
    formulation: str
    bounds_from_free_run: bool
    error_symbol: str

    def run_label(self, trajectory: str, uncertainty: str) -> str:
        """The label of this detector's run on a trajectory with a χ* (file names, coverage seeds).

        Parameters
        ----------
        trajectory : str
            The record's trajectory label (``"T1"``).
        uncertainty : str
            The χ* label (``"U1"``).

        Returns
        -------
        str
            E.g. ``"T1_U1_D1"``, ``"T1_U1_D1_fl1"``, ``"T1_U1_D1_observer-K30"``.
        """

    def bounds(
        self, model: DynamicModel, record: Recording, settings: AnalysisSettings
    ) -> MotionBounds:
        """v_max, a_max of the motion for the derivative bounds A_d, A_dd (Section III-C-b).

        Parameters
        ----------
        model : identification.DynamicModel
            The detector's model.
        record : Recording
            The signals the bounds are taken from.
        settings : AnalysisSettings
            The bounds' source, sampling time and settle samples.

        Returns
        -------
        MotionBounds
            v_max (rad/s), a_max (rad/s²) per axis, joint side and, elastic, motor side.
        """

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
        """The residual, its error terms (with the truth) and its envelopes on ``record``.

        Parameters
        ----------
        model : identification.DynamicModel
            The detector's model (true parameters ``base_values``).
        record : Recording
            Co-simulated or measured signals.
        uncertainty : ParameterUncertainty
            χ* and Σ_χ*.
        settings : AnalysisSettings
            κ, k, the bounds' source and the settle samples.
        bounds : MotionBounds, optional
            Default: from this record (:meth:`bounds`).
        with_truth : bool
            Also the error terms (simulation only).

        Returns
        -------
        DetectorOutput
            The analysis and its envelopes.
        """

    def coverage(
        self,
        model: DynamicModel,
        record: Recording,
        run: DetectorRun,
        settings: AnalysisSettings,
    ) -> list[dict]:
        """Monte Carlo coverage rows of ``run``'s envelopes, one per axis.

        Parameters
        ----------
        model : identification.DynamicModel
            The run's model.
        record : Recording
            The co-simulated record of the run (the truth).
        run : DetectorRun
            This detector's run on ``record``.
        settings : AnalysisSettings
            Draws, k, seed and settle samples.

        Returns
        -------
        list of dict
            One row per axis, headed by the detector's labels.
        """
