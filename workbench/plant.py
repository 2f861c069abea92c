"""Which plant a simulation runs: a robot's built-in FMU, or an external FMU with a map.

A simulation config names its plant in a ``[plant]`` table, either ``robot = "tx40"`` (with
``elastic`` and ``substeps``) or ``fmu = "arm.fmu"`` with an optional ``map = "arm.toml"`` (paths
relative to the config file). :meth:`PlantSpec.resolve` gives the FMU to drive and the mapping.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from filters.errors import ConfigError
from fmus import VariableMap, build_plant_fmu, read_variable_map
from identification import load_robot

KEYS = {"robot", "elastic", "substeps", "fmu", "map"}


@dataclass(frozen=True)
class PlantSpec:
    """A plant: ``robot`` (catalog name or robot file) or ``fmu`` (external, with ``map``).

    Attributes
    ----------
    robot : str or None
        Catalog name or robot file of a built-in plant.
    elastic : bool
        Elastic-joint built-in plant.
    substeps : int or None
        RK4 substeps of the built-in plant (default of :func:`fmus.build_plant_fmu`).
    fmu : pathlib.Path or None
        An external FMI 2.0 co-simulation FMU.
    map : pathlib.Path or None
        Mapping file from our variable names to the external FMU's.
    """

    robot: str | None = None
    elastic: bool = False
    substeps: int | None = None
    fmu: Path | None = None
    map: Path | None = None

    def __post_init__(self):
        if (self.robot is None) == (self.fmu is None):
            raise ConfigError("[plant] needs exactly one of 'robot' and 'fmu'")
        if self.map is not None and self.fmu is None:
            raise ConfigError("[plant] 'map' applies to an external 'fmu' only")

    @classmethod
    def from_table(cls, table: dict, *, base: Path | None = None) -> PlantSpec:
        """Read a ``[plant]`` table; relative paths are taken from ``base`` (the config folder)."""
        unknown = set(table) - KEYS
        if unknown:
            raise ConfigError(
                f"[plant]: unknown key(s) {', '.join(sorted(unknown))}; accepted: "
                f"{', '.join(sorted(KEYS))}"
            )
        base = base or Path.cwd()

        def path(key: str) -> Path | None:
            return None if key not in table else base / Path(table[key])

        return cls(
            robot=table.get("robot"),
            elastic=bool(table.get("elastic", False)),
            substeps=table.get("substeps"),
            fmu=path("fmu"),
            map=path("map"),
        )

    def resolve(self) -> tuple[Path, VariableMap | None]:
        """The FMU file to drive (building the robot's plant if needed) and the mapping."""
        if self.fmu is not None:
            return self.fmu, read_variable_map(self.map) if self.map is not None else None
        robot = load_robot(self.robot)
        return build_plant_fmu(robot, elastic=self.elastic, substeps=self.substeps), None
