"""The collision scenario's tables: each detector's verdicts on the collision record, and the
detectors head to head at the study's settings and at each swept encoder resolution and speed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from identification import DynamicModel
from workbench.detection.detector import Detector, Lag
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.detection.verdicts import Collision, detect
from workbench.simulation.recording import Recording
from workbench.simulation.runs import SimulationSettings
from workbench.study.analysis_pool import analysed_in_order
from workbench.study.comparison import (
    FreeRun,
    PairedRun,
    Simulate,
    comparison_of,
    comparison_rows,
    paired_run,
    sweep_tables,
    swept_scenarios,
)


@dataclass(frozen=True)
class HeadToHead:
    """The detectors compared on the collision scenario.

    Parameters
    ----------
    table : pandas.DataFrame
        The comparison rows (:func:`workbench.study.comparison.comparison_rows`) at the study's
        settings (``sweep = "none"``), then at each swept value, with ``kappa``, ``speed`` and
        ``sweep`` columns.
    verdicts : tuple of str
        The comparison's verdicts, then one per swept value.
    collision_rows : tuple of pandas.DataFrame
        The collision-table rows of every compared detector but the scenario's own.
    """

    table: pd.DataFrame
    verdicts: tuple[str, ...]
    collision_rows: tuple[pd.DataFrame, ...]


def collision_rows(
    detector: Detector,
    timepts: np.ndarray,
    hit: tuple[np.ndarray, np.ndarray],
    free: FreeRun,
    collisions: Sequence[Collision],
    *,
    skip: int,
    lag: Lag | None,
) -> pd.DataFrame:
    """The collision table of one detector: its adaptive and its best static verdict.

    The best static threshold comes from the detector's collision-free run.

    Parameters
    ----------
    detector : Detector
        Its label is the ``detector`` column.
    timepts : numpy.ndarray
        (N,) time of the collision record (s).
    hit : tuple of numpy.ndarray
        (residual, adaptive threshold), each (N, n), on the collision record.
    free : FreeRun
        The same detector's collision-free run, reduced (its static thresholds are read).
    collisions : sequence of Collision
        The scenario's collisions.
    skip : int
        Samples of the initial transient left out.
    lag : Lag or None
        The collision run's lag (:attr:`~workbench.detection.detector.DetectorOutput.lag`):
        with one, the minimum detectable amplitudes (adaptive and static) are the thresholds
        over the lag's reach by the collision's end, h/(1 − e^{−K_O d}) for the observer
        (:meth:`workbench.detection.observer.MomentumObserver.step_fraction`).

    Returns
    -------
    pandas.DataFrame
    """
    residual, threshold = hit
    static = free.static_threshold
    verdict = detect(timepts, residual, threshold, collisions, static=static, skip=skip)
    table = verdict.to_frame()
    table["detector"] = detector.label
    if lag is not None:
        reach = lag.step_fraction(np.array([c.duration for c in collisions]))
        for column in ("min_detectable", "static_min_detectable"):
            table[column] = table[column] / reach
    table["static_to_adaptive"] = table["static_min_detectable"] / table["min_detectable"]
    static_verdict = detect(timepts, residual, static, collisions, skip=skip)
    table["static_detected"] = static_verdict.table["detected"].to_numpy()
    table["static_false_alarms"] = static_verdict.table["false_alarms"].to_numpy()
    return table


@dataclass(frozen=True)
class Scenario:
    """What the head to head runs on: the model, the detectors, χ* and the collision records.

    Parameters
    ----------
    model : identification.DynamicModel
        The study's model.
    detectors : tuple of Detector
        The direct residuals (every filter and formulation), then the observers.
    scenario_run : PairedRun
        The scenario's own direct residual on both records, already made by the study (its
        collision rows are the study's already).
    free_runs : mapping of str to FreeRun
        The study's own collision-free runs on the scenario's record and χ*, reduced, by
        detector label (those not listed are made here).
    records : tuple of Recording
        (collision-free, collision) records of the scenario's trajectory.
    uncertainty : ParameterUncertainty
        The scenario's χ* and Σ_χ*.
    collisions : tuple of Collision
        The scheduled collisions.
    """

    model: DynamicModel
    detectors: tuple[Detector, ...]
    scenario_run: PairedRun
    free_runs: Mapping[str, FreeRun]
    records: tuple[Recording, Recording]
    uncertainty: ParameterUncertainty
    collisions: tuple[Collision, ...]


def head_to_head(
    scenario: Scenario,
    settings: AnalysisSettings,
    simulation: SimulationSettings,
    *,
    simulate: Simulate,
    sweeps: dict[str, Sequence[float]],
    deadline: float,
) -> HeadToHead:
    """The detector comparison at the study's κ and speed, then at each swept value.

    Parameters
    ----------
    scenario : Scenario
        Model, detectors, χ*, records and collisions.
    settings : AnalysisSettings
        The study's analysis settings.
    simulation : SimulationSettings
        The study's simulation settings (the sweeps change κ or the speed).
    simulate : callable
        ``simulate(simulation, collisions)``: the scenario's trajectory co-simulated.
    sweeps : dict
        ``"kappa"``, ``"speed"`` → the swept values.
    deadline : float
        The detection deadline (s).

    Returns
    -------
    HeadToHead
    """

    # Every co-simulation first (the study's made ahead, beside its analyses:
    # workbench.study.cosimulations); then every detector on every scenario's records, which
    # share nothing but their inputs, on the pool's threads (the numbers do not depend on the
    # thread count), each reduced to its rows as soon as it is made; each comparison's table
    # and verdicts from its rows.
    scenarios = swept_scenarios(simulate, sweeps, simulation, settings, scenario.collisions)
    jobs = [(scenario.records, settings), *((point.records, point.settings) for point in scenarios)]

    skip = settings.settle_samples

    def reduced(pair: tuple[int, Detector]) -> tuple[list[dict], pd.DataFrame | None]:
        """One detector on one scenario's records, reduced to its comparison rows (and, on the
        study's own records, its collision rows) before the next is made on this thread."""
        job, detector = pair
        records, job_settings = jobs[job]
        own = job == 0 and detector.label == scenario.scenario_run.detector.label
        if own:
            run = scenario.scenario_run
        else:
            free = scenario.free_runs.get(detector.label) if job == 0 else None
            run = paired_run(
                detector, scenario.model, records, scenario.uncertainty, job_settings, free=free
            )
        timepts = np.asarray(records[1].timepts)
        rows = comparison_rows(run, timepts, scenario.collisions, skip, deadline=deadline)
        if job > 0 or own:
            return rows, None  # a swept value's, or the scenario detector's (the study's own)
        hit = (run.collision_residual, run.collision_threshold)
        table = collision_rows(
            detector, timepts, hit, run.free, scenario.collisions, skip=skip, lag=run.lag
        )
        return rows, table

    pairs = [(job, detector) for job in range(len(jobs)) for detector in scenario.detectors]
    samples = max(len(records[0].timepts) for records, _ in jobs)
    # A family's detectors on one scenario's records one after another on one thread (the
    # observers share the momentum terms of its records).
    results = list(
        analysed_in_order(
            scenario.model, reduced, pairs, samples=samples,
            together=lambda pair: (pair[0], pair[1].family),
        )
    )  # fmt: skip
    width = len(scenario.detectors)
    main_rows, *swept_rows = (
        [row for rows, _ in results[width * job : width * (job + 1)] for row in rows]
        for job in range(len(jobs))
    )
    main = comparison_of(main_rows, scenario.detectors)
    main_table = main.table.assign(kappa=simulation.kappa, speed=simulation.speed, sweep="none")
    rows = tuple(table for _, table in results[:width] if table is not None)
    swept, sweep_verdicts = sweep_tables(scenarios, swept_rows)
    table = pd.concat([main_table, *swept], ignore_index=True)
    return HeadToHead(table, (*main.verdicts, *sweep_verdicts), rows)
