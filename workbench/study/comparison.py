"""The detectors head to head, on the same data and χ*: the direct residual (16) with each filter
and formulation, the momentum observer with each gain.

:func:`compare_detectors` takes the collision-free and the collision record of the scenario,
one parameter estimate χ* with its covariance and the detectors, and returns a
:class:`DetectorComparison`: per detector (``direct-D1``, ``direct-D2``, ``observer-K30`` …) and
axis, the median adaptive threshold on the free run, the minimum detectable amplitude (median
threshold over the collision window, as :mod:`workbench.detection.verdicts`), the measured
detection delay beside the lag's prediction t_d = −ln(1 − h/F)/K_O (h the threshold at the
onset), false alarms, and verdicts stated from those numbers. :func:`swept_scenarios` and
:func:`sweep_tables` repeat it at further encoder resolutions and trajectory speeds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from identification import DynamicModel
from workbench.detection.detector import Detector, Lag
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.detection.verdicts import Collision, count_excursions, detect, static_thresholds
from workbench.simulation.recording import Recording
from workbench.simulation.runs import SimulationSettings
from workbench.study.verdicts import comparison_verdicts, setting_verdict


@dataclass(frozen=True)
class FreeRun:
    """A detector's run on the collision-free record, reduced for the comparison tables.

    What the comparison and the collision tables read of it, each after the first ``skip``
    samples.

    Parameters
    ----------
    threshold_median : numpy.ndarray
        (n,) median adaptive threshold per axis (N·m).
    false_alarms : numpy.ndarray
        (n,) excursions of |r| above the adaptive threshold per axis
        (:func:`workbench.detection.verdicts.count_excursions`).
    static_threshold : numpy.ndarray
        (n,) the best static threshold max |r| per axis
        (:func:`workbench.detection.verdicts.static_thresholds`).
    """

    threshold_median: np.ndarray
    false_alarms: np.ndarray
    static_threshold: np.ndarray

    @classmethod
    def of(cls, residual: np.ndarray, threshold: np.ndarray, skip: int) -> FreeRun:
        """Reduce a collision-free run.

        Parameters
        ----------
        residual, threshold : numpy.ndarray
            (N, n) r and the adaptive threshold on the collision-free record (N·m).
        skip : int
            Samples of the initial transient left out.

        Returns
        -------
        FreeRun
        """
        residual, threshold = residual[skip:], threshold[skip:]
        alarms = np.abs(residual) > threshold
        return cls(
            threshold_median=np.median(threshold, axis=0),
            false_alarms=np.array([count_excursions(axis) for axis in alarms.T], dtype=int),
            static_threshold=static_thresholds(residual),
        )


@dataclass(frozen=True)
class PairedRun:
    """One detector on the collision-free and the collision record.

    Parameters
    ----------
    detector : Detector
        The detector.
    free : FreeRun
        Its collision-free run, reduced.
    collision_residual, collision_threshold : numpy.ndarray
        (N, n) residual and adaptive threshold on the collision record (N·m).
    lag : Lag or None
        The lag of its collision run (:attr:`~workbench.detection.detector.DetectorOutput.lag`).
    """

    detector: Detector
    free: FreeRun
    collision_residual: np.ndarray
    collision_threshold: np.ndarray
    lag: Lag | None


@dataclass(frozen=True)
class DetectorComparison:
    """The comparison table and its verdicts.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per detector and axis (:func:`comparison_rows`).
    verdicts : tuple of str
        Where each detector is favourable, stated from the table.
    """

    table: pd.DataFrame
    verdicts: tuple[str, ...]


def paired_run(
    detector: Detector,
    model: DynamicModel,
    records: tuple[Recording, Recording],
    uncertainty: ParameterUncertainty,
    settings: AnalysisSettings,
    *,
    free: FreeRun | None = None,
) -> PairedRun:
    """Residual and adaptive threshold of one detector on both records.

    A detector whose ``bounds_from_free_run`` is set (the observer) bounds the motion of both
    records by the collision-free record's estimated motion; the direct residual bounds each
    record by its own. The collision-free run is reduced to its :class:`FreeRun` at once; of
    the collision run, r, the threshold and the lag are kept.

    Parameters
    ----------
    detector : Detector
        The detector.
    model : identification.DynamicModel
        The study's model.
    records : tuple of Recording
        (collision-free, collision) records of the scenario's trajectory.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    settings : AnalysisSettings
        The study's analysis settings.
    free : FreeRun, optional
        The same detector's collision-free run on the same record, χ* and settings, already
        reduced (a study has it from its own runs); made here when not given.

    Returns
    -------
    PairedRun
    """
    free_record, collision_record = records
    bounds = None
    if detector.bounds_from_free_run:
        bounds = detector.bounds(model, free_record, settings)
    if free is None:
        residual, threshold, _ = _residual_and_threshold(
            detector, model, free_record, uncertainty, settings, bounds
        )
        free = FreeRun.of(residual, threshold, settings.settle_samples)
        del residual, threshold
    hit, hit_threshold, lag = _residual_and_threshold(
        detector, model, collision_record, uncertainty, settings, bounds
    )
    return PairedRun(detector, free, hit, hit_threshold, lag)


def _residual_and_threshold(detector, model, record, uncertainty, settings, bounds):
    """r, the adaptive threshold and the lag of one run; the rest of its output is let go."""
    output = detector.run(model, record, uncertainty, settings, bounds=bounds, with_truth=False)
    return output.analysis.residual, output.envelopes.threshold(), output.lag


def comparison_rows(
    run: PairedRun, timepts: np.ndarray, collisions: Sequence[Collision], skip: int, *,
    deadline: float,
) -> list[dict]:  # fmt: skip
    """The comparison table's rows of one detector, one per collision (= axis).

    With h the median threshold over the collision's window (:mod:`workbench.detection.verdicts`):

    - ``min_detectable`` is the smallest step the detector flags before the collision ends: h
      for the direct residual, which follows τ_ext without a lag of its own (its velocity and
      acceleration filters' few samples aside); h/(1 − e^{−K_O d}) for the observer, whose lag
      reaches F(1 − e^{−K_O t}) after t (d the collision's duration);
    - ``min_detectable_by_deadline`` is the same within t_max = min(``deadline``, d);
    - ``predicted_delay_s`` (observer only) is the lag's t_d = −ln(1 − h/F)/K_O for the step of
      amplitude F (inf where h ≥ F).

    Parameters
    ----------
    run : PairedRun
        The detector's residuals and thresholds.
    timepts : numpy.ndarray
        (N,) time of the collision record (s).
    collisions : sequence of Collision
        The scenario's collisions.
    skip : int
        Samples of the initial transient left out.
    deadline : float
        The detection deadline (s).

    Returns
    -------
    list of dict
    """
    detected = detect(
        timepts, run.collision_residual, run.collision_threshold, collisions, skip=skip
    ).rows
    lag = run.lag
    rows = []
    for collision, row in zip(collisions, detected, strict=True):
        j = collision.axis - 1
        threshold = row["min_detectable"]
        window = min(deadline, collision.duration)
        smallest, by_deadline, predicted = threshold, threshold, np.nan  # direct: no lag
        if lag is not None:
            smallest = threshold / float(lag.step_fraction(collision.duration)[0])
            by_deadline = threshold / float(lag.step_fraction(window)[0])
            predicted = float(lag.step_delay(collision.amplitude, threshold)[0])
        rows.append(
            {
                "detector": run.detector.label,
                "axis": collision.axis,
                "threshold_median": float(run.free.threshold_median[j]),
                "amplitude": collision.amplitude,
                "threshold_window_median": threshold,
                "min_detectable": smallest,
                "deadline_s": window,
                "min_detectable_by_deadline": float(by_deadline),
                "detected": row["detected"],
                "delay_s": row["delay_s"],
                "predicted_delay_s": predicted,
                "false_alarms_free": int(run.free.false_alarms[j]),
                "false_alarms": row["false_alarms"],
            }
        )
    return rows


def compare_detectors(
    detectors: Sequence[Detector],
    model: DynamicModel,
    records: tuple[Recording, Recording],
    uncertainty: ParameterUncertainty,
    settings: AnalysisSettings,
    collisions: Sequence[Collision],
    *,
    deadline: float,
) -> DetectorComparison:
    """Run every detector on the same records and χ*, and compare them (module docstring).

    Each detector's paired run is reduced to its rows as soon as it is made, so that only one
    detector's residuals and thresholds are held at a time.

    Parameters
    ----------
    detectors : sequence of Detector
        The direct residuals, then the observers.
    model : identification.DynamicModel
        The study's model (rigid, or elastic with its formulations among the detectors).
    records : tuple of Recording
        (collision-free, collision) records of the scenario's trajectory.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    settings : AnalysisSettings
        The study's analysis settings.
    collisions : sequence of Collision
        The scenario's collisions, as scheduled on the collision record.
    deadline : float
        The detection deadline (s) of ``min_detectable_by_deadline``.

    Returns
    -------
    DetectorComparison
    """
    timepts = np.asarray(records[1].timepts)
    skip = settings.settle_samples
    rows = []
    for detector in detectors:
        run = paired_run(detector, model, records, uncertainty, settings)
        rows += comparison_rows(run, timepts, collisions, skip, deadline=deadline)
        del run  # its arrays go before the next detector's are made
    return comparison_of(rows, detectors)


def comparison_of(rows: list[dict], detectors: Sequence[Detector]) -> DetectorComparison:
    """The comparison table and its verdicts from every detector's :func:`comparison_rows`.

    Parameters
    ----------
    rows : list of dict
        The rows of the direct residuals, then of the observers, on one scenario's records.
    detectors : sequence of Detector
        The detectors compared (the direct ones are the verdicts' reference).

    Returns
    -------
    DetectorComparison
    """
    table = pd.DataFrame(rows)
    direct = tuple(d.label for d in detectors if d.family == "direct")
    verdicts = comparison_verdicts(table, direct)
    return DetectorComparison(table=table, verdicts=verdicts)


SWEEPS = {
    "kappa": "encoder resolution κ = {:.3g} rad",
    "speed": "trajectory speed ×{:g} (f0 times this)",
}
"""Setting swept → how a verdict names its value."""

Simulate = Callable[[SimulationSettings, Sequence[Collision]], Recording]


@dataclass(frozen=True)
class SweptScenario:
    """The scenario's records at one swept value (:func:`swept_scenarios`).

    Parameters
    ----------
    setting : str
        ``"kappa"`` or ``"speed"``.
    value : float
        The swept value.
    simulation : SimulationSettings
        The study's simulation settings with that value.
    settings : AnalysisSettings
        The study's analysis settings at that κ.
    records : tuple of Recording
        (collision-free, collision) records at that value.
    """

    setting: str
    value: float
    simulation: SimulationSettings
    settings: AnalysisSettings
    records: tuple[Recording, Recording]


def swept_simulations(
    sweeps: dict[str, Sequence[float]], simulation: SimulationSettings
) -> list[tuple[str, float, SimulationSettings]]:
    """The simulation settings of each swept value, one setting changed at a time.

    A value equal to the study's own is skipped (its comparison is the study's own).

    Parameters
    ----------
    sweeps : dict
        ``"kappa"`` and ``"speed"`` → the values to run (``observer_kappas``,
        ``observer_speeds``).
    simulation : SimulationSettings
        The study's own simulation settings.

    Returns
    -------
    list of (str, float, SimulationSettings)
        The setting, its value and the settings with it, in the order of :data:`SWEEPS`, then
        of the values.
    """
    return [
        (setting, float(value), replace(simulation, **{setting: float(value)}))
        for setting in SWEEPS
        for value in sweeps[setting]
        if float(value) != getattr(simulation, setting)
    ]


def swept_scenarios(
    simulate: Simulate,
    sweeps: dict[str, Sequence[float]],
    simulation: SimulationSettings,
    settings: AnalysisSettings,
    collisions: Sequence[Collision],
) -> list[SweptScenario]:
    """The scenario co-simulated at each swept value (:func:`swept_simulations`).

    Parameters
    ----------
    simulate : callable
        ``simulate(simulation, collisions)`` co-simulates the scenario's trajectory (the closed
        loop feeds back the quantized encoder, so κ changes the motion too).
    sweeps : dict
        ``"kappa"`` and ``"speed"`` → the values to run.
    simulation : SimulationSettings
        The study's own simulation settings.
    settings : AnalysisSettings
        The study's own analysis settings.
    collisions : sequence of Collision
        The scenario's collisions.

    Returns
    -------
    list of SweptScenario
        In the order of :func:`swept_simulations`; each co-simulated collision-free, then with
        the collisions.
    """
    scenarios = []
    for setting, value, swept in swept_simulations(sweeps, simulation):
        records = (simulate(swept, ()), simulate(swept, collisions))
        swept_settings = replace(settings, kappa=swept.kappa)
        scenarios.append(SweptScenario(setting, value, swept, swept_settings, records))
    return scenarios


def sweep_tables(
    scenarios: Sequence[SweptScenario], rows: Sequence[list[dict]]
) -> tuple[list[pd.DataFrame], tuple[str, ...]]:
    """The comparison tables of the swept values, and a verdict per value.

    Parameters
    ----------
    scenarios : sequence of SweptScenario
        :func:`swept_scenarios`.
    rows : sequence of list of dict
        Each scenario's :func:`comparison_rows` of every detector, in the same order (a swept
        value's verdict is its own, so the full verdicts of :func:`comparison_of` are not made).

    Returns
    -------
    tables : list of pandas.DataFrame
        One comparison table per swept value, with ``kappa``, ``speed`` and ``sweep`` columns.
    verdicts : tuple of str
        Per swept value, which detector has the lowest minimum detectable amplitude on how many
        axes.
    """
    tables, verdicts = [], []
    for scenario, scenario_rows in zip(scenarios, rows, strict=True):
        swept = scenario.simulation
        table = pd.DataFrame(scenario_rows).assign(kappa=swept.kappa, speed=swept.speed)
        tables.append(table.assign(sweep=scenario.setting))
        verdicts.append(setting_verdict(SWEEPS[scenario.setting].format(scenario.value), table))
    return tables, tuple(verdicts)
