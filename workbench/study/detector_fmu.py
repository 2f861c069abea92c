"""``[study] detector_fmu``: a detector FMU stepped in the collision run's own loop.

The closed loop calls its monitor after each plant step with the encoders at t_k and the torque
from t_k (:func:`workbench.simulation.closed_loop.simulate_closed_loop`); the monitor sets them
as the detector FMU's inputs and takes its ``fmi2DoStep``
(:class:`fmus.detector_runner.DetectorFMU`). Its r, thresholds and alarms are kept as a frame
(``signals/detector_fmu_collision.parquet``).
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
        The record and the frame ``t``, ``r{j}``, ``threshold{j}``, ``alarm{j}``.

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
    return record, frame_from_blocks(record.timepts, blocks)
