"""A campaign run's inputs: its plant, trajectory, χ* draw, filter, κ, k and seed.

With the settings all runs share, each run is a pure function of these.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from filters import DiscreteFilter
from filters.errors import ConfigError
from workbench.detection.observer import MomentumObserver, ObserverForm
from workbench.detection.settings import AnalysisSettings, BoundsSource, settle_samples
from workbench.detection.uncertainty import UConfiguration
from workbench.simulation.runs import SimulationSettings
from workbench.study.config import StudyConfig
from workbench.study.validation import filter_named

Formulation = Literal["rigid", "fl1", "fl2"]


def absolute(path: str) -> str:
    """``path`` made absolute ("" stays "").

    Parameters
    ----------
    path : str
        A file path, relative to the working directory, or "".

    Returns
    -------
    str
        The resolved path, or "".
    """
    return str(Path(path).resolve()) if path else ""


@dataclass(frozen=True)
class PlantSpec:
    """Which plant a run drives: a robot's built-in FMU, or an external FMU with its map.

    Parameters
    ----------
    robot : str
        Catalog name or absolute path of a robot file (its model is the residual's model).
    model : {"rigid", "elastic"}
        Dynamic model of the robot.
    fmu : str
        Absolute path of an external FMU ("" for the built-in plant).
    map : str
        Absolute path of the external FMU's variable map ("" for our names).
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
    """Settings shared by the runs of a campaign.

    The ``[study]`` keys of :class:`workbench.study.config.StudyConfig` (where they are declared,
    with their defaults), paths absolute, and the ``[campaign]`` table's ``coverage`` and
    ``observer_gains``.

    Parameters
    ----------
    duration : float
        Length of each co-simulation (s).
    speed : float
        Speed factor of the trajectories.
    ts : float
        Sampling time (s).
    settle_time : float
        Time left out at the start of every analysis (s).
    bounds_from : {"estimated", "reference", "motion"}
        Source of v_max, a_max for the derivative bounds A_d, A_dd.
    monte_carlo_draws : int
        Draws of δχ for the coverage rows.
    filters_file : str
        Absolute path of a file of user filters, or "".
    estimate : str
        Absolute path of an identification estimate (χ* of the ``"estimate"`` runs), or "".
    coverage : bool
        Whether runs also compute the Monte Carlo coverage rows.
    observer_gains : tuple of float
        K_O (1/s) of the momentum observers run on each run's data.
    observer_form : str
        Discrete form of the observers (``"exact"``, ``"euler"``, ``"trapezoidal"``).
    """

    duration: float
    speed: float
    ts: float
    settle_time: float
    bounds_from: BoundsSource
    monte_carlo_draws: int
    filters_file: str
    estimate: str
    coverage: bool
    observer_gains: tuple[float, ...]
    observer_form: ObserverForm

    @classmethod
    def of(cls, study: StudyConfig, *, coverage: bool, observer_gains: tuple[float, ...]):
        """The shared settings of a campaign whose ``[study]`` table is ``study``.

        Parameters
        ----------
        study : StudyConfig
            The campaign file's ``[study]`` table.
        coverage : bool
            Whether runs also compute the Monte Carlo coverage rows.
        observer_gains : tuple of float
            K_O (1/s) of the observers run on each run's data.

        Returns
        -------
        RunSettings
            The shared settings.

        Raises
        ------
        ConfigError
            For ``bounds_from = "limits"`` or ``"axes"``: a campaign's runs vary the robot, and
            their per-axis lists do not follow.
        """
        if study.bounds_from in ("limits", "axes"):
            raise ConfigError(
                f"{study.source}: study.bounds_from = {study.bounds_from!r}: a campaign takes "
                '"estimated", "reference" or "motion" bounds (its runs vary the robot, '
                "the per-axis v_max, a_max do not follow)"
            )
        return cls(
            duration=study.duration,
            speed=study.speed,
            ts=study.ts,
            settle_time=study.settle_time,
            bounds_from=study.bounds_from,
            monte_carlo_draws=study.monte_carlo_draws,
            filters_file=absolute(study.filters_file),
            estimate=absolute(study.estimate),
            coverage=coverage,
            observer_gains=observer_gains,
            observer_form=study.observer_form,
        )


@dataclass(frozen=True)
class CampaignRun:
    """One independent run: a plant, a trajectory, a parameter draw, a filter.

    It runs the direct residual and, on the same record and χ*, the momentum observer with each
    of the settings' ``observer_gains`` (velocities from the run's filter).

    Parameters
    ----------
    plant : PlantSpec
        The plant it drives.
    trajectory : str
        ``"T1"`` or ``"T2"``.
    uncertainty : UConfiguration or None
        The U-configuration drawn with ``derived_seed(seed, name)``; None for the estimate.
    differentiation : str
        Built-in scheme or a filter of the settings' filters_file.
    formulation : {"rigid", "fl1", "fl2"}
        ``"rigid"``, or ``"fl1"``/``"fl2"`` for an elastic model.
    kappa : float
        Encoder resolution (rad), joint and motor.
    k : float
        Coverage factor of the envelopes.
    seed : int
        Seed of the run (its draws depend on it and on their label only).
    settings : RunSettings
        The settings all runs of the campaign share.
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
        """The run's inputs as flat columns (prefixed to its rows, and of failures.csv).

        Returns
        -------
        dict
            ``run`` (the key), ``robot``, ``fmu``, ``kappa``, ``k``, ``seed``.
        """
        return {
            "run": self.key,
            "robot": self.plant.robot,
            "fmu": self.plant.fmu,
            "kappa": self.kappa,
            "k": self.k,
            "seed": self.seed,
        }

    def analysis(self) -> AnalysisSettings:
        """The run's analysis settings (its κ, k and seed with the campaign's shared ones).

        Returns
        -------
        AnalysisSettings
            What its detectors are evaluated with.
        """
        s = self.settings
        return AnalysisSettings(
            ts=s.ts,
            settle_samples=settle_samples(s.settle_time, s.ts),
            bounds_from=s.bounds_from,
            kappa=self.kappa,
            k=self.k,
            monte_carlo_draws=s.monte_carlo_draws,
            seed=self.seed,
        )

    def simulation(self) -> SimulationSettings:
        """How the run co-simulates its trajectory.

        Returns
        -------
        SimulationSettings
            Duration, ts and speed of the campaign, the run's κ.
        """
        s = self.settings
        return SimulationSettings(duration=s.duration, ts=s.ts, speed=s.speed, kappa=self.kappa)

    def scheme(self) -> DiscreteFilter:
        """The run's differentiation filter (built in, or of the filters_file).

        Returns
        -------
        filters.DiscreteFilter
            The filter named by :attr:`differentiation` at the campaign's ts.
        """
        s = self.settings
        return filter_named(self.differentiation, ts=s.ts, filters_file=s.filters_file)

    def observers(self) -> list[MomentumObserver]:
        """The momentum observers run on this run's data (none unless :attr:`observe`).

        Returns
        -------
        list of MomentumObserver
            One per gain of the settings' ``observer_gains``.
        """
        if not self.observe:
            return []
        s = self.settings
        return [MomentumObserver(g, ts=s.ts, form=s.observer_form) for g in s.observer_gains]


@dataclass(frozen=True)
class RunRows:
    """What one run produces: its rows of the summary and (optionally) coverage tables.

    Parameters
    ----------
    summary : list of dict
        Rows of the summary table.
    coverage : list of dict
        Rows of the coverage table (empty unless asked).
    """

    summary: list[dict]
    coverage: list[dict]
