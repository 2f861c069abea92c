"""Executing one campaign run: co-simulate its trajectory, run its detectors, return its rows.

Each run is a pure function of its inputs and seed (:class:`workbench.campaign.spec.CampaignRun`),
computed on one BLAS thread like the study, so that a campaign run and the study with the same
inputs give the same rows to the last bit, and on one thread of the workbench's own
(:func:`identification.compiled.one_thread`): the executors run the runs in parallel.
"""

from __future__ import annotations

import functools
from pathlib import Path

from fmus import VariableMap
from identification import DynamicModel, Robot, load_robot
from identification.compiled import one_thread
from workbench.blas import fixed_blas_threads
from workbench.campaign.runs import CampaignRun, PlantSpec, RunRows
from workbench.detection.runs import run_detector
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.runs import plant_for, simulate_trajectory
from workbench.study.configuration import (
    direct_detector,
    draw_parameters,
    estimate_parameters,
    observer_detectors,
    summary_rows,
)


@functools.lru_cache(maxsize=8)
def robot_model(robot: str, model: str) -> tuple[Robot, DynamicModel]:
    """The robot and its dynamic model, built once per process on one BLAS thread.

    The cache is worker state that changes only the speed, never the results; the model is
    built on :data:`workbench.blas.BLAS_THREADS` threads.

    Parameters
    ----------
    robot : str
        Catalog name or robot file.
    model : {"rigid", "elastic"}
        Which dynamic model.

    Returns
    -------
    tuple
        (Robot, DynamicModel).
    """
    loaded = load_robot(robot)
    with fixed_blas_threads():
        return loaded, DynamicModel(loaded, elastic=model == "elastic")


def build_plant(plant: PlantSpec) -> tuple[Path, VariableMap | None]:
    """The plant's FMU file and variable map, built once (cached by content).

    Called on the machine that plans the campaign (:func:`workbench.simulation.runs.plant_for`).

    Parameters
    ----------
    plant : PlantSpec
        The robot and model, or an external FMU with its map.

    Returns
    -------
    tuple
        (FMU path, variable map or None).
    """
    robot, model = robot_model(plant.robot, plant.model)
    return plant_for(robot, model, fmu=plant.fmu, variables=plant.map)


def _parameters(run: CampaignRun, model: DynamicModel) -> ParameterUncertainty:
    if run.uncertainty is None:
        return estimate_parameters(run.settings.estimate, model, "estimate")
    return draw_parameters(run.uncertainty, model, run.seed)


def execute_run(run: CampaignRun, plants: dict[PlantSpec, tuple]) -> RunRows:
    """Co-simulate and analyse one run: its summary rows (and coverage rows if asked).

    Parameters
    ----------
    run : CampaignRun
        The run's inputs.
    plants : dict
        :class:`PlantSpec` → ``(fmu_path, variable_map)`` as from :func:`build_plant`.

    Returns
    -------
    RunRows
        Rows of :func:`workbench.study.configuration.summary_rows` (and of the detectors'
        coverage), each prefixed with :meth:`CampaignRun.inputs`.
    """
    _, model = robot_model(run.plant.robot, run.plant.model)
    try:
        with fixed_blas_threads(), one_thread():  # parallelism is across runs
            return _execute(run, model, plants[run.plant])
    finally:  # the model is kept for the worker's next runs; what it kept of this one is not
        model.forget_shared()


def _execute(run: CampaignRun, model: DynamicModel, plant) -> RunRows:
    fmu, mapping = plant
    settings = run.analysis()
    record = simulate_trajectory(fmu, model, run.trajectory, run.simulation(), mapping=mapping)
    labels = (run.trajectory, run.uncertainty_name)
    scheme = run.scheme()
    uncertainty = _parameters(run, model)
    direct = direct_detector(scheme, run.differentiation, run.formulation)
    results = [run_detector(direct, model, record, uncertainty, settings, labels=labels)]
    observers = observer_detectors(
        run.observers(), scheme, run.differentiation, elastic=model.elastic
    )
    if observers:
        bounds = observers[0].bounds(model, record, settings)
        results += [
            run_detector(o, model, record, uncertainty, settings, labels=labels, bounds=bounds)
            for o in observers
        ]
    inputs = run.inputs()
    skip = settings.settle_samples
    summary = [inputs | row for result in results for row in summary_rows(result, skip)]
    coverage = []
    if run.settings.coverage:
        coverage = [
            inputs | row
            for result in results
            for row in result.detector.coverage(model, record, result, settings)
        ]
    return RunRows(summary, coverage)
