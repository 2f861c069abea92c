"""Campaigns: a declarative list of independent runs of the study, each a pure function of its
inputs and seed.

A campaign file is a study file (its ``[study]`` table gives the shared settings: duration,
speed, ts, settle_time, bounds_from, monte_carlo_draws, filters_file, estimate, model, extra
U-configurations; the keys of the collision scenario and the comparison, :data:`STUDY_ONLY`, are
refused) with a ``[campaign]`` table whose axes are crossed into runs. Every key is optional; a
list axis left out takes the study's value::

    [campaign]
    robots = ["tx40"]                          # catalog names or robot files
    trajectories = ["T1", "T2"]
    uncertainties = ["U1", "U2"]               # study names (U1, U2, [study.uncertainty.*])
    percents = {start = 5, stop = 20, num = 4} # more U-configurations "U<p>pct": max %σ
    differentiations = ["D1", "D2"]
    formulations = ["fl1", "fl2"]              # elastic model only
    kappa = [5.99e-6, 1e-5]                    # encoder resolutions (rad), list or range
    k = [3.0]                                  # coverage factors, list or range
    seeds = {start = 0, count = 8}             # list or range
    coverage = false                           # also the Monte Carlo coverage rows
    observer_gains = []                        # K_O (1/s): momentum observers on each run's data
    executor = "local"                         # or "processes", "dask"
    scheduler = ""                             # a Dask scheduler address ("" = LocalCluster)
    workers = 0                                # processes / LocalCluster workers (0 = cores)
    [[campaign.fmu]]                           # external plant FMUs, each with its model
    path = "arm.fmu"
    map = "arm-map.toml"
    robot = "tx40"

Float ranges are ``{start, stop, num, spacing = "linear" | "log"}`` (both ends included), integer
ranges ``{start, count, step = 1}``. Each run's U-configuration is drawn with
``derived_seed(seed, name)``, as in :func:`workbench.study.run.run_study`: a campaign run and the
study with the same inputs give the same rows.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from threadpoolctl import threadpool_limits

from filters.errors import ConfigError
from identification import DynamicModel, load_robot
from workbench.detection.coverage import coverage_rows
from workbench.detection.uncertainty import (
    UConfiguration,
    derived_seed,
    draw_uncertainty,
    uncertainty_from_estimate,
)
from workbench.keys import REQUIRED, Field, load_toml, read_table
from workbench.study.comparison import observer_bounds
from workbench.study.config import TRAJECTORIES, BoundsSource, StudyConfig
from workbench.study.configuration import (
    BLAS_THREADS,
    analyse,
    detector_name,
    plant_of,
    simulate_trajectory,
    summary_rows,
)
from workbench.study.observer import observer_coverage_of, observer_run

ExecutorName = Literal["local", "processes", "dask"]
Formulation = Literal["rigid", "fl1", "fl2"]
AXIS = (list, dict)
CAMPAIGN_SCHEMA = {
    "robots": Field(list, None),
    "fmu": Field(list, []),
    "trajectories": Field(list, None, choices=tuple(TRAJECTORIES)),
    "uncertainties": Field(list, None),
    "percents": Field(AXIS, []),
    "differentiations": Field(list, None),
    "formulations": Field(list, None, choices=("fl1", "fl2")),
    "kappa": Field(AXIS, None),
    "k": Field(AXIS, None),
    "seeds": Field(AXIS, None),
    "coverage": Field(bool, False),
    "observer_gains": Field(list, []),
    "executor": Field(str, "local", choices=("local", "processes", "dask")),
    "scheduler": Field(str, ""),
    "workers": Field(int, 0, minimum=0),
}
FMU_SCHEMA = {"path": Field(str, REQUIRED), "map": Field(str, ""), "robot": Field(str, None)}
FLOAT_RANGE = {
    "start": Field(float, REQUIRED),
    "stop": Field(float, REQUIRED),
    "num": Field(int, REQUIRED, minimum=1),
    "spacing": Field(str, "linear", choices=("linear", "log")),
}
INT_RANGE = {
    "start": Field(int, 0),
    "count": Field(int, REQUIRED, minimum=1),
    "step": Field(int, 1, minimum=1),
}


@dataclass(frozen=True)
class PlantSpec:
    """Which plant a run drives: a robot's built-in FMU, or an external FMU with its map.

    Attributes
    ----------
    robot : str
        Catalog name or absolute path of a robot file (its model is the residual's model).
    model : {"rigid", "elastic"}
        Dynamic model of the robot.
    fmu, map : str
        Absolute paths of an external FMU and of its variable map ("" for the built-in plant).
    """

    robot: str
    model: Literal["rigid", "elastic"] = "rigid"
    fmu: str = ""
    map: str = ""

    @property
    def tag(self) -> str:
        """Short name for labels: the FMU's or robot file's stem, or the catalog name."""
        name = Path(self.fmu).stem if self.fmu else Path(self.robot).stem
        return name if self.model == "rigid" or name.endswith("elastic") else f"{name}-elastic"


@dataclass(frozen=True)
class RunSettings:
    """Settings shared by the runs of a campaign (see :class:`workbench.study.config.StudyConfig`;
    paths absolute)."""

    duration: float = 10.0
    speed: float = 1.0
    ts: float = 1e-3
    settle_time: float = 0.2
    bounds_from: BoundsSource = "estimated"
    monte_carlo_draws: int = 200
    filters_file: str = ""
    estimate: str = ""
    coverage: bool = False
    observer_gains: tuple[float, ...] = ()
    observer_form: str = "exact"


@dataclass(frozen=True)
class CampaignRun:
    """One independent run: a plant, a trajectory, a parameter draw, a filter; the direct
    residual and, on the same record and χ*, the momentum observer with each of the settings'
    ``observer_gains`` (velocities from the run's filter).

    Attributes
    ----------
    plant : PlantSpec
    trajectory : str
        ``"T1"`` or ``"T2"``.
    uncertainty : UConfiguration or None
        The U-configuration drawn with ``derived_seed(seed, name)``; None for the estimate.
    differentiation : str
        Built-in scheme or a filter of the settings' filters_file.
    formulation : str
        ``"rigid"``, or ``"fl1"``/``"fl2"`` for an elastic model.
    kappa : float
        Encoder resolution (rad), joint and motor.
    k : float
        Coverage factor of the envelopes.
    seed : int
        Seed of the run (its draws depend on it and on their label only).
    settings : RunSettings
    observe : bool
        Whether this run also runs the observers (for elastic plants only the first
        formulation's run does: the total-momentum observer has no formulation).
    """

    plant: PlantSpec
    trajectory: str
    uncertainty: UConfiguration | None
    differentiation: str
    formulation: Formulation
    kappa: float
    k: float
    seed: int
    settings: RunSettings
    observe: bool = True

    @property
    def uncertainty_name(self) -> str:
        """The U-configuration's name, or ``"estimate"``."""
        return "estimate" if self.uncertainty is None else self.uncertainty.name

    @property
    def label(self) -> str:
        """Readable label, e.g. ``"tx40_T1_U1_D1_kappa5.99e-06_k3_seed0"``."""
        parts = [self.plant.tag, self.trajectory, self.uncertainty_name, self.differentiation]
        if self.formulation != "rigid":
            parts.append(self.formulation)
        parts += [f"kappa{self.kappa:.6g}", f"k{self.k:g}", f"seed{self.seed}"]
        return "_".join(parts)

    @property
    def key(self) -> str:
        """Stable key: the label and a digest of every input (file names of the run's results)."""
        return f"{self.label}-{self.digest}"

    @property
    def digest(self) -> str:
        """First 10 hex digits of the SHA-256 of the run's inputs."""
        text = json.dumps(asdict(self), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:10]

    def inputs(self) -> dict[str, Any]:
        """The run's inputs as flat columns (prefixed to its rows, and of failures.csv)."""
        return {
            "run": self.key,
            "robot": self.plant.robot,
            "fmu": self.plant.fmu,
            "kappa": self.kappa,
            "k": self.k,
            "seed": self.seed,
        }

    def study_config(self) -> StudyConfig:
        """The one-configuration :class:`StudyConfig` equivalent to this run."""
        s, u = self.settings, self.uncertainty
        extra = () if u is None or u.name in ("U1", "U2") else (u,)
        return StudyConfig(
            robot=self.plant.robot,
            model=self.plant.model,
            fmu=self.plant.fmu,
            map=self.plant.map,
            formulations=(self.formulation,) if self.plant.model == "elastic" else ("fl1",),
            trajectories=(self.trajectory,),
            uncertainties=(self.uncertainty_name,),
            estimate=s.estimate,
            differentiations=(self.differentiation,),
            filters_file=s.filters_file,
            duration=s.duration,
            speed=s.speed,
            ts=s.ts,
            kappa=self.kappa,
            k=self.k,
            seed=self.seed,
            settle_time=s.settle_time,
            bounds_from=s.bounds_from,
            monte_carlo_draws=s.monte_carlo_draws,
            observer_form=s.observer_form,
            extra_uncertainties=extra,
            source=self.key,
        )


@dataclass(frozen=True)
class RunRows:
    """What one run produces: its rows of the summary and (optionally) coverage tables."""

    summary: list[dict]
    coverage: list[dict]


@dataclass(frozen=True)
class Campaign:
    """A campaign read from a file: its runs and how to execute them."""

    runs: tuple[CampaignRun, ...]
    executor: ExecutorName = "local"
    scheduler: str = ""
    workers: int = 0
    source: str = "<mapping>"


def _absolute(path: str) -> str:
    return str(Path(path).resolve()) if path else ""


def _robot_reference(name: str) -> str:
    path = Path(name)
    return str(path.resolve()) if path.suffix == ".toml" or path.exists() else name


def _numbers(value, path: str, source: str, *, integer: bool) -> tuple:
    """A list, or a range table, of numbers."""
    if isinstance(value, dict):
        if integer:
            r = read_table(value, INT_RANGE, path=path, source=source)
            return tuple(r["start"] + i * r["step"] for i in range(r["count"]))
        r = read_table(value, FLOAT_RANGE, path=path, source=source)
        if r["spacing"] == "log" and (r["start"] <= 0 or r["stop"] <= 0):
            raise ConfigError(f"{source}: {path}: a log range needs start and stop > 0")
        space = np.geomspace if r["spacing"] == "log" else np.linspace
        return tuple(float(v) for v in space(r["start"], r["stop"], r["num"]))
    kind = Field(int, None) if integer else Field(float, None, minimum=0.0)
    return tuple(
        read_table({"item": item}, {"item": kind}, path=path, source=source)["item"]
        for item in value
    )


def _plants(table: dict, study: StudyConfig, source: str) -> tuple[PlantSpec, ...]:
    def plant(robot: str, fmu: str = "", variables: str = "") -> PlantSpec:
        if not isinstance(robot, str):
            raise ConfigError(f"{source}: campaign.robots: {robot!r} must be a string")
        return PlantSpec(_robot_reference(robot), study.model, _absolute(fmu), _absolute(variables))

    externals = [
        read_table(item, FMU_SCHEMA, path="campaign.fmu", source=source) for item in table["fmu"]
    ]
    plants = [plant(e["robot"] or study.robot, e["path"], e["map"]) for e in externals]
    if table["robots"] is None and not plants:
        return (plant(study.robot, study.fmu, study.map),)
    return tuple(plant(robot) for robot in table["robots"] or ()) + tuple(plants)


STUDY_ONLY = frozenset(
    {"observer_gains", "observer_kappas", "observer_speeds", "detection_deadline", "collision"}
)
"""Keys of the ``[study]`` table that a campaign file refuses: campaign runs do not use them."""


def _check_gains(gains, study: StudyConfig, source: str) -> None:
    """The observer gains as the study checks its own, named as the campaign's key."""
    try:
        replace(study, observer_gains=tuple(gains), source=source).check_observer_settings()
    except ConfigError as error:
        message = str(error).replace("study.observer_gains", "campaign.observer_gains")
        raise ConfigError(message) from None


def campaign_from_mapping(data: dict[str, Any], *, source: str = "<mapping>") -> Campaign:
    """Build a campaign from a parsed TOML document (``[study]`` and ``[campaign]``, module
    docstring), checking every key.

    Raises
    ------
    ConfigError
        Naming the file, the key and the accepted values.
    """
    unknown = sorted(set(data) - {"study", "campaign"})
    if unknown:
        raise ConfigError(f"{source}: unknown table {unknown[0]}; accepted: study, campaign")
    unused = sorted(STUDY_ONLY & set(data.get("study", {})))
    if unused:
        raise ConfigError(
            f"{source}: study.{unused[0]} is not used by campaigns (each run is one configuration "
            "without the collision scenario and the comparison); the observer's gains are "
            "campaign.observer_gains"
        )
    study = StudyConfig.from_mapping({"study": data.get("study", {})}, source=source)
    table = read_table(data.get("campaign", {}), CAMPAIGN_SCHEMA, path="campaign", source=source)
    lists = {
        key: tuple(study_value if table[key] is None else table[key])
        for key, study_value in (
            ("trajectories", study.trajectories),
            ("uncertainties", study.uncertainties),
            ("differentiations", study.differentiations),
            ("formulations", study.formulations),
        )
    }
    checked = replace(study, **{k: v for k, v in lists.items() if k != "trajectories"})
    checked.check()
    _check_gains(table["observer_gains"], study, source)
    known = checked.uncertainty_configurations()
    percents = _numbers(table["percents"], "campaign.percents", source, integer=False)
    configurations = [known[name] for name in lists["uncertainties"]]
    configurations += [UConfiguration(f"U{p:g}pct", p) for p in percents]
    axes = {
        name: _numbers(
            [default] if table[name] is None else table[name],
            f"campaign.{name}",
            source,
            integer=name == "seeds",
        )
        for name, default in (("kappa", study.kappa), ("k", study.k), ("seeds", study.seed))
    }
    settings = RunSettings(
        duration=study.duration,
        speed=study.speed,
        ts=study.ts,
        settle_time=study.settle_time,
        bounds_from=study.bounds_from,
        monte_carlo_draws=study.monte_carlo_draws,
        filters_file=_absolute(study.filters_file),
        estimate=_absolute(study.estimate),
        coverage=table["coverage"],
        observer_gains=tuple(float(g) for g in table["observer_gains"]),
        observer_form=study.observer_form,
    )
    formulations = ("rigid",) if study.model == "rigid" else lists["formulations"]
    runs = tuple(
        CampaignRun(plant, t, u, d, f, kappa, k, seed, settings, observe=f == formulations[0])
        for plant in _plants(table, study, source)
        for t in lists["trajectories"]
        for u in configurations
        for d in lists["differentiations"]
        for f in formulations
        for kappa in axes["kappa"]
        for k in axes["k"]
        for seed in axes["seeds"]
    )
    return Campaign(runs, table["executor"], table["scheduler"], table["workers"], source)


def campaign_from_file(path: str | os.PathLike) -> Campaign:
    """Read a campaign file (module docstring)."""
    return campaign_from_mapping(load_toml(path), source=str(path))


@functools.lru_cache(maxsize=8)
def robot_model(robot: str, model: str) -> tuple[Any, DynamicModel]:
    """The robot and its dynamic model, built once per process (worker state that changes only
    the speed, never the results) on one BLAS thread (see :data:`BLAS_THREADS`)."""
    loaded = load_robot(robot)
    with threadpool_limits(limits=BLAS_THREADS):
        return loaded, DynamicModel(loaded, elastic=model == "elastic")


def build_plant(plant: PlantSpec):
    """The plant's FMU file and variable map: built once (cached by content), on the machine
    that plans the campaign (:func:`workbench.study.run.plant_of`)."""
    config = StudyConfig(robot=plant.robot, model=plant.model, fmu=plant.fmu, map=plant.map)
    return plant_of(config, *robot_model(plant.robot, plant.model))


def _uncertainty(run: CampaignRun, model, config: StudyConfig):
    if run.uncertainty is None:
        return uncertainty_from_estimate(config.load_estimate(), label="estimate")
    return draw_uncertainty(
        run.uncertainty,
        model.base_names,
        model.base_values,
        seed=derived_seed(run.seed, run.uncertainty.name),
    )


def execute_run(run: CampaignRun, plants: dict[PlantSpec, tuple]) -> RunRows:
    """Co-simulate and analyse one run: its summary rows (and coverage rows if asked).

    Parameters
    ----------
    run : CampaignRun
    plants : dict
        :class:`PlantSpec` → ``(fmu_path, variable_map)`` as from :func:`build_plant`.

    Returns
    -------
    RunRows
        Rows of :func:`workbench.study.configuration.summary_rows` (and
        :func:`workbench.detection.coverage.coverage_rows`), each prefixed with
        :meth:`CampaignRun.inputs`.
    """
    _, model = robot_model(run.plant.robot, run.plant.model)
    with threadpool_limits(limits=BLAS_THREADS):
        return _execute(run, model, plants[run.plant])


def _execute(run: CampaignRun, model, plant) -> RunRows:
    fmu, mapping = plant
    config = run.study_config()
    skip = round(config.settle_time / config.ts)
    record = simulate_trajectory(fmu, model, config, run.trajectory, mapping=mapping)
    labels = (run.trajectory, run.uncertainty_name, run.differentiation)
    scheme = config.filters()[run.differentiation]
    uncertainty = _uncertainty(run, model, config)
    results = [analyse(model, record, uncertainty, scheme, config, labels, run.formulation)]
    if run.observe and run.settings.observer_gains:
        bounds = observer_bounds(model, record, scheme, config, skip)
        results += [
            observer_run(
                model, record, uncertainty, scheme, config.observer(gain), config,
                labels=labels, bounds=bounds,
            )
            for gain in run.settings.observer_gains
        ]  # fmt: skip
    inputs = run.inputs()
    summary = [inputs | row for result in results for row in summary_rows(result, skip)]
    coverage = []
    if run.settings.coverage:
        coverage = [
            inputs | row
            for result in results
            for row in _coverage_rows(model, record, result, scheme, config, skip)
        ]
    return RunRows(summary, coverage)


def _coverage_rows(model, record, result, scheme, config, skip) -> list[dict]:
    """Coverage rows of one result: the direct residual's or the observer's."""
    if result.detector == "direct":
        rows = coverage_rows(model, record, result, config, skip=skip)
        return [{"detector": detector_name(result)} | row for row in rows]
    return observer_coverage_of(model, record, result, scheme, config, skip)
