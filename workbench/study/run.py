"""The paper's study (Section IV): the campaign [T_i, U_j, D_k], the collision scenario and the
Monte Carlo coverage of the envelopes.

For each trajectory the plant FMU is co-simulated once without collision (the residual does not
act on the plant, so every U and D is evaluated on the same signals) and, for the collision
scenario, once with the paper's 1 N·m collisions on each axis in turn. Each U-configuration is
drawn once (one δχ kept for every simulation of that configuration, paper-notes).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import pandas as pd

from filters.errors import ConfigError, ModelKindError
from identification import DynamicModel, Robot, load_robot
from identification.defaults import collision_amplitudes
from workbench.blas import fixed_blas_threads
from workbench.detection.momentum import momentum_model
from workbench.detection.runs import DetectorRun, run_detector
from workbench.detection.verdicts import Collision, paper_collisions
from workbench.simulation.recording import ClosedLoopResult
from workbench.simulation.runs import plant_for, simulate_trajectory
from workbench.simulation.sensors import ExternalTorque
from workbench.study.analysis_pool import analysed_in_order, analysis_threads
from workbench.study.collision import HeadToHead, Scenario, collision_rows, head_to_head
from workbench.study.comparison import FreeRun, PairedRun, swept_simulations
from workbench.study.config import StudyConfig
from workbench.study.configuration import (
    direct_detector,
    kalman_detectors,
    observer_detectors,
    summary_rows,
    uncertainties_of,
    uncertainty_named,
)
from workbench.study.cosimulations import Cosimulations
from workbench.study.detector_fmu import detector_fmu_agreement, with_detector_fmu
from workbench.study.findings import qualitative_findings
from workbench.study.kalman_verdicts import comparison_lines, consistency_lines
from workbench.study.result import StudyResult
from workbench.study.sizing import check_study_size
from workbench.study.verdicts import favourable_verdicts, static_verdicts

logger = logging.getLogger(__name__)

Progress = Callable[[str, int, int], None]


def scenario_collisions(config: StudyConfig, robot: Robot) -> list[Collision]:
    """The collision scenario's torques on the robot's axes.

    Parameters
    ----------
    config : StudyConfig
        Its ``[study.collision]`` table and ``duration``.
    robot : identification.Robot
        The robot: its axes, and its torque limits for the default amplitudes
        (:func:`identification.defaults.collision_amplitudes`: 1 N·m, or 2 % of ``tau_max``
        when smaller) where ``amplitude`` is not given.

    Returns
    -------
    list of Collision

    Raises
    ------
    ConfigError
        The last collision ends after ``study.duration``.
    """
    scenario = config.collision
    amplitudes = (
        collision_amplitudes(robot)
        if scenario.amplitude is None
        else [scenario.amplitude] * robot.n
    )
    collisions = [
        replace(collision, amplitude=float(amplitude))
        for collision, amplitude in zip(
            paper_collisions(
                robot.n,
                duration=scenario.duration,
                first=scenario.first,
                spacing=scenario.spacing,
            ),
            amplitudes,
            strict=True,
        )
    ]
    last_end = max(c.start + c.duration for c in collisions)
    if last_end > config.duration:
        raise ConfigError(
            f"{config.source}: study.collision: the last collision ends at {last_end:g} s, after "
            f"the {config.duration:g} s of the run (study.duration)"
        )
    return collisions


def robot_of(config: StudyConfig) -> Robot:
    """The study's robot, a load error naming the configuration and its ``robot`` key.

    Parameters
    ----------
    config : StudyConfig
        Its ``robot`` and ``source``.

    Returns
    -------
    identification.Robot

    Raises
    ------
    ConfigError
        The robot file or name is refused.
    """
    try:
        return load_robot(config.robot, tip=config.tip or None)
    except ConfigError as error:
        key = f"study.robot = {config.robot!r}" + (
            f", study.tip = {config.tip!r}" * bool(config.tip)
        )
        raise ConfigError(f"{config.source}: {key}: {error}") from error


def model_of(config: StudyConfig, robot: Robot) -> DynamicModel:
    """The study's dynamic model of ``robot``, rigid or elastic as ``study.model`` says.

    Parameters
    ----------
    config : StudyConfig
        Its ``model`` and ``source``.
    robot : identification.Robot
        The robot.

    Returns
    -------
    identification.DynamicModel

    Raises
    ------
    ConfigError
        An elastic model of a robot without elastic data.
    """
    try:
        return DynamicModel(robot, elastic=config.model == "elastic")
    except (ConfigError, ModelKindError) as error:
        raise ConfigError(f"{config.source}: study.model = {config.model!r}: {error}") from error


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

    Returns
    -------
    StudyResult

    Notes
    -----
    Computed on :data:`workbench.blas.BLAS_THREADS` BLAS threads, as campaign
    runs are, so that the study and a campaign with the same inputs give the same rows to the
    last bit.
    """
    with fixed_blas_threads():
        return _Study(config or StudyConfig(), progress).run()


def cosimulations_alone(config: StudyConfig | None = None) -> float:
    """Wall time of the study's co-simulations, made one after another with nothing beside them.

    The yardstick of ``workbench bench envelopes``: the study itself makes them beside its
    analyses.

    Parameters
    ----------
    config : StudyConfig, optional
        Default: the paper's study on the default robot.

    Returns
    -------
    float
        Seconds, every co-simulation of :meth:`_Study.cosimulation_keys` summed.
    """
    study = _Study(config or StudyConfig(), None)
    study.cosimulations.close()  # nothing ahead: each co-simulation alone, in this thread
    seconds = 0.0
    for key in study.cosimulation_keys():
        start = time.perf_counter()
        study.cosimulate(key)
        seconds += time.perf_counter() - start
    return seconds


class _Study:
    """One run of the study: its model, settings, records and progress counter."""

    def __init__(self, config: StudyConfig, progress: Progress | None):
        self.config = config
        self.progress = progress
        robot = robot_of(config)
        self.model = model_of(config, robot)
        check_study_size(config, n=robot.n, n_b=self.model.n_b)
        self.settings = config.analysis()
        self.simulation = config.simulation()
        self.filters = config.filters()
        self.uncertainties = uncertainties_of(config, self.model)
        self.collisions = scenario_collisions(config, robot)
        self.plant = plant_for(robot, self.model, fmu=config.fmu, variables=config.map)
        # The collision scenario's filter (name, filter) gives the observers their velocities.
        name = config.collision.differentiation
        self.scheme = (name, self.filters.get(name) or config.filter_named(name))
        observers = [config.observer(gain) for gain in config.observer_gains]
        self.observers = observer_detectors(
            observers, self.scheme[1], name, elastic=self.model.elastic
        )
        self.scenario_detector = direct_detector(
            self.scheme[1], name, config.residual_formulations()[0]
        )
        self.observers += kalman_detectors(
            [config.kalman(q) for q in config.kalman_intensities], self.scheme[1], name,
            elastic=self.model.elastic,
        )  # fmt: skip
        self.records: dict[str, ClosedLoopResult] = {}
        self.records_lock = threading.Lock()
        self.announced: set[str] = set()
        self.failed: dict[str, Exception] = {}
        self.samples = round(self.simulation.duration / self.simulation.ts)
        # Ahead where the analyses share threads. A detector FMU stepped in the collision run's
        # loop runs a second plant instance: not beside the co-simulation thread's (an external
        # FMU may hold state per process).
        threads = analysis_threads(self.model, 2, self.samples)
        ahead = threads > 1 and not config.detector_fmu
        self.cosimulations = Cosimulations(self.cosimulate, ahead=ahead)
        self.done = 0
        self.detector_fmu_signals: pd.DataFrame | None = None
        self.detector_fmu_table: pd.DataFrame | None = None
        self.summary_rows: list[dict] = []
        self.coverage_rows: list[dict] = []
        self.free_runs: dict[str, FreeRun] = {}  # the scenario's record and χ*, by detector
        self.total = 0

    def step(self, stage: str) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(stage, self.done, self.total)

    def simulate(
        self, trajectory: str, collisions=(), simulation=None, monitor=None
    ) -> ClosedLoopResult:
        """``trajectory`` with these collisions (at the study's settings), co-simulated ahead
        (:meth:`cosimulation_keys`) or now."""
        key = (trajectory, tuple(collisions), simulation or self.simulation, monitor)
        return self.cosimulations.record(key)

    def cosimulate(self, key: tuple) -> ClosedLoopResult:
        """Co-simulate one key of :meth:`simulate`."""
        trajectory, collisions, simulation, monitor = key
        fmu, mapping = self.plant
        external = [ExternalTorque(c.axis, c.amplitude, c.start, c.duration) for c in collisions]
        return simulate_trajectory(
            fmu, self.model, trajectory, simulation, external, mapping=mapping, monitor=monitor
        )

    def cosimulation_keys(self) -> list[tuple]:
        """Every co-simulation of the study, in the order it asks for them: each trajectory's,
        the collision scenario's (its trajectory's own too when the study does not list it) and
        each swept value's, collision-free then with the collisions. A collision scenario
        with a detector FMU in its loop is left out: it is co-simulated as the FMU steps."""
        config, no_collision = self.config, ()
        trajectory, collisions = config.collision.trajectory, tuple(self.collisions)
        keys = [(name, no_collision, self.simulation, None) for name in config.trajectories]
        if not config.detector_fmu:
            keys.append((trajectory, collisions, self.simulation, None))
        if trajectory not in config.trajectories:
            keys.append((trajectory, no_collision, self.simulation, None))
        if self.observers:
            for _, _, swept in swept_simulations(self.sweeps, self.simulation):
                keys += [
                    (trajectory, no_collision, swept, None),
                    (trajectory, collisions, swept, None),
                ]
        return keys

    def run(self) -> StudyResult:
        try:
            return self._run()
        finally:
            self.cosimulations.close()

    def _run(self) -> StudyResult:
        config = self.config
        combos = [
            (t, u, direct_detector(self.filters[d], d, f))
            for t in config.trajectories
            for u in self.uncertainties
            for d in self.filters
            for f in config.residual_formulations()
        ]
        observed_runs = len(config.trajectories) * len(self.uncertainties) * len(self.observers)
        runs_in_all = len(combos) + observed_runs
        swept = len(swept_simulations(self.sweeps, self.simulation)) if self.observers else 0
        # co-simulations, analyses, the collision scenario and its sweeps' two co-simulations
        # each (with observers; a value equal to the study's own is not run), a coverage per
        # run, the findings
        self.total = len(config.trajectories) + 2 * runs_in_all + 2 + 2 * swept
        # Every co-simulation ahead; the analyses of a trajectory start once its record is there,
        # beside the co-simulations of the next trajectories (:meth:`recorded`).
        self.cosimulations.ahead(self.cosimulation_keys())
        if not self.cosimulations.running_ahead:  # each record made in turn, in this thread
            for trajectory in config.trajectories:
                self.recorded(trajectory)
        else:
            self.prepare()
        runs = self.analysed([(detector, t, u, None) for t, u, detector in combos])
        direct_rows = list(self.summary_rows)
        observed, collided = self.beside(self.observer_runs, self.collision_study)
        collision_run, collision_table, scenario_run = collided

        def tables_and_findings() -> tuple[pd.DataFrame, pd.DataFrame, dict[str, tuple]]:
            """The summary and coverage tables and what they find, beside the head to head
            (which needs nothing of them)."""
            summary, coverage = pd.DataFrame(self.summary_rows), pd.DataFrame(self.coverage_rows)
            found = {"direct": qualitative_findings(pd.DataFrame(direct_rows))}
            if self.observers:
                found |= {
                    "favourable": favourable_verdicts(summary),
                    "consistency": consistency_lines(coverage),
                }
            return summary, coverage, found

        compared = None
        if self.observers:
            compared, (summary, coverage, found) = self.beside(
                lambda: self.head_to_head(collision_run, scenario_run), tables_and_findings
            )
            collision_table = pd.concat(
                [collision_table, *compared.collision_rows], ignore_index=True
            )
        else:
            summary, coverage, found = tables_and_findings()
        self.step("collision scenario")
        findings = found["direct"]
        if compared is not None:
            findings = (
                *findings,
                *compared.verdicts,
                *found["favourable"],
                *static_verdicts(collision_table),
                *comparison_lines(compared.table),
                *found["consistency"],
            )
        self.step("findings")
        return StudyResult(
            summary=summary,
            collision=collision_table,
            coverage=coverage,
            findings=findings,
            runs=(*runs, *observed),
            collision_run=collision_run,
            records=self.records,
            config=config,
            head_to_head=compared,
            plant=Path(self.plant[0]),
            robot=self.model.robot,
            cosimulation_seconds=self.cosimulations.seconds,
            detector_fmu=self.detector_fmu_signals,
            detector_fmu_table=self.detector_fmu_table,
        )

    def prepare(self) -> None:
        """The model's compiled functions (and the momentum model's, with observers) built or
        loaded from the cache now, in this thread, while the first record is co-simulated
        (about 0.15 s for tx40 from a warm cache): the first analyses then start on it at
        once instead of loading them one after another."""
        self.model.compile()
        if self.observers:
            momentum_model(self.model).compile()

    @property
    def sweeps(self) -> dict[str, tuple[float, ...]]:
        """The head to head's swept values, by setting."""
        return {"kappa": self.config.observer_kappas, "speed": self.config.observer_speeds}

    @property
    def skip(self) -> int:
        return self.settings.settle_samples

    def observer_runs(self) -> list[DetectorRun]:
        """Every observer and Kalman detector on every trajectory and uncertainty, each
        trajectory's motion bounds shared by its runs, and the runs of one trajectory and χ*
        made one after another on one thread (they share the momentum terms of its estimated
        states, and of its true motion for their Monte Carlo; a key per trajectory alone would
        leave a core idle behind the last of an odd number of trajectories)."""
        observers, jobs = self.observers, []
        for trajectory in self.config.trajectories if observers else ():
            record = self.records[trajectory]
            bounds = observers[0].bounds(self.model, record, self.settings)
            for name in self.uncertainties:
                jobs += [(observer, trajectory, name, bounds) for observer in observers]
        # T1-U1 beside T2-U1, then T1-U2 beside T2-U2: a trajectory's true motion (the same
        # for every χ*) evaluated for its first χ*, found by the next rather than made twice.
        trajectories, names = list(self.config.trajectories), list(self.uncertainties)
        return self.analysed(
            jobs,
            together=lambda job: job[1:3],
            start=lambda key: (names.index(key[1]), trajectories.index(key[0])),
        )

    def beside(self, main: Callable, side: Callable) -> tuple:
        """``main()`` and ``side()``, the side on a thread of its own where the co-simulations
        run ahead (the collision scenario's runs beside the observer runs, the tables' findings
        beside the head to head: they need nothing of each other, and both cores stay busy
        where the pool's last runs or one thread's pandas would leave one idle)."""
        if not self.cosimulations.running_ahead:
            return main(), side()
        with ThreadPoolExecutor(1, thread_name_prefix="beside") as pool:
            later = pool.submit(side)
            try:
                first = main()
            except BaseException as error:  # the side's own error, if any, is not lost
                if (also := later.exception()) is not None and also is not error:
                    error.add_note(f"meanwhile, beside it: {type(also).__name__}: {also}")
                raise
            return first, later.result()

    def recorded(self, trajectory: str) -> ClosedLoopResult:
        """The collision-free record of ``trajectory``, waited for on its first use (from any
        of the analysis threads)."""
        record = self.records.get(trajectory)
        if record is None:
            with self.records_lock:
                if trajectory in self.failed:  # the first caller's error, not a second attempt
                    raise self.failed[trajectory]
                if trajectory not in self.records:
                    try:
                        self.records[trajectory] = self.simulate(trajectory)
                    except Exception as error:
                        self.failed[trajectory] = error
                        raise
                record = self.records[trajectory]
        return record

    def announce(self, trajectory: str) -> None:
        """The progress step of ``trajectory``'s co-simulation, once, before its first analysis
        (in the calling thread, as every step)."""
        if trajectory not in self.announced:
            self.announced.add(trajectory)
            self.step(f"co-simulation {trajectory}")

    def analysed(
        self, jobs: list, together: Callable | None = None, start: Callable | None = None
    ) -> list[DetectorRun]:
        """Every job ``(detector, trajectory, uncertainty, bounds)`` made and reduced on the
        analysis pool (:meth:`made`; jobs with the same ``together(job)`` on one thread), its
        rows kept in the jobs' order, two steps each."""
        runs = []
        # closed on any error here: the pool's queued jobs are then cancelled, not left to run
        made = analysed_in_order(
            self.model, self.made, jobs, samples=self.samples, together=together, start=start
        )
        with contextlib.closing(made):
            for (_, trajectory, *_), result in zip(jobs, made, strict=True):
                run, summary, coverage, free = result
                self.announce(trajectory)
                self.step(f"analysis {run.label}")
                self.summary_rows += summary
                self.coverage_rows += coverage
                self.step(f"Monte Carlo coverage {run.label}")
                if free is not None:
                    self.free_runs[run.detector.label] = free
                runs.append(run)
        return runs

    def made(self, job: tuple) -> tuple[DetectorRun, list[dict], list[dict], FreeRun | None]:
        """One collision-free run, reduced to what the study keeps once its summary and
        coverage rows are made: the run narrowed (:meth:`DetectorRun.narrowed`), and, on the
        collision scenario's record and χ*, its :class:`FreeRun` for the collision and the
        comparison rows."""
        detector, trajectory, name, bounds = job
        record = self.recorded(trajectory)
        run = run_detector(
            detector, self.model, record, self.uncertainties[name], self.settings,
            labels=(trajectory, name), bounds=bounds,
        )  # fmt: skip
        summary = summary_rows(run, self.skip)
        coverage = run.detector.coverage(self.model, record, run, self.settings)
        scenario, free = self.config.collision, None
        if (trajectory, name) == (scenario.trajectory, scenario.uncertainty):
            free = FreeRun.of(run.analysis.residual, run.envelopes.threshold(), self.skip)
        return run.narrowed(record), summary, coverage, free

    def collision_study(self) -> tuple[DetectorRun, pd.DataFrame, PairedRun]:
        """The scenario's direct residual on the collision record, its collision rows against
        its own collision-free run (the study's own when it has it), and the two runs paired
        for the head to head."""
        scenario = self.config.collision
        persistence = 1
        if self.config.detector_fmu:
            record, self.detector_fmu_signals, persistence = with_detector_fmu(
                self.simulate, self.config, scenario.trajectory, self.collisions
            )
        else:
            record = self.simulate(scenario.trajectory, self.collisions)
        if scenario.trajectory not in self.records:
            self.records[scenario.trajectory] = self.simulate(scenario.trajectory)
        self.records[f"{scenario.trajectory}_collision"] = record
        uncertainty = self.scenario_uncertainty()
        detector = self.scenario_detector
        labels = (f"{scenario.trajectory}-collision", scenario.uncertainty)
        run = run_detector(detector, self.model, record, uncertainty, self.settings, labels=labels)
        free = self.free_runs.get(detector.label)
        if free is None:
            output = detector.run(self.model, self.records[scenario.trajectory], uncertainty,
                                  self.settings, with_truth=False)  # fmt: skip
            free = FreeRun.of(output.analysis.residual, output.envelopes.threshold(), self.skip)
            del output
        hit = (run.analysis.residual, run.envelopes.threshold())
        if self.detector_fmu_signals is not None:
            self.detector_fmu_table = detector_fmu_agreement(
                self.detector_fmu_signals, *hit, persistence, settle=self.skip
            )
        table = collision_rows(
            detector, record.timepts, hit, free, self.collisions, skip=self.skip,
            lag=run.output.lag,
        )  # fmt: skip
        paired = PairedRun(detector, free, *hit, run.output.lag)
        return run.narrowed(record, detection=True), table, paired

    def scenario_uncertainty(self):
        """χ* of the collision scenario (drawn anew when the study does not list it)."""
        name = self.config.collision.uncertainty
        return self.uncertainties.get(name) or uncertainty_named(self.config, self.model, name)

    def head_to_head(self, collision_run: DetectorRun, scenario_run: PairedRun) -> HeadToHead:
        """Every direct residual (each filter and formulation) and every observer compared on
        the collision scenario, at the study's settings and at each swept value (the study's
        own runs on the scenario's records reused)."""
        config = self.config
        trajectory = config.collision.trajectory
        direct = [
            direct_detector(scheme, name, formulation)
            for formulation in config.residual_formulations()
            for name, scheme in self.filters.items()
        ]
        scenario = Scenario(
            model=self.model,
            detectors=(*direct, *self.observers),
            scenario_run=scenario_run,
            free_runs=self.free_runs,
            records=(self.records[trajectory], self.records[f"{trajectory}_collision"]),
            uncertainty=collision_run.parameters,
            collisions=tuple(self.collisions),
        )

        def simulate(swept, collisions):
            record = self.simulate(trajectory, collisions, swept)
            what = "with collisions" if collisions else "collision-free"
            self.step(f"comparison: κ = {swept.kappa:.3g}, speed ×{swept.speed:g}, {what}")
            return record

        return head_to_head(
            scenario, self.settings, self.simulation,
            simulate=simulate,
            sweeps=self.sweeps,
            deadline=config.detection_deadline,
        )  # fmt: skip
