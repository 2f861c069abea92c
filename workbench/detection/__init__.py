"""Detectors and their uncertainty envelopes: residuals, observer, verdicts, coverage.

The public face: a :class:`Detector` (:class:`RigidResidual`, :class:`ElasticResidual`,
:class:`MomentumResidual`, :class:`KalmanResidual` of a :class:`KalmanDesign`) runs on a record
with χ* (a :class:`ParameterUncertainty`) and :class:`AnalysisSettings` and gives a
:class:`DetectorOutput` (its analysis and :class:`Envelopes`); :func:`run_detector` keeps it
with its labels as a :class:`DetectorRun`; :func:`detect` gives the verdicts on scheduled
:class:`Collision` s.
"""

from workbench.detection.bounds import MotionBounds
from workbench.detection.detector import Detector, DetectorOutput
from workbench.detection.detectors import ElasticResidual, MomentumResidual, RigidResidual
from workbench.detection.envelopes import Envelopes
from workbench.detection.kalman import KalmanDesign
from workbench.detection.kalman_detector import KalmanResidual
from workbench.detection.observer import MomentumObserver
from workbench.detection.runs import DetectorRun, run_detector
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import U1, U2, ParameterUncertainty, UConfiguration
from workbench.detection.verdicts import Collision, detect

__all__ = [
    "U1",
    "U2",
    "AnalysisSettings",
    "Collision",
    "Detector",
    "DetectorOutput",
    "DetectorRun",
    "ElasticResidual",
    "Envelopes",
    "KalmanDesign",
    "KalmanResidual",
    "MomentumObserver",
    "MomentumResidual",
    "MotionBounds",
    "ParameterUncertainty",
    "RigidResidual",
    "UConfiguration",
    "detect",
    "run_detector",
]
