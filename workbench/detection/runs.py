"""A detector's run on one record: the labels, χ* and output that the study's tables are made of."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from identification import DynamicModel
from workbench.detection.bounds import MotionBounds
from workbench.detection.detector import Detector, DetectorOutput
from workbench.detection.envelopes import Envelopes
from workbench.detection.kalman_analysis import KalmanAnalysis
from workbench.detection.momentum import ObserverAnalysis
from workbench.detection.residuals import ResidualAnalysis
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording


@dataclass(frozen=True)
class DetectorRun:
    """One detector on one record of a trajectory with one χ*: what the tables are made of.

    Parameters
    ----------
    trajectory : str
        The record's trajectory label (``"T1"``, ``"T1-collision"``).
    uncertainty : str
        The χ* label (``"U1"``, ``"estimate"``).
    detector : Detector
        The detector that ran.
    parameters : ParameterUncertainty
        χ* and Σ_χ*.
    output : DetectorOutput
        Its analysis and envelopes.
    """

    trajectory: str
    uncertainty: str
    detector: Detector
    parameters: ParameterUncertainty
    output: DetectorOutput

    @property
    def analysis(self) -> ResidualAnalysis | ObserverAnalysis | KalmanAnalysis:
        """The residual and its error terms."""
        return self.output.analysis

    @property
    def envelopes(self) -> Envelopes:
        """The envelopes of the errors."""
        return self.output.envelopes

    @property
    def position_error(self) -> np.ndarray | None:
        """K*(δq − δθ) of an elastic formulation, else None."""
        return self.output.position_error

    @property
    def differentiation(self) -> str:
        """The detector's filter name."""
        return self.detector.differentiation

    @property
    def formulation(self) -> str:
        """The detector's formulation."""
        return self.detector.formulation

    @property
    def label(self) -> str:
        """The run's label (:meth:`Detector.run_label`), e.g. ``"T1_U1_D1_observer-K30"``."""
        return self.detector.run_label(self.trajectory, self.uncertainty)

    def head(self) -> dict[str, str]:
        """The columns that open every row of the run's tables.

        Returns
        -------
        dict
            ``trajectory``, ``uncertainty``, ``differentiation``, ``formulation``.
        """
        return {
            "trajectory": self.trajectory,
            "uncertainty": self.uncertainty,
            "differentiation": self.differentiation,
            "formulation": self.formulation,
        }

    def signals(self) -> pd.DataFrame:
        """Residual, error terms and envelopes in one table (design.md column names).

        Returns
        -------
        pandas.DataFrame
            The analysis's columns, then the envelopes' (one ``t`` column).
        """
        envelope = self.envelopes.to_frame().drop(columns="t")
        return pd.concat([self.analysis.to_frame(), envelope], axis=1)


def run_detector(
    detector: Detector,
    model: DynamicModel,
    record: Recording,
    uncertainty: ParameterUncertainty,
    settings: AnalysisSettings,
    *,
    labels: tuple[str, str],
    bounds: MotionBounds | None = None,
) -> DetectorRun:
    """Run ``detector`` with the truth and keep it with its labels.

    Parameters
    ----------
    detector : Detector
        The detector to run.
    model : identification.DynamicModel
        The model (true parameters ``base_values``).
    record : Recording
        Co-simulated signals (the truth is needed).
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    settings : AnalysisSettings
        κ, k, the bounds' source and the settle samples.
    labels : tuple of str
        (trajectory, uncertainty) of the run.
    bounds : MotionBounds, optional
        Motion bounds to share between runs; default from the record.

    Returns
    -------
    DetectorRun
        The output with its labels.
    """
    output = detector.run(model, record, uncertainty, settings, bounds=bounds)
    return DetectorRun(*labels, detector=detector, parameters=uncertainty, output=output)
