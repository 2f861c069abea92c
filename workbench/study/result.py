"""The study's result: its tables, runs and records, and how they are written.

:class:`StudyResult` is what :func:`workbench.study.run.run_study` returns.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pandas as pd

from identification import Robot
from workbench.detection.runs import DetectorRun
from workbench.simulation.recording import ClosedLoopResult, save_frame
from workbench.study.collision import HeadToHead
from workbench.study.config import StudyConfig
from workbench.study.findings import finding_groups, findings_frame
from workbench.study.headline import Headline, headline
from workbench.study.outputs import save_signals

SignalChoice = Literal["collision", "all", "none"]
"""Which signals a study writes (:meth:`StudyResult.save`)."""


@dataclass(frozen=True)
class StudyResult:
    """Tables of the study (see :func:`run_study`).

    Parameters
    ----------
    summary : pandas.DataFrame
        Per detector, configuration and axis: maxima of the envelopes and of the actual errors,
        ε, and the counts of samples where an error left its envelope.
    collision : pandas.DataFrame
        Per detector and collision: threshold, detected, delay, false alarms, minimum detectable
        amplitude (adaptive and static); the scenario's direct residual, then every other
        detector compared.
    coverage : pandas.DataFrame
        Monte Carlo coverage of the envelopes against the nominal rate.
    findings : tuple of str
        The paper's qualitative findings, checked on these results, and the comparison's
        verdicts.
    runs : tuple of DetectorRun
        The collision-free runs: the direct residual's, then the observers'.
    collision_run : DetectorRun
        The scenario's direct residual on the collision record.
    records : dict
        Trajectory label → co-simulated signals (the collision run under ``"<T>_collision"``).
    config : StudyConfig
        What produced it.
    head_to_head : HeadToHead or None
        The detectors compared on the collision scenario (None without observer gains).
    plant : pathlib.Path or None
        The plant FMU that was driven.
    robot : identification.Robot or None
        The robot (its ``source`` and ``urdf`` files).
    detector_fmu : pandas.DataFrame or None
        r, thresholds and alarms of ``study.detector_fmu`` stepped in the collision run's loop
        (:mod:`workbench.study.detector_fmu`); None without one.
    detector_fmu_table : pandas.DataFrame or None
        Per axis, that FMU against the study's direct residual on the same record
        (:func:`workbench.study.detector_fmu.detector_fmu_agreement`); None without one.
    cosimulation_seconds : float
        Time spent in the study's co-simulations, all of them summed (the free and the
        collision runs and the sweeps'): each one's processor time on the thread that ran it,
        which alone in the process is its wall time (:mod:`workbench.study.cosimulations`);
        what the rest of the study is measured against.
    """

    summary: pd.DataFrame
    collision: pd.DataFrame
    coverage: pd.DataFrame
    findings: tuple[str, ...]
    runs: tuple[DetectorRun, ...]
    collision_run: DetectorRun
    records: dict[str, ClosedLoopResult]
    config: StudyConfig
    head_to_head: HeadToHead | None = None
    plant: Path | None = None
    robot: Robot | None = None
    detector_fmu: pd.DataFrame | None = None
    detector_fmu_table: pd.DataFrame | None = None
    cosimulation_seconds: float = 0.0

    @property
    def comparison(self) -> pd.DataFrame | None:
        """The head-to-head table (None when no observer gain is configured)."""
        return None if self.head_to_head is None else self.head_to_head.table

    @property
    def scenario_collision(self) -> pd.DataFrame:
        """The collision rows of the scenario's own detector, one per collision.

        That detector is the direct residual with the scenario's filter.
        """
        label = self.collision_run.detector.label
        return self.collision[self.collision["detector"] == label]

    def headline(self) -> Headline:
        """The verdict table of the collision scenario (:mod:`workbench.study.headline`).

        Returns
        -------
        Headline
        """
        return headline(
            self.config, self.collision, robot=self.config.robot, comparison=self.comparison
        )

    def finding_groups(self) -> tuple[tuple[str, tuple[str, ...]], ...]:
        """The findings per axis, per detector, then the whole study's.

        The report and the console show them in these words.

        Returns
        -------
        tuple of (str, tuple of str)
            See :func:`workbench.study.findings.finding_groups`.
        """
        detectors = tuple(dict.fromkeys(self.collision["detector"]))
        axes = int(self.collision["axis"].max())
        return finding_groups(self.findings, axes=axes, detectors=detectors)

    def save(self, out_dir, *, tables: str = "", signals: SignalChoice = "collision") -> Path:
        """Write the tables as CSV and the signals as Parquet, each file atomically.

        ``summary.csv``, ``collision.csv``, ``coverage.csv``, ``comparison.csv``,
        ``findings.csv`` (with each finding's group), and ``signals/``.

        Parameters
        ----------
        out_dir : str or pathlib.Path
            The output folder (created).
        tables : str, optional
            The sub-folder of the tables (the report's ``"tables"``); the folder itself by
            default.
        signals : {"collision", "all", "none"}, optional
            ``signals/``: the records and the collision run's residual (default), also every
            other run's, or nothing (see :func:`save_signals`).

        Returns
        -------
        pathlib.Path
            The folder.
        """
        out = Path(out_dir)
        folder = out / tables
        save_frame(self.summary, folder / "summary.csv")
        save_frame(self.collision, folder / "collision.csv")
        save_frame(self.coverage, folder / "coverage.csv")
        if self.comparison is not None:
            save_frame(self.comparison, folder / "comparison.csv")
        save_frame(findings_frame(self.finding_groups()), folder / "findings.csv")
        if signals != "none":
            save_signals(self, out / "signals", every_run=signals == "all")
        if self.detector_fmu is not None:
            save_frame(self.detector_fmu, out / "signals" / "detector_fmu_collision.parquet")
        if self.detector_fmu_table is not None:
            save_frame(self.detector_fmu_table, folder / "detector_fmu.csv")
        return out
