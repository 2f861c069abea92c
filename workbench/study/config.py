"""The configuration of the paper's study (Section IV): which [T_i, U_j, D_k] to run, and how.

A TOML file with a ``[study]`` table; every key is optional and declared once below, with its
default, accepted values and meaning (:func:`workbench.keys.setting`): the reader, its checks
and the commented default that ``workbench run --print-config`` prints
(:func:`default_config_text`) all come from these declarations. More U-configurations are
``[study.uncertainty.NAME]`` tables with ``max_percent``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal, get_args

from filters import DiscreteFilter, load_filter_config
from filters.errors import ConfigError
from identification import load_robot
from workbench.detection.bounds import check_fixed_bounds, velocity_limits
from workbench.detection.kalman import KalmanDesign, KalmanGain, KalmanModel
from workbench.detection.observer import MomentumObserver, ObserverForm
from workbench.detection.settings import AnalysisSettings, BoundsSource, settle_samples
from workbench.detection.uncertainty import U1, U2, UConfiguration
from workbench.keys import (
    commented_table,
    load_toml,
    read_table,
    record_from_table,
    schema_of,
    setting,
    table,
    with_key_docs,
)
from workbench.simulation.runs import SimulationSettings
from workbench.simulation.sensors import DEFAULT_RESOLUTION
from workbench.simulation.trajectories import PAPER_TRAJECTORIES
from workbench.study.validation import (
    check_observer_gains,
    check_positive_values,
    filter_named,
    paths_from_file,
    read_extra_uncertainties,
)

ModelKind = Literal["rigid", "elastic"]
BUILT_IN_FILTERS = ("D1", "D2", "backward")
TRAJECTORY_NAMES = tuple(PAPER_TRAJECTORIES)
MIN_ANALYSED_SAMPLES = 10
"""Fewest samples left after ``settle_time`` for the analyses (maxima, coverage) to mean much."""


@with_key_docs
@dataclass(frozen=True)
class CollisionScenario:
    """The paper's collision test: ``amplitude`` N·m for ``duration`` s on each axis in turn."""

    trajectory: str = setting("T1", "trajectory of the collision run", choices=TRAJECTORY_NAMES)
    uncertainty: str = setting("U1", 'its χ*: a U-configuration or "estimate"')
    differentiation: str = setting("D1", "its filter (also the observers' velocities)")
    amplitude: float | None = setting(
        None, "N·m on every axis; absent: 1 N·m, or 2 % of the axis's tau_max when smaller",
        kind=float, positive=True,
    )  # fmt: skip
    duration: float = setting(0.5, "s, on each axis in turn", positive=True)
    first: float = setting(1.0, "s, start of the first collision", minimum=0.0)
    spacing: float = setting(1.5, "s between starts", minimum=0.0)


@with_key_docs
@dataclass(frozen=True)
class StudyConfig:
    """What the study runs: one field a key of the ``[study]`` table (module docstring).

    Parameters
    ----------
    extra_uncertainties : tuple of UConfiguration
        The ``[study.uncertainty.NAME]`` tables (more U-configurations by name).
    source : str
        Where it was read from, for messages.
    """

    robot: str = setting("tx40", "catalog name (workbench robots) or a robot file (TOML, URDF)")
    tip: str = setting("", "a URDF robot's tip link (default: the file's, else its one chain)")
    model: ModelKind = setting(
        "rigid", "dynamic model (elastic: a robot with elastic data)",
        choices=get_args(ModelKind),
    )  # fmt: skip
    fmu: str = setting("", "an external plant FMU instead of the built-in one ...")
    map: str = setting("", "... and its variable map (TOML: our name -> its name)")
    detector_fmu: str = setting(
        "", "a detector FMU (workbench detector build -o) stepped in the collision run's loop"
    )
    formulations: tuple[str, ...] = setting(
        ("fl1", "fl2"), "elastic residuals, link (2) or summed (4) equation",
        choices=("fl1", "fl2"), nonempty=True,
    )  # fmt: skip
    trajectories: tuple[str, ...] = setting(
        ("T1", "T2"), "T1 sinusoids, T2 filtered triangles", choices=TRAJECTORY_NAMES,
        nonempty=True,
    )  # fmt: skip
    uncertainties: tuple[str, ...] = setting(
        ("U1", "U2"), '%sigma drawn up to 5 % / 20 %; "estimate" reads estimate below',
        nonempty=True,
    )  # fmt: skip
    estimate: str = setting("", "an identification estimate.json (workbench identify)")
    differentiations: tuple[str, ...] = setting(
        ("D1", "D2"), 'D1 (11), D2 (12), "backward", or filters of filters_file',
        nonempty=True,
    )  # fmt: skip
    filters_file: str = setting("", "a TOML file with [filters.NAME] num = [...], den = [...]")
    duration: float = setting(10.0, "s per co-simulation, at ts", minimum=0.01)
    speed: float = setting(1.0, "trajectory speed: the frequencies f0 times this")
    ts: float = setting(1e-3, "sampling time (s)", minimum=1e-6)
    kappa: float = setting(
        DEFAULT_RESOLUTION, "encoder resolution (rad): 15-bit motor encoder behind 32:1 gears",
        positive=True,
    )  # fmt: skip
    k: float = setting(3.0, "coverage factor of the envelopes (99.7 %)", positive=True)
    seed: int = setting(0, "every random draw derives from it", minimum=0)
    settle_time: float = setting(
        0.2, "s left out at the start (filters and controller settle)", minimum=0.0
    )
    bounds_from: BoundsSource = setting(
        "estimated", "where v_max, a_max of A_d, A_dd come from", choices=get_args(BoundsSource)
    )
    v_max: tuple[float, ...] = setting((), "rad/s per axis (bounds_from = axes)", distinct=False)
    a_max: tuple[float, ...] = setting(
        (), "rad/s^2 per axis (bounds_from = limits or axes)", distinct=False
    )
    monte_carlo_draws: int = setting(
        200, "draws of delta chi for the coverage of the envelopes", minimum=1
    )
    observer_gains: tuple[float, ...] = setting(
        (10.0, 30.0, 100.0), "K_O (1/s) of the momentum observers compared; [] skips them"
    )
    observer_kappas: tuple[float, ...] = setting(
        (1.5e-6, 2.4e-5), "the comparison repeated at these encoder resolutions"
    )
    observer_speeds: tuple[float, ...] = setting((0.5, 2.0), "... and at these trajectory speeds")
    detection_deadline: float = setting(
        0.05, "s: the comparison's smallest collision flagged within it"
    )
    observer_form: ObserverForm = setting(
        "exact", "the observer's discrete form", choices=get_args(ObserverForm)
    )
    kalman_intensities: tuple[float, ...] = setting(
        (), "q_tau ((N.m)^2/s; (N.m/s)^2/s integrated) of the Kalman detectors compared"
    )
    kalman_model: KalmanModel = setting(
        "random-walk", "how the Kalman filter's tau_ext evolves", choices=get_args(KalmanModel)
    )
    kalman_gain: KalmanGain = setting(
        "time-varying", "the Kalman filter's gain", choices=get_args(KalmanGain)
    )
    collision: CollisionScenario = table(
        CollisionScenario, "the collision scenario: an external torque on each axis in turn"
    )
    extra_uncertainties: tuple[UConfiguration, ...] = ()
    source: str = "<default>"

    @classmethod
    def from_mapping(
        cls, data: dict[str, Any], *, source: str = "<mapping>", folder: Path | None = None
    ) -> StudyConfig:
        """Build from a parsed TOML document with a ``[study]`` table, checking every key.

        Parameters
        ----------
        data : dict
            The parsed document.
        source : str
            Its file name, for messages.
        folder : pathlib.Path, optional
            The folder of the file it was read from: the relative paths of the files it names
            are taken from there (:func:`~workbench.study.validation.paths_from_file`). None
            takes them as given (relative to the working directory).

        Returns
        -------
        StudyConfig

        Raises
        ------
        ConfigError
            An unknown key or table, a value of the wrong type or range, a name that does not
            resolve: the message names the file, the key and the accepted values.
        """
        study = data.get("study", {})
        if not isinstance(study, dict):
            raise ConfigError(f"{source}: study must be a table")
        study = paths_from_file(study, folder)
        extras = read_extra_uncertainties(study.pop("uncertainty", {}), source)
        values = read_table(study, schema_of(cls), path="study", source=source)
        unknown_top = sorted(set(data) - {"study"})
        if unknown_top:
            raise ConfigError(f"{source}: unknown table {unknown_top[0]}; accepted: study")
        config = record_from_table(cls, values, extra_uncertainties=extras, source=source)
        config.check()
        return config

    @classmethod
    def from_text(cls, text: str, *, source: str, folder: Path | None = None) -> StudyConfig:
        """Parse a study configuration from TOML text (:meth:`from_mapping`).

        Parameters
        ----------
        text : str
            The TOML document.
        source : str
            Where it comes from, for messages.
        folder : pathlib.Path, optional
            The folder of the file it was read from, for its relative paths
            (:meth:`from_mapping`).

        Returns
        -------
        StudyConfig

        Raises
        ------
        ConfigError
            Invalid TOML, or a key refused by :meth:`from_mapping`.
        """
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"{source}: is not valid TOML ({error})") from error
        return cls.from_mapping(data, source=source, folder=folder)

    @classmethod
    def from_file(cls, path: str | Path) -> StudyConfig:
        """Read a study configuration file (:meth:`from_mapping`), its paths from its folder.

        Parameters
        ----------
        path : str or pathlib.Path
            The TOML file (UTF-8).

        Returns
        -------
        StudyConfig
        """
        return cls.from_mapping(load_toml(path), source=str(path), folder=Path(path).parent)

    def with_overrides(self, values: dict[str, Any], *, source: str) -> StudyConfig:
        """This configuration with some keys replaced, checked as if read from a file.

        Parameters
        ----------
        values : dict
            Key of ``[study]`` → value (e.g. the command line's ``--seed``).
        source : str
            Where the values come from, for messages (``"--seed"``).

        Returns
        -------
        StudyConfig

        Raises
        ------
        ConfigError
            A value the key refuses.
        """
        schema = schema_of(type(self))
        checked = read_table(
            values, {key: schema[key] for key in values}, path="study", source=source
        )
        config = replace(self, **checked)
        config.check()
        return config

    def analysis(self) -> AnalysisSettings:
        """The settings every detector's analysis of this study shares (built once).

        Returns
        -------
        AnalysisSettings
        """
        v_max = self.v_max
        if self.bounds_from == "limits":  # the robot's velocity limits, causal like the axes'
            robot = load_robot(self.robot, tip=self.tip or None)
            limits = velocity_limits(robot, source=self.source, key="study.bounds_from",
                                     robot_name=self.robot)  # fmt: skip
            v_max = tuple(float(v) for v in limits)
        return AnalysisSettings(
            ts=self.ts,
            settle_samples=settle_samples(self.settle_time, self.ts),
            bounds_from=self.bounds_from,
            kappa=self.kappa,
            k=self.k,
            monte_carlo_draws=self.monte_carlo_draws,
            seed=self.seed,
            v_max=v_max,
            a_max=self.a_max,
        )

    def simulation(self) -> SimulationSettings:
        """How this study co-simulates its trajectories.

        Returns
        -------
        SimulationSettings
        """
        return SimulationSettings(
            duration=self.duration, ts=self.ts, speed=self.speed, kappa=self.kappa
        )

    def residual_formulations(self) -> tuple[str, ...]:
        """The residual formulations the study runs.

        Returns
        -------
        tuple of str
            ``("rigid",)`` for the rigid model, else the configured elastic formulations.
        """
        return ("rigid",) if self.model == "rigid" else self.formulations

    def uncertainty_configuration(self, name: str) -> UConfiguration | None:
        """The U-configuration called ``name``.

        Parameters
        ----------
        name : str
            ``"U1"``, ``"U2"``, a ``[study.uncertainty.NAME]`` or ``"estimate"``.

        Returns
        -------
        UConfiguration or None
            None for ``"estimate"``, which reads :attr:`estimate`.
        """
        known = {"U1": U1, "U2": U2} | {u.name: u for u in self.extra_uncertainties}
        return None if name == "estimate" else known[name]

    def filters(self) -> dict[str, DiscreteFilter]:
        """The differentiation filters of :attr:`differentiations`.

        Returns
        -------
        dict
            Name → filter, built in or from :attr:`filters_file`.
        """
        return {name: self.filter_named(name) for name in self.differentiations}

    def observer(self, gain: float) -> MomentumObserver:
        """The momentum observer of gain K_O at the study's ts and in its form.

        Parameters
        ----------
        gain : float
            K_O (1/s).

        Returns
        -------
        MomentumObserver
        """
        return MomentumObserver(float(gain), ts=self.ts, form=self.observer_form)

    def kalman(self, intensity: float) -> KalmanDesign:
        """The Kalman detector's design of random-walk intensity q_τ at the study's ts.

        Parameters
        ----------
        intensity : float
            q_τ ((N·m)²/s, or (N·m/s)²/s for the integrated random walk).

        Returns
        -------
        KalmanDesign
        """
        return KalmanDesign(
            float(intensity), ts=self.ts, model=self.kalman_model, gain=self.kalman_gain
        )

    def check_observer_settings(self) -> None:
        """Refuse observer gains, sweep values, speed and deadline out of range.

        Raises
        ------
        ConfigError
            Naming the key and the value.
        """
        for key in ("speed", "detection_deadline"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{self.source}: study.{key} = {value!r} must be positive")
        if self.detection_deadline < self.ts:
            raise ConfigError(
                f"{self.source}: study.detection_deadline = {self.detection_deadline!r} s is "
                f"shorter than one sample (ts = {self.ts!r} s)"
            )
        for key in ("observer_kappas", "observer_speeds"):
            check_positive_values(getattr(self, key), f"study.{key}", self.source)
        check_observer_gains(
            self.observer_gains, ts=self.ts, form=self.observer_form,
            path="study.observer_gains", source=self.source,
        )  # fmt: skip
        check_positive_values(self.kalman_intensities, "study.kalman_intensities", self.source)

    def filter_named(self, name: str) -> DiscreteFilter:
        """One differentiation filter by name (e.g. the collision scenario's).

        Parameters
        ----------
        name : str
            A built-in scheme or a filter of :attr:`filters_file`.

        Returns
        -------
        filters.DiscreteFilter
        """
        return filter_named(name, ts=self.ts, filters_file=self.filters_file)

    def check(self) -> None:
        """Refuse names that do not resolve and values out of range.

        Raises
        ------
        ConfigError
            Naming the key and the accepted values.
        """
        self.check_durations()
        self.check_fixed_bounds()
        if self.map and not self.fmu:
            raise ConfigError(
                f"{self.source}: study.map = {self.map!r} without study.fmu: a variable map "
                "names the variables of an external FMU; give the FMU, or drop the map"
            )
        self.check_observer_settings()
        self.check_uncertainties(self.uncertainties, "study.uncertainties")
        self.check_uncertainties((self.collision.uncertainty,), "study.collision.uncertainty")
        self.check_differentiations(self.differentiations, "study.differentiations")
        self.check_differentiations(
            (self.collision.differentiation,), "study.collision.differentiation"
        )

    def check_fixed_bounds(self) -> None:
        """Refuse ``bounds_from = "limits"`` or ``"axes"`` without their per-axis lists.

        Raises
        ------
        ConfigError
            Naming the file, the key and the value.
        """
        check_fixed_bounds(
            self.source, "study", "bounds_from", self.bounds_from, self.v_max, self.a_max
        )

    def check_durations(self) -> None:
        """Refuse a settle time that leaves too few samples, and a collision shorter than ts.

        Raises
        ------
        ConfigError
            Naming both keys and both values.
        """
        analysed = (self.duration - self.settle_time) / self.ts
        if analysed < MIN_ANALYSED_SAMPLES:
            raise ConfigError(
                f"{self.source}: study.settle_time = {self.settle_time!r} s leaves "
                f"{max(analysed, 0):.0f} samples of study.duration = {self.duration!r} s at "
                f"ts = {self.ts!r} s; at least {MIN_ANALYSED_SAMPLES} are analysed"
            )
        if self.collision.duration < self.ts:
            raise ConfigError(
                f"{self.source}: study.collision.duration = {self.collision.duration!r} s is "
                f"shorter than one sample (study.ts = {self.ts!r} s)"
            )

    def check_uncertainties(self, names: tuple[str, ...], path: str) -> None:
        """Refuse uncertainty names this config does not define.

        Parameters
        ----------
        names : tuple of str
            The names to check.
        path : str
            The key they come from, for the message.

        Raises
        ------
        ConfigError
            An unknown name, or ``"estimate"`` without an :attr:`estimate` file.
        """
        known = {"U1", "U2", "estimate"} | {u.name for u in self.extra_uncertainties}
        for name in names:
            if name not in known:
                raise ConfigError(
                    f"{self.source}: {path}: {name!r} is not one of {', '.join(sorted(known))}"
                )
        if "estimate" in names and not self.estimate:
            raise ConfigError(f"{self.source}: study.estimate: a file is needed for 'estimate'")

    def check_differentiations(self, names: tuple[str, ...], path: str) -> None:
        """Refuse filter names that are neither built in nor in the filters_file.

        Parameters
        ----------
        names : tuple of str
            The names to check.
        path : str
            The key they come from, for the message.

        Raises
        ------
        ConfigError
            Naming the key and the built-in schemes.
        """
        user = set()
        if self.filters_file:
            try:
                user = set(load_filter_config(self.filters_file, ts=self.ts))
            except ConfigError as error:
                raise ConfigError(f"{self.source}: study.filters_file: {error}") from error
            shadowing = sorted(user & set(BUILT_IN_FILTERS))
            if shadowing:
                raise ConfigError(
                    f"{self.source}: study.filters_file = {self.filters_file!r}: "
                    f"[filters.{shadowing[0]}] is named like a built-in scheme; give it "
                    "another name (the tables would show it as the built-in one)"
                )
        for name in names:
            if name not in user and name not in BUILT_IN_FILTERS:
                raise ConfigError(
                    f"{self.source}: {path}: {name!r} is neither a built-in "
                    f"scheme ({', '.join(BUILT_IN_FILTERS)}) nor a filter of the filters_file"
                )


def default_config_text() -> str:
    """The embedded default configuration, one key a line with its meaning.

    What ``workbench run`` runs without a file and ``workbench run --print-config`` prints.

    Returns
    -------
    str
        TOML text (:func:`workbench.keys.commented_table` of :class:`StudyConfig`).
    """
    return (
        "# The main job of the impact-detection workbench: the paper's study (Section IV).\n"
        "# Every key is optional; these are the defaults. Run: workbench run THIS_FILE --out DIR\n"
        f"{commented_table(StudyConfig, 'study')}\n"
        "\n# More U-configurations, by name (then usable in uncertainties):\n"
        "# [study.uncertainty.U3]\n# max_percent = 10.0\n"
    )
