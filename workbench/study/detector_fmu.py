"""``[study] detector_fmu``: a detector FMU stepped in the collision run's own loop.

The closed loop calls its monitor after each plant step with the encoders at t_k and the torque
from t_k (:func:`workbench.simulation.closed_loop.simulate_closed_loop`); the monitor sets them
as the detector FMU's inputs and takes its ``fmi2DoStep`` (or ``fmi3DoStep``: FMI 2.0 and 3.0
detectors alike, :class:`fmus.detector_runner.DetectorFMU`). Its r, thresholds and alarms are
kept as a frame (``signals/detector_fmu_collision.parquet``) and compared, per axis, with the
study's own direct residual on the same record (:func:`detector_fmu_agreement`,
``tables/detector_fmu.csv``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd

from filters.errors import ConfigError
from fmus.detector_runner import DetectorFMU
from workbench.simulation.recording import ClosedLoopResult, frame_from_blocks
from workbench.study.config import StudyConfig


def with_detector_fmu(
    simulate: Callable[..., ClosedLoopResult], config: StudyConfig, trajectory: str, collisions
) -> tuple[ClosedLoopResult, pd.DataFrame]:
    """Co-simulate ``trajectory`` with the detector FMU in the loop.

    Parameters
    ----------
    simulate : callable
        ``simulate(trajectory, collisions, monitor=…) -> ClosedLoopResult`` (the study's).
    config : StudyConfig
        Its ``detector_fmu`` and ``ts``.
    trajectory : str
        The trajectory.
    collisions : sequence
        The scheduled collisions.

    Returns
    -------
    tuple
        The record, the frame ``t``, ``r{j}``, ``threshold{j}``, ``alarm{j}`` and the FMU's
        ``persistence`` (its start value, read back from the instance).

    Raises
    ------
    ConfigError
        When the FMU was built for another sampling time than ``study.ts``.
    """
    detector = DetectorFMU(config.detector_fmu)
    if not math.isclose(detector.ts, config.ts, rel_tol=1e-9):
        detector.close()
        raise ConfigError(
            f"{config.source}: study.detector_fmu = {config.detector_fmu!r} samples at "
            f"{detector.ts:g} s, the study at study.ts = {config.ts:g} s: build it with "
            "detector.ts equal to study.ts"
        )
    persistence = detector.persistence
    rows = []

    def monitor(k, q_meas, tau_m, theta_meas) -> None:
        theta = None if theta_meas is None else theta_meas[None]
        rows.append(detector.run(q_meas[None], tau_m[None], theta))

    try:
        record = simulate(trajectory, collisions, monitor=monitor)
    finally:
        detector.close()
    stacked = (np.vstack([row[i] for row in rows]) for i in range(3))
    blocks = dict(zip(("r", "threshold", "alarm"), stacked, strict=True))
    return record, frame_from_blocks(record.timepts, blocks), persistence


def persistent_alarms(beyond: np.ndarray, persistence: int) -> np.ndarray:
    """Alarms of |r| beyond the threshold for ``persistence`` consecutive samples, per axis.

    Parameters
    ----------
    beyond : numpy.ndarray
        (N, n) booleans, |r| > threshold.
    persistence : int
        Samples in a row before an alarm (1: every sample beyond).

    Returns
    -------
    numpy.ndarray
        (N, n) booleans: the current run of samples beyond has reached ``persistence``.
    """
    count = np.cumsum(beyond, axis=0)
    last_reset = np.maximum.accumulate(np.where(beyond, 0, count), axis=0)
    return count - last_reset >= persistence


def detector_fmu_agreement(
    signals: pd.DataFrame, residual: np.ndarray, threshold: np.ndarray, persistence: int, *,
    settle: int = 0,
) -> pd.DataFrame:  # fmt: skip
    """Per axis, the detector FMU of the loop against the study's direct residual (16).

    Parameters
    ----------
    signals : pandas.DataFrame
        The FMU's ``t``, ``r{j}``, ``threshold{j}``, ``alarm{j}`` (:func:`with_detector_fmu`).
    residual, threshold : numpy.ndarray
        (N, n) the study's r and threshold on the same record (N·m).
    persistence : int
        The FMU's persistence, applied to the study's |r| > threshold for its alarms.
    settle : int, optional
        The study's settle samples, in which its alarms are not raised (as the detector's own
        ``settle_time`` holds its alarms after a reset: the same 0.2 s by default).

    Returns
    -------
    pandas.DataFrame
        One row per axis: ``max_abs_r_diff_Nm``, ``max_abs_threshold_diff_Nm``,
        ``alarm_agreement`` (fraction of samples where both alarm or neither does),
        ``fmu_alarm_samples``, ``fmu_alarm_onsets`` (alarms raised: runs of alarm samples),
        ``python_alarm_onsets`` and ``first_fmu_alarm_s`` (NaN when it never alarms).
    """
    n = residual.shape[1]
    axes = range(1, n + 1)
    r = signals[[f"r{j}" for j in axes]].to_numpy()
    bound = signals[[f"threshold{j}" for j in axes]].to_numpy()
    alarm = signals[[f"alarm{j}" for j in axes]].to_numpy(dtype=bool)
    expected = persistent_alarms(np.abs(residual) > threshold, persistence)
    expected[:settle] = False
    time = signals["t"].to_numpy()
    first = [time[np.argmax(a)] if a.any() else np.nan for a in alarm.T]
    return pd.DataFrame({
        "axis": list(axes),
        "max_abs_r_diff_Nm": np.max(np.abs(r - residual), axis=0),
        "max_abs_threshold_diff_Nm": np.max(np.abs(bound - threshold), axis=0),
        "alarm_agreement": np.mean(alarm == expected, axis=0),
        "fmu_alarm_samples": alarm.sum(axis=0),
        "fmu_alarm_onsets": _onsets(alarm),
        "python_alarm_onsets": _onsets(expected),
        "first_fmu_alarm_s": first,
    })  # fmt: skip


def _onsets(alarm: np.ndarray) -> np.ndarray:
    """Alarms raised per axis: samples where an alarm starts."""
    rises = alarm[1:] & ~alarm[:-1]
    return rises.sum(axis=0) + alarm[0]
