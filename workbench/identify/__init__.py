"""The identification pipeline and its configuration.

The public face: :func:`identify` runs the pipeline of :class:`IdentifyOptions` (read from an
``[identify]`` table by :func:`load_identify_config`) into an :class:`IdentificationRun`.
"""

from workbench.identify.config import load_identify_config
from workbench.identify.pipeline import IdentificationRun, IdentifyOptions, identify

__all__ = ["IdentificationRun", "IdentifyOptions", "identify", "load_identify_config"]
