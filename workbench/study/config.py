"""The configuration of the paper's study (Section IV): which [T_i, U_j, D_k] to run, and how.

A TOML file with a ``[study]`` table (every key optional; the defaults are the paper's study on
the default robot)::

    [study]
    robot = "tx40"                         # catalog name or robot file
    model = "rigid"                        # or "elastic" (robot with elastic data)
    fmu = ""                               # an external plant FMU instead of the built-in one
    map = ""                               # its variable map (TOML: our name -> its name)
    formulations = ["fl1", "fl2"]          # elastic residuals: link eq. (2), summed eq. (4)
    trajectories = ["T1", "T2"]
    uncertainties = ["U1", "U2"]           # U-configurations, and/or "estimate"
    estimate = ""                          # an identification estimate.json, for "estimate"
    differentiations = ["D1", "D2"]        # built-in schemes or filters of filters_file
    filters_file = ""                      # a TOML file with [filters.NAME] tables
    duration = 10.0                        # s per co-simulation
    speed = 1.0                            # trajectory speed: frequencies f0 times this
    ts = 0.001                             # s
    kappa = 5.99e-6                        # encoder resolution (rad)
    k = 3.0                                # coverage factor of the envelopes
    seed = 0
    settle_time = 0.2                      # s left out at the start (filters, controller)
    bounds_from = "estimated"              # v_max, a_max of the bounds A_d, A_dd
    monte_carlo_draws = 200
    observer_gains = [10.0, 30.0, 100.0]   # K_O (1/s) of the momentum observer; [] to skip
                                           # (its velocities: the collision's differentiation)
    observer_kappas = [1.5e-6, 2.4e-5]     # further encoder resolutions for the comparison
    observer_speeds = [0.5, 2.0]           # further trajectory speeds for the comparison
    detection_deadline = 0.05              # s: the comparison's amplitude detected within it
    observer_form = "exact"                # or "euler", "trapezoidal"
    [study.collision]                      # the collision scenario
    trajectory = "T1"
    uncertainty = "U1"
    differentiation = "D1"
    amplitude = 1.0                        # N·m
    duration = 0.5                         # s, on each axis in turn
    first = 1.0                            # s, start of the first collision
    spacing = 1.5                          # s between starts
    [study.uncertainty.U3]                 # more U-configurations: max %σ
    max_percent = 10.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from filters import DiscreteFilter, filter_by_name, load_filter_config
from filters.errors import ConfigError
from identification.estimate import Estimate
from workbench.detection.momentum import MomentumObserver, ObserverForm, ObserverGainError
from workbench.detection.uncertainty import U1, U2, UConfiguration
from workbench.keys import Field, load_toml, read_table
from workbench.simulation.sensors import DEFAULT_RESOLUTION
from workbench.simulation.trajectories import FilteredTriangularTrajectory, SinusoidalTrajectory

BoundsSource = Literal["estimated", "reference", "motion"]
TRAJECTORIES = {"T1": SinusoidalTrajectory(), "T2": FilteredTriangularTrajectory()}
BUILT_IN_FILTERS = ("D1", "D2", "backward")

COLLISION_SCHEMA = {
    "trajectory": Field(str, "T1", choices=tuple(TRAJECTORIES)),
    "uncertainty": Field(str, "U1"),
    "differentiation": Field(str, "D1"),
    "amplitude": Field(float, 1.0),
    "duration": Field(float, 0.5, minimum=0.0),
    "first": Field(float, 1.0, minimum=0.0),
    "spacing": Field(float, 1.5, minimum=0.0),
}
STUDY_SCHEMA = {
    "robot": Field(str, "tx40"),
    "model": Field(str, "rigid", choices=("rigid", "elastic")),
    "fmu": Field(str, ""),
    "map": Field(str, ""),
    "formulations": Field(list, ["fl1", "fl2"], choices=("fl1", "fl2")),
    "trajectories": Field(list, ["T1", "T2"], choices=tuple(TRAJECTORIES)),
    "uncertainties": Field(list, ["U1", "U2"]),
    "estimate": Field(str, ""),
    "differentiations": Field(list, ["D1", "D2"]),
    "filters_file": Field(str, ""),
    "duration": Field(float, 10.0, minimum=0.01),
    "speed": Field(float, 1.0),
    "ts": Field(float, 1e-3, minimum=1e-6),
    "kappa": Field(float, DEFAULT_RESOLUTION, minimum=0.0),
    "k": Field(float, 3.0, minimum=0.0),
    "seed": Field(int, 0),
    "settle_time": Field(float, 0.2, minimum=0.0),
    "bounds_from": Field(str, "estimated", choices=("estimated", "reference", "motion")),
    "monte_carlo_draws": Field(int, 200, minimum=1),
    "observer_gains": Field(list, [10.0, 30.0, 100.0]),
    "observer_kappas": Field(list, [1.5e-6, 2.4e-5]),
    "observer_speeds": Field(list, [0.5, 2.0]),
    "detection_deadline": Field(float, 0.05),
    "observer_form": Field(str, "exact", choices=("exact", "euler", "trapezoidal")),
    "collision": COLLISION_SCHEMA,
}


@dataclass(frozen=True)
class CollisionScenario:
    """The paper's collision test: ``amplitude`` N·m for ``duration`` s on each axis in turn."""

    trajectory: str = "T1"
    uncertainty: str = "U1"
    differentiation: str = "D1"
    amplitude: float = 1.0
    duration: float = 0.5
    first: float = 1.0
    spacing: float = 1.5


@dataclass(frozen=True)
class StudyConfig:
    """What the study runs (see the module docstring for the meaning of each field)."""

    robot: str = "tx40"
    model: Literal["rigid", "elastic"] = "rigid"
    fmu: str = ""
    map: str = ""
    formulations: tuple[str, ...] = ("fl1", "fl2")
    trajectories: tuple[str, ...] = ("T1", "T2")
    uncertainties: tuple[str, ...] = ("U1", "U2")
    estimate: str = ""
    differentiations: tuple[str, ...] = ("D1", "D2")
    filters_file: str = ""
    duration: float = 10.0
    speed: float = 1.0
    ts: float = 1e-3
    kappa: float = DEFAULT_RESOLUTION
    k: float = 3.0
    seed: int = 0
    settle_time: float = 0.2
    bounds_from: BoundsSource = "estimated"
    monte_carlo_draws: int = 200
    observer_gains: tuple[float, ...] = (10.0, 30.0, 100.0)
    observer_kappas: tuple[float, ...] = (1.5e-6, 2.4e-5)
    observer_speeds: tuple[float, ...] = (0.5, 2.0)
    detection_deadline: float = 0.05
    observer_form: ObserverForm = "exact"
    collision: CollisionScenario = field(default_factory=CollisionScenario)
    extra_uncertainties: tuple[UConfiguration, ...] = ()
    source: str = "<default>"

    @classmethod
    def from_mapping(cls, data: dict[str, Any], *, source: str = "<mapping>") -> StudyConfig:
        """Build from a parsed TOML document with a ``[study]`` table (checked, see module)."""
        study = data.get("study", {})
        if not isinstance(study, dict):
            raise ConfigError(f"{source}: study must be a table")
        study = dict(study)
        extra = study.pop("uncertainty", {})
        if not isinstance(extra, dict) or not all(isinstance(t, dict) for t in extra.values()):
            raise ConfigError(
                f"{source}: study.uncertainty must hold tables [study.uncertainty.NAME] with "
                "max_percent"
            )
        values = read_table(study, STUDY_SCHEMA, path="study", source=source)
        unknown_top = sorted(set(data) - {"study"})
        if unknown_top:
            raise ConfigError(f"{source}: unknown table {unknown_top[0]}; accepted: study")
        extras = []
        for name, table in extra.items():
            path = f"study.uncertainty.{name}"
            schema = {"max_percent": Field(float, 5.0, minimum=0.0)}
            percent = read_table(table, schema, path=path, source=source)["max_percent"]
            if not percent < 100.0:
                raise ConfigError(f"{source}: {path}.max_percent = {percent} must be below 100")
            extras.append(UConfiguration(name, percent))
        extras = tuple(extras)
        values["collision"] = CollisionScenario(**values["collision"])
        for key in (
            "trajectories",
            "uncertainties",
            "differentiations",
            "formulations",
            "observer_gains",
            "observer_kappas",
            "observer_speeds",
        ):
            values[key] = tuple(values[key])
        config = cls(**values, extra_uncertainties=extras, source=source)
        config.check()
        return config

    @classmethod
    def from_file(cls, path: str | Path) -> StudyConfig:
        """Read a study configuration file."""
        return cls.from_mapping(load_toml(path), source=str(path))

    def residual_formulations(self) -> tuple[str, ...]:
        """``("rigid",)`` for the rigid model, else the configured elastic formulations."""
        return ("rigid",) if self.model == "rigid" else self.formulations

    def uncertainty_configurations(self) -> dict[str, UConfiguration | None]:
        """Name → U-configuration (None for ``"estimate"``, which reads :attr:`estimate`)."""
        known = {"U1": U1, "U2": U2} | {u.name: u for u in self.extra_uncertainties}
        return {name: (None if name == "estimate" else known[name]) for name in self.uncertainties}

    def load_estimate(self) -> Estimate:
        """The identification estimate named by :attr:`estimate`."""
        return Estimate.load(self.estimate)

    def filters(self) -> dict[str, DiscreteFilter]:
        """Name → differentiation filter of :attr:`differentiations`, built-in or from
        :attr:`filters_file`."""
        return {name: self.filter_named(name) for name in self.differentiations}

    def observer(self, gain: float) -> MomentumObserver:
        """The momentum observer of gain K_O (1/s) at the study's ts and in its form."""
        return MomentumObserver(float(gain), ts=self.ts, form=self.observer_form)

    def check_observer_settings(self) -> None:
        """Refuse observer gains, sweep values, speed and deadline out of range (ConfigError
        naming the key)."""
        for key in ("speed", "detection_deadline"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{self.source}: study.{key} = {value!r} must be positive")
        if self.detection_deadline < self.ts:
            raise ConfigError(
                f"{self.source}: study.detection_deadline = {self.detection_deadline!r} s is "
                f"shorter than one sample (ts = {self.ts!r} s)"
            )
        for key in ("observer_gains", "observer_kappas", "observer_speeds"):
            values = getattr(self, key)
            for value in values:
                number = isinstance(value, int | float) and not isinstance(value, bool)
                if not (number and math.isfinite(value) and value > 0):
                    raise ConfigError(
                        f"{self.source}: study.{key}: {value!r} must be a positive finite number"
                    )
            if len(set(values)) != len(values):
                raise ConfigError(f"{self.source}: study.{key}: {list(values)} repeats a value")
        for gain in self.observer_gains:
            try:
                self.observer(gain)
            except ObserverGainError as error:
                raise ConfigError(f"{self.source}: study.observer_gains: {error}") from error

    def filter_named(self, name: str) -> DiscreteFilter:
        """One differentiation filter by name (e.g. the collision scenario's)."""
        user = load_filter_config(self.filters_file, ts=self.ts) if self.filters_file else {}
        return user[name] if name in user else filter_by_name(name, ts=self.ts)

    def check(self) -> None:
        """Refuse names that do not resolve and values out of range, naming the key and the
        accepted values."""
        self.check_observer_settings()
        known = {"U1", "U2", "estimate"} | {u.name for u in self.extra_uncertainties}
        for key, names in (
            ("study.uncertainties", self.uncertainties),
            ("study.collision.uncertainty", (self.collision.uncertainty,)),
        ):
            for name in names:
                if name not in known:
                    raise ConfigError(
                        f"{self.source}: {key}: {name!r} is not one of {', '.join(sorted(known))}"
                    )
        if "estimate" in self.uncertainties and not self.estimate:
            raise ConfigError(f"{self.source}: study.estimate: a file is needed for 'estimate'")
        user = (
            set(load_filter_config(self.filters_file, ts=self.ts)) if self.filters_file else set()
        )
        named = [("study.differentiations", name) for name in self.differentiations]
        named.append(("study.collision.differentiation", self.collision.differentiation))
        for key, name in named:
            if name not in user and name not in BUILT_IN_FILTERS:
                raise ConfigError(
                    f"{self.source}: {key}: {name!r} is neither a built-in "
                    f"scheme ({', '.join(BUILT_IN_FILTERS)}) nor a filter of the filters_file"
                )
