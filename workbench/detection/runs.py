"""A detector's run on one record: the labels, χ* and output that the study's tables are made of."""

from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass, replace

import numpy as np
import pandas as pd

from identification import DynamicModel
from workbench.detection.bounds import MotionBounds
from workbench.detection.detector import Detector, DetectorOutput
from workbench.detection.envelopes import Envelopes
from workbench.detection.kalman_analysis import KalmanAnalysis
from workbench.detection.momentum import ObserverAnalysis
from workbench.detection.residuals import ResidualAnalysis
from workbench.detection.scratch import on_disk
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording

RECORD_SIGNALS = (
    "timepts", "q_meas", "theta_meas", "tau_m", "q_ref", "q", "qd", "qdd", "theta", "thetad",
    "thetadd", "tau_ext",
)  # fmt: skip
"""The arrays of a :class:`Recording` (a run may hold some of them as they are)."""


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

    def narrowed(self, record: Recording, *, detection: bool = False) -> DetectorRun:
        """This run with its per-sample results in float32 and kept in scratch files.

        Float32 is what its signals are written in; the scratch files are those of
        :mod:`workbench.detection.scratch`. Once the tables that need full precision are made
        (the summary and the coverage rows; the collision rows of the scenario), what a study
        keeps of a run is for its figures
        and its signals, which :func:`workbench.study.outputs.compact_signals` writes in
        float32 anyway: half the size, and none of it in memory until it is read. Time stays
        float64 and in memory, and so do the record's own arrays that the run holds (its q*),
        which are shared, not copies.

        Parameters
        ----------
        record : Recording
            The record the run was made on.
        detection : bool
            Keep r and the envelopes that make the threshold in float64, on disk too (the
            collision run: its verdicts are compared sample by sample).

        Returns
        -------
        DetectorRun
        """
        shared = [a for a in (getattr(record, n, None) for n in RECORD_SIGNALS) if a is not None]
        samples = len(self.analysis.timepts)
        keep = ("residual",) if detection else ()
        threshold = ("parametric", "differentiation", "coulomb", "position") if detection else ()
        output = replace(
            self.output,
            analysis=_narrowed(self.analysis, samples, shared, keep),
            envelopes=_narrowed(self.envelopes, samples, [], threshold),
            position_error=_narrowed_array(self.position_error, samples, shared),
        )
        return replace(self, output=output)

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


def _narrowed_array(value, samples: int, shared: list[np.ndarray], dtype=np.float32):
    """``value`` in ``dtype``, kept on disk (:func:`~workbench.detection.scratch.on_disk`), if it
    is a float64 per-sample array (N, …) not among ``shared``; else ``value`` itself."""
    if not isinstance(value, np.ndarray) or value.dtype != np.float64:
        return value
    if value.ndim < 2 or value.shape[0] != samples:
        return value
    if any(np.may_share_memory(value, other) for other in shared):
        return value
    return on_disk(value, dtype)


def _narrowed(result, samples: int, shared: list[np.ndarray], keep: tuple[str, ...] = ()):
    """A result record with its per-sample arrays (and its ``states``') narrowed; those named
    in ``keep`` stay float64."""
    changes = {}
    for field in fields(result):
        value = getattr(result, field.name)
        if field.name == "states" and is_dataclass(value):
            changes["states"] = _narrowed(value, samples, shared)
        else:
            dtype = np.float64 if field.name in keep else np.float32
            changes[field.name] = _narrowed_array(value, samples, shared, dtype)
    return replace(result, **changes)
