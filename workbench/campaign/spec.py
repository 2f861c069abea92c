"""Campaigns: a declarative list of independent runs of the study, each a pure function of its
inputs and seed.

A campaign file is a study file (its ``[study]`` table gives the shared settings: duration,
speed, ts, settle_time, bounds_from, monte_carlo_draws, filters_file, estimate, model, extra
U-configurations; the keys of the collision scenario and the comparison, :data:`STUDY_ONLY`, are
refused) with a ``[campaign]`` table whose axes are crossed into runs. Every key is optional;
each is declared once in :data:`CAMPAIGN_SCHEMA` with its default and meaning; a list axis left
out takes the study's value::

    [campaign]                                 # an example; every key of CAMPAIGN_SCHEMA
    robots = ["tx40", "puma560"]
    trajectories = ["T1", "T2"]
    percents = {start = 5, stop = 20, num = 4}
    kappa = [5.99e-6, 1e-5]
    seeds = {start = 0, count = 8}
    observer_gains = [30.0]
    executor = "dask"
    [[campaign.fmu]]
    path = "arm.fmu"
    map = "arm-map.toml"
    robot = "tx40"

Float ranges are ``{start, stop, num, spacing = "linear" | "log"}`` (both ends included), integer
ranges ``{start, count, step = 1}``. Each run's U-configuration is drawn with
``derived_seed(seed, name)``, as in :func:`workbench.study.run.run_study`: a campaign run and the
study with the same inputs give the same rows.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from filters.errors import ConfigError
from workbench.campaign.runs import CampaignRun, PlantSpec, RunSettings, absolute
from workbench.detection.uncertainty import UConfiguration
from workbench.keys import REQUIRED, Field, load_toml, path_from_file, read_table, robot_from_file
from workbench.study.config import TRAJECTORY_NAMES, StudyConfig
from workbench.study.validation import check_observer_gains

ExecutorName = Literal["local", "processes", "dask"]
AXIS = (list, dict)
CAMPAIGN_SCHEMA = {
    "robots": Field(list, None, doc="catalog names or robot files (default: the study's robot)"),
    "fmu": Field(list, [], doc="[[campaign.fmu]] external plant FMUs: path, map, robot"),
    "trajectories": Field(list, None, choices=TRAJECTORY_NAMES, doc="default: the study's"),
    "uncertainties": Field(list, None, doc="U1, U2, [study.uncertainty.*], estimate"),
    "percents": Field(AXIS, [], doc='more U-configurations "U<p>pct" of max %σ p: list or range'),
    "differentiations": Field(list, None, doc="built-in schemes or filters_file filters"),
    "formulations": Field(list, None, choices=("fl1", "fl2"), doc="elastic model only"),
    "kappa": Field(AXIS, None, doc="encoder resolutions (rad): list or range"),
    "k": Field(AXIS, None, doc="coverage factors: list or range"),
    "seeds": Field(AXIS, None, doc="seeds: list or integer range"),
    "coverage": Field(bool, False, doc="also the Monte Carlo coverage rows"),
    "observer_gains": Field(list, [], doc="K_O (1/s): momentum observers on each run's data"),
    "executor": Field(str, "local", choices=get_args(ExecutorName), doc="where runs execute"),
    "scheduler": Field(str, "", doc='a Dask scheduler address ("" = a LocalCluster)'),
    "workers": Field(int, 0, minimum=0, doc="processes or LocalCluster workers (0 = cores)"),
    "connect_timeout": Field(
        float, 10.0, positive=True, doc="seconds to reach the Dask scheduler before giving up"
    ),
}
"""The ``[campaign]`` keys: type, default, accepted values and meaning of each."""

FMU_SCHEMA = {"path": Field(str, REQUIRED), "map": Field(str, ""), "robot": Field(str, None)}
FLOAT_RANGE = {
    "start": Field(float, REQUIRED),
    "stop": Field(float, REQUIRED),
    "num": Field(int, REQUIRED, minimum=1),
    "spacing": Field(str, "linear", choices=("linear", "log")),
}
INT_RANGE = {
    "start": Field(int, 0, minimum=0),
    "count": Field(int, REQUIRED, minimum=1),
    "step": Field(int, 1, minimum=1),
}


@dataclass(frozen=True)
class Campaign:
    """A campaign read from a file: its runs and how to execute them.

    Parameters
    ----------
    runs : tuple of CampaignRun
        The runs, the crossed axes of the ``[campaign]`` table.
    executor : {"local", "processes", "dask"}
        Executor name (:func:`workbench.campaign.executors.executor_from_name`).
    scheduler : str
        Dask scheduler address, "" for a LocalCluster.
    workers : int
        Processes or LocalCluster workers, 0 for the number of cores.
    source : str
        Where it was read from, for messages.
    connect_timeout : float
        Seconds to reach the Dask scheduler before giving up.
    """

    runs: tuple[CampaignRun, ...]
    executor: ExecutorName
    scheduler: str
    workers: int
    source: str
    connect_timeout: float = 10.0


MAX_AXIS_VALUES = 100_000
"""Most values a range axis of a campaign may expand to (a larger one cannot be run)."""


def _robot_reference(name: str) -> str:
    path = Path(name)
    return str(path.resolve()) if path.suffix == ".toml" or path.exists() else name


def _numbers(value, path: str, source: str, *, integer: bool) -> tuple:
    """A list, or a range table, of numbers."""
    if isinstance(value, dict):
        r = read_table(value, INT_RANGE if integer else FLOAT_RANGE, path=path, source=source)
        size = r["count"] if integer else r["num"]
        if size > MAX_AXIS_VALUES:
            raise ConfigError(
                f"{source}: {path}: {size:,} values; a campaign axis holds at most "
                f"{MAX_AXIS_VALUES:,} (each is at least one study run)"
            )
        if integer:
            values = tuple(r["start"] + i * r["step"] for i in range(r["count"]))
        else:
            if r["spacing"] == "log" and (r["start"] <= 0 or r["stop"] <= 0):
                raise ConfigError(f"{source}: {path}: a log range needs start and stop > 0")
            space = np.geomspace if r["spacing"] == "log" else np.linspace
            values = tuple(float(v) for v in space(r["start"], r["stop"], r["num"]))
        if len(set(values)) != len(values):
            raise ConfigError(
                f"{source}: {path} = {value!r} repeats a value: the same run would count twice"
            )
        return values
    kind = Field(int, None, minimum=0) if integer else Field(float, None, minimum=0.0)
    table, name = path.rsplit(".", 1)
    items = {f"{name}[{position}]": item for position, item in enumerate(value)}
    checked = read_table(items, dict.fromkeys(items, kind), path=table, source=source)
    return tuple(checked.values())


def _plants(
    table: dict, study: StudyConfig, source: str, folder: Path | None
) -> tuple[PlantSpec, ...]:
    """The plants of the runs; the files the campaign file names are taken from ``folder``
    (the study's, already taken from there by :meth:`StudyConfig.from_mapping`)."""

    def plant(robot: str, fmu: str = "", variables: str = "") -> PlantSpec:
        if not isinstance(robot, str):
            raise ConfigError(f"{source}: campaign.robots: {robot!r} must be a string")
        return PlantSpec(_robot_reference(robot), study.model, absolute(fmu), absolute(variables))

    externals = [
        read_table(item, FMU_SCHEMA, path="campaign.fmu", source=source) for item in table["fmu"]
    ]
    plants = [
        plant(
            robot_from_file(e["robot"], folder) if e["robot"] else study.robot,
            path_from_file(e["path"], folder),
            path_from_file(e["map"], folder),
        )
        for e in externals
    ]
    if table["robots"] is None and not plants:
        return (plant(study.robot, study.fmu, study.map),)
    robots = [
        r if not isinstance(r, str) else robot_from_file(r, folder) for r in table["robots"] or ()
    ]
    return tuple(plant(robot) for robot in robots) + tuple(plants)


STUDY_ONLY = frozenset(
    {
        "observer_gains",
        "observer_kappas",
        "observer_speeds",
        "detection_deadline",
        "kalman_intensities",
        "kalman_model",
        "kalman_gain",
        "collision",
        "tip",
    }
)
"""Keys of the ``[study]`` table that a campaign file refuses: campaign runs do not use them
(a URDF robot's tip is given in its robot file, ``urdf = …`` and ``tip = …``)."""


def campaign_from_mapping(
    data: dict[str, Any], *, source: str = "<mapping>", folder: Path | None = None
) -> Campaign:
    """Build a campaign from a parsed TOML document, checking every key.

    Parameters
    ----------
    data : dict
        The document: ``[study]`` and ``[campaign]`` tables (module docstring).
    source : str
        The file name, for messages.
    folder : pathlib.Path, optional
        The folder of the file it was read from: the files it names (robot files, FMUs, maps,
        the study's estimate and filters_file) are taken from there; None takes them from the
        working directory.

    Returns
    -------
    Campaign
        The crossed runs and the executor settings.

    Raises
    ------
    ConfigError
        Naming the file, the key and the accepted values.
    """
    unknown = sorted(set(data) - {"study", "campaign"})
    if unknown:
        raise ConfigError(f"{source}: unknown table {unknown[0]}; accepted: study, campaign")
    unused = sorted(STUDY_ONLY & set(data.get("study", {})))
    if "tip" in unused:
        raise ConfigError(
            f"{source}: study.tip is not used by campaigns: give the URDF robot as a robot file "
            "with urdf = ... and tip = ..., and name that file in robots"
        )
    if unused:
        raise ConfigError(
            f"{source}: study.{unused[0]} is not used by campaigns (each run is one configuration "
            "without the collision scenario and the comparison); the observer's gains are "
            "campaign.observer_gains"
        )
    study = StudyConfig.from_mapping({"study": data.get("study", {})}, source=source, folder=folder)
    table = read_table(data.get("campaign", {}), CAMPAIGN_SCHEMA, path="campaign", source=source)
    _check_no_empty_axis(table, source)
    lists = {
        key: tuple(study_value if table[key] is None else table[key])
        for key, study_value in (
            ("trajectories", study.trajectories),
            ("uncertainties", study.uncertainties),
            ("differentiations", study.differentiations),
            ("formulations", study.formulations),
        )
    }
    study.check_uncertainties(lists["uncertainties"], "campaign.uncertainties")
    study.check_differentiations(lists["differentiations"], "campaign.differentiations")
    check_observer_gains(
        tuple(table["observer_gains"]), ts=study.ts, form=study.observer_form,
        path="campaign.observer_gains", source=source,
    )  # fmt: skip
    percents = _numbers(table["percents"], "campaign.percents", source, integer=False)
    configurations = [study.uncertainty_configuration(name) for name in lists["uncertainties"]]
    configurations += [UConfiguration(f"U{p:g}pct", p) for p in percents]
    axes = {
        name: _axis(table[name], name, study_key, default, source)
        for name, study_key, default in (
            ("kappa", "kappa", study.kappa),
            ("k", "k", study.k),
            ("seeds", "seed", study.seed),
        )
    }
    settings = RunSettings.of(
        study,
        coverage=table["coverage"],
        observer_gains=tuple(float(g) for g in table["observer_gains"]),
    )
    formulations = ("rigid",) if study.model == "rigid" else lists["formulations"]
    runs = tuple(
        CampaignRun(plant, t, u, d, f, kappa, k, seed, settings, observe=f == formulations[0])
        for plant in _plants(table, study, source, folder)
        for t in lists["trajectories"]
        for u in configurations
        for d in lists["differentiations"]
        for f in formulations
        for kappa in axes["kappa"]
        for k in axes["k"]
        for seed in axes["seeds"]
    )
    if not runs:
        raise ConfigError(f"{source}: the [campaign] axes cross into no runs")
    return Campaign(
        runs, table["executor"], table["scheduler"], table["workers"], source,
        table["connect_timeout"],
    )  # fmt: skip


def _axis(value, name: str, study_key: str, default, source: str) -> tuple:
    """A number axis: the campaign's list or range, else the study's value (checked as the
    study's key, which a run uses as it is)."""
    integer = name == "seeds"
    if value is not None:
        return _numbers(value, f"campaign.{name}", source, integer=integer)
    kind = Field(int, None, minimum=0) if integer else Field(float, None, minimum=0.0)
    return (
        read_table({study_key: default}, {study_key: kind}, path="study", source=source)[study_key],
    )


ALTERNATIVES = {"robots": "fmu", "uncertainties": "percents"}
"""List axes that may be empty when the other key of the pair gives their runs."""


def _check_no_empty_axis(table: dict, source: str) -> None:
    """Refuse an empty list axis: it crosses into no runs (leaving the key out takes the
    study's value)."""
    for key, spec in CAMPAIGN_SCHEMA.items():
        if spec.default is not None or table[key] != []:
            continue
        other = ALTERNATIVES.get(key)
        if other is not None and table[other]:
            continue
        also = f" (and no campaign.{other})" if other else ""
        raise ConfigError(
            f"{source}: campaign.{key} = []{also} crosses into no runs; give at least one "
            "value, or leave the key out to take the study's value"
        )


def campaign_from_file(path: str | os.PathLike) -> Campaign:
    """Read a campaign file (module docstring); the files it names are taken from its folder.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.

    Returns
    -------
    Campaign
        Its runs and executor settings.

    Raises
    ------
    ConfigError
        When the file cannot be read or a key is wrong.
    """
    return campaign_from_mapping(load_toml(path), source=str(path), folder=Path(path).parent)
