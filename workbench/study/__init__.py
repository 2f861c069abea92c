"""The paper's study: its configuration, runs, comparison, findings and main job.

The public face: a :class:`StudyConfig` (read from a file, or the embedded default of
:func:`default_config_text`) is run by :func:`run_study` into a :class:`StudyResult`;
``workbench run`` adds the report (:mod:`workbench.study.main_job`).
"""

from workbench.study.config import CollisionScenario, StudyConfig, default_config_text
from workbench.study.result import StudyResult
from workbench.study.run import run_study

__all__ = ["CollisionScenario", "StudyConfig", "StudyResult", "default_config_text", "run_study"]
