"""The paper's study (Section IV): the campaign [T_i, U_j, D_k], the collision scenario and the
Monte Carlo coverage of the envelopes.

For each trajectory the plant FMU is co-simulated once without collision (the residual does not
act on the plant, so every U and D is evaluated on the same signals) and, for the collision
scenario, once with the paper's 1 N·m collisions on each axis in turn. Each U-configuration is
drawn once (one δχ kept for every simulation of that configuration, paper-notes).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from filters.errors import ConfigError
from identification import DynamicModel, load_robot
from workbench.detection.coverage import coverage_rows
from workbench.detection.momentum import MomentumObserver
from workbench.detection.verdicts import detect, paper_collisions, static_thresholds
from workbench.simulation.recording import ClosedLoopResult, save_frame
from workbench.simulation.sensors import ExternalTorque
from workbench.study.config import StudyConfig
from workbench.study.configuration import (
    BLAS_THREADS,
    ConfigurationRun,
    analyse,
    detector_name,
    plant_of,
    simulate_trajectory,
    summary_rows,
    uncertainties_of,
)
from workbench.study.findings import qualitative_findings
from workbench.study.observer import (
    comparison,
    comparison_sweeps,
    observer_coverage,
    observer_runs,
)
from workbench.study.verdicts import favourable_verdicts, static_verdicts

logger = logging.getLogger(__name__)

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class StudyResult:
    """Tables of the study (see :func:`run_study`).

    Attributes
    ----------
    summary : pandas.DataFrame
        Per configuration and axis: maxima of the envelopes and of the actual errors, ε, and the
        counts of samples where an error left its envelope.
    collision : pandas.DataFrame
        Per detector and collision: threshold, detected, delay, false alarms, minimum detectable
        amplitude (adaptive and static); the direct residual with the scenario's filter, then
        each observer gain.
    coverage : pandas.DataFrame
        Monte Carlo coverage of the envelopes against the nominal rate.
    findings : tuple of str
        The paper's qualitative findings, checked on these results.
    runs : tuple of ConfigurationRun
        The campaign's runs: the direct residual's, then the observer's (``detector`` =
        ``observer-K30`` …), with the collision run last.
    records : dict
        Trajectory label → co-simulated signals (collision run under ``"<T>_collision"``).
    config : StudyConfig
        What produced it.
    comparison : pandas.DataFrame or None
        Direct residual versus momentum observer on the collision scenario, per detector and
        axis, at the study's κ and speed and each ``observer_kappas`` and ``observer_speeds``
        (None when no observer gain is configured).
    """

    summary: pd.DataFrame
    collision: pd.DataFrame
    coverage: pd.DataFrame
    findings: tuple[str, ...]
    runs: tuple[ConfigurationRun, ...]
    records: dict[str, ClosedLoopResult]
    config: StudyConfig
    comparison: pd.DataFrame | None = None

    @property
    def scenario_collision(self) -> pd.DataFrame:
        """The collision rows of the scenario's own detector (the direct residual with the
        scenario's filter), one per collision."""
        return self.collision[self.collision["detector"] == scenario_detector(self.config)]

    def save(self, out_dir: str | Path) -> Path:
        """Write ``summary.csv``, ``collision.csv``, ``coverage.csv``, ``findings.txt`` and the
        signal tables as Parquet (``signals/``), each file atomically."""
        out = Path(out_dir)
        save_frame(self.summary, out / "summary.csv")
        save_frame(self.collision, out / "collision.csv")
        save_frame(self.coverage, out / "coverage.csv")
        if self.comparison is not None:
            save_frame(self.comparison, out / "comparison.csv")
        findings = pd.DataFrame({"finding": list(self.findings)})
        save_frame(findings, out / "findings.csv")
        for label, record in self.records.items():
            record.save(out / "signals" / f"record_{label}.parquet")
        for run in self.runs:
            save_frame(run.signals(), out / "signals" / f"residual_{run.label}.parquet")
        return out


def _scenario_collisions(config: StudyConfig, n: int):
    """The collision scenario's torques, refused when the last one ends after the run."""
    scenario = config.collision
    collisions = paper_collisions(
        n,
        amplitude=scenario.amplitude,
        duration=scenario.duration,
        first=scenario.first,
        spacing=scenario.spacing,
    )
    last_end = max(c.start + c.duration for c in collisions)
    if last_end > config.duration:
        raise ConfigError(
            f"{config.source}: study.collision: the last collision ends at {last_end:g} s, after "
            f"the {config.duration:g} s of the run (study.duration)"
        )
    return collisions


def _head_to_head(plant, model, config, records, collision_run, collisions, filters, scheme):
    """The detector comparison at the study's κ and speed, then at each ``observer_kappas`` and
    ``observer_speeds``: the table (with ``kappa`` and ``speed`` columns), the verdicts, and the
    collision-table rows of each observer gain."""
    fmu, mapping = plant
    scenario = config.collision
    parameters = collision_run.run.parameters
    main = comparison(
        model,
        records[scenario.trajectory],
        collision_run.record,
        parameters,
        config,
        collisions,
        filters,
        scheme,
    )

    def simulate(swept_config, scheduled):
        external = [ExternalTorque(c.axis, c.amplitude, c.start, c.duration) for c in scheduled]
        return simulate_trajectory(
            fmu, model, swept_config, scenario.trajectory, external, mapping=mapping
        )

    swept, sweep_verdicts = comparison_sweeps(
        simulate, model, config, parameters, collisions, filters, scheme
    )
    main_table = main.table.assign(kappa=config.kappa, speed=config.speed, sweep="none")
    table = pd.concat([main_table, *swept], ignore_index=True)
    observer_collisions = [
        collision_rows(
            run.detector,
            collision_run.record.timepts,
            (run.collision_residual, run.collision_threshold),
            run.free_residual,
            collisions,
            skip=round(config.settle_time / config.ts),
            gain=run.gain,
        )
        for run in main.runs
        if run.detector != scenario_detector(config)
    ]
    return table, (*main.verdicts, *sweep_verdicts), observer_collisions


def run_study(
    config: StudyConfig | None = None, *, progress: Progress | None = None
) -> StudyResult:
    """Run the paper's study: campaign, collision scenario, Monte Carlo coverage.

    Parameters
    ----------
    config : StudyConfig, optional
        Default: the paper's study on the default robot.
    progress : callable, optional
        ``progress(stage, done, total)`` after each step of the study.

    Notes
    -----
    Computed on :data:`workbench.study.configuration.BLAS_THREADS` BLAS threads, as campaign runs
    are, so that the study and a campaign with the same inputs give the same rows to the last bit.
    """
    with threadpool_limits(limits=BLAS_THREADS):
        return _run_study(config or StudyConfig(), progress)


def _run_study(config: StudyConfig, progress: Progress | None) -> StudyResult:
    robot = load_robot(config.robot)
    model = DynamicModel(robot, elastic=config.model == "elastic")
    filters = config.filters()
    uncertainties = uncertainties_of(config, model)
    scenario = config.collision
    collisions = _scenario_collisions(config, robot.n)
    skip = round(config.settle_time / config.ts)
    combos = [
        (t, u, d, f)
        for t in config.trajectories
        for u in uncertainties
        for d in filters
        for f in config.residual_formulations()
    ]
    total = len(config.trajectories) + len(combos) + 3
    done = 0

    def step(stage):
        nonlocal done
        done += 1
        if progress is not None:
            progress(stage, done, total)

    fmu, mapping = plant_of(config, robot, model)
    records = {}
    for trajectory in config.trajectories:
        records[trajectory] = simulate_trajectory(fmu, model, config, trajectory, mapping=mapping)
        step(f"co-simulation {trajectory}")
    runs = []
    for t, u, d, f in combos:
        runs.append(analyse(model, records[t], uncertainties[u], filters[d], config, (t, u, d), f))
        step(f"analysis {runs[-1].label}")
    observing = bool(config.observer_gains)
    scheme_name = scenario.differentiation
    scheme = filters.get(scheme_name) or config.filter_named(scheme_name)
    observed = []
    if observing:
        observed = observer_runs(
            model,
            {t: records[t] for t in config.trajectories},
            uncertainties,
            scheme,
            scheme_name,
            config,
            skip,
        )
    summary = pd.DataFrame([row for run in (*runs, *observed) for row in summary_rows(run, skip)])
    collision_run, collision_table = _collision_study(
        (fmu, mapping), model, config, records, uncertainties, filters, collisions, skip
    )
    records[f"{scenario.trajectory}_collision"] = collision_run.record
    head_to_head = None
    if observing:
        head_to_head = _head_to_head(
            (fmu, mapping), model, config, records, collision_run, collisions, filters, scheme
        )
        collision_table = pd.concat([collision_table, *head_to_head[2]], ignore_index=True)
    step("collision scenario")
    coverage = pd.DataFrame(
        [
            {"detector": detector_name(run), **row}
            for run in runs
            for row in coverage_rows(model, records[run.trajectory], run, config, skip=skip)
        ]
        + observer_coverage(model, records, observed, scheme, config, skip)
    )
    step("Monte Carlo coverage")
    findings = qualitative_findings(summary[summary["detector"].str.startswith("direct")])
    if head_to_head is not None:
        findings = (
            *findings,
            *head_to_head[1],
            *favourable_verdicts(summary),
            *static_verdicts(collision_table),
        )
    step("findings")
    return StudyResult(
        summary=summary,
        collision=collision_table,
        coverage=coverage,
        findings=findings,
        runs=(*runs, *observed, collision_run.run),
        records=records,
        config=config,
        comparison=None if head_to_head is None else head_to_head[0],
    )


@dataclass(frozen=True)
class _CollisionRun:
    record: ClosedLoopResult
    run: ConfigurationRun


def _collision_study(plant, model, config, records, uncertainties, filters, collisions, skip):
    scenario = config.collision
    fmu, mapping = plant
    external = [ExternalTorque(c.axis, c.amplitude, c.start, c.duration) for c in collisions]
    record = simulate_trajectory(fmu, model, config, scenario.trajectory, external, mapping=mapping)
    if scenario.trajectory not in records:
        records[scenario.trajectory] = simulate_trajectory(
            fmu, model, config, scenario.trajectory, mapping=mapping
        )
    uncertainty = (
        uncertainties.get(scenario.uncertainty)
        or uncertainties_of(replace(config, uncertainties=(scenario.uncertainty,)), model)[
            scenario.uncertainty
        ]
    )
    scheme = filters.get(scenario.differentiation) or config.filter_named(scenario.differentiation)
    labels = (f"{scenario.trajectory}-collision", scenario.uncertainty, scenario.differentiation)
    formulation = config.residual_formulations()[0]
    run = analyse(model, record, uncertainty, scheme, config, labels, formulation)
    free = analyse(
        model, records[scenario.trajectory], uncertainty, scheme, config, labels, formulation
    )
    table = collision_rows(
        scenario_detector(config),
        record.timepts,
        (run.analysis.residual, run.envelopes.threshold()),
        free.analysis.residual,
        collisions,
        skip=skip,
    )
    return _CollisionRun(record, run), table


def scenario_detector(config: StudyConfig) -> str:
    """The label of the collision scenario's direct residual: ``direct-D1`` (rigid) or
    ``direct-fl1-D1`` (elastic, the config's first formulation), as in the comparison."""
    scheme = config.collision.differentiation
    if config.model == "elastic":
        return f"direct-{config.residual_formulations()[0]}-{scheme}"
    return f"direct-{scheme}"


def collision_rows(
    detector, timepts, hit, free_residual, collisions, *, skip, gain=None
) -> pd.DataFrame:
    """The collision table of one detector: its adaptive verdict and, beside it, the best static
    threshold (from its collision-free residual) with its own verdict.

    Parameters
    ----------
    detector : str
        The ``detector`` column (``direct-D1``, ``observer-K30`` …).
    timepts : numpy.ndarray
        (N,) time of the collision record (s).
    hit : tuple of numpy.ndarray
        (residual, adaptive threshold), each (N, n), on the collision record.
    free_residual : numpy.ndarray
        (M, n) the same detector's residual on the collision-free record.
    collisions : sequence of Collision
    skip : int
        Samples of the initial transient left out.
    gain : float, optional
        K_O of an observer: its minimum detectable amplitudes (adaptive and static) are the
        thresholds over the lag's reach by the collision's end, h/(1 − e^{−K_O d})
        (:meth:`workbench.detection.momentum.MomentumObserver.step_fraction`).
    """
    residual, threshold = hit
    static = static_thresholds(free_residual, skip=skip)
    verdict = detect(timepts, residual, threshold, collisions, static=static, skip=skip)
    table = verdict.to_frame()
    table["detector"] = detector
    if gain is not None:
        reach = MomentumObserver(gain).step_fraction(np.array([c.duration for c in collisions]))
        for column in ("min_detectable", "static_min_detectable"):
            table[column] = table[column] / reach
    table["static_to_adaptive"] = table["static_min_detectable"] / table["min_detectable"]
    static_verdict = detect(timepts, residual, static, collisions, skip=skip)
    table["static_detected"] = static_verdict.table["detected"].to_numpy()
    table["static_false_alarms"] = static_verdict.table["false_alarms"].to_numpy()
    return table
