"""The detector outside the workbench: online, as generated C and an FMU, on recorded logs.

The public face: a ``[detector]`` table (:class:`DetectorConfig`) resolves into an
:class:`OnlineDetector`, stepped sample by sample or chunk by chunk; the same residual and
threshold as the offline study (:mod:`workbench.detection`) under the same causal settings.
"""

from workbench.deploy.config import DetectorConfig
from workbench.deploy.online import DetectorParts, OnlineDetector, detector_parts

__all__ = ["DetectorConfig", "DetectorParts", "OnlineDetector", "detector_parts"]
