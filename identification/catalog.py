"""The built-in robot catalog and :func:`load_robot`."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from identification.robot import Robot
from identification.robot_file import RobotFileError, read_robot_file

DEFAULT_ROBOT = "tx40"


def catalog_names() -> tuple[str, ...]:
    """Names of the robots of the built-in catalog.

    Returns
    -------
    tuple of str
        The names, sorted.
    """
    folder = resources.files("identification.robots")
    return tuple(sorted(item.name[:-5] for item in folder.iterdir() if item.name.endswith(".toml")))


def catalog_path(name: str) -> Path:
    """Path of the description file of catalog robot ``name``.

    Parameters
    ----------
    name : str
        A catalog name (see :func:`catalog_names`).

    Returns
    -------
    pathlib.Path
        The TOML file.

    Raises
    ------
    RobotFileError
        When ``name`` is not in the catalog; the message lists the names that are.
    """
    if name not in catalog_names():
        raise RobotFileError(
            name, f"is neither a robot file nor a catalog robot ({', '.join(catalog_names())})"
        )
    return Path(str(resources.files("identification.robots") / f"{name}.toml"))


def load_robot(name_or_path: str | Path = DEFAULT_ROBOT, *, tip: str | None = None) -> Robot:
    """Load a robot from the built-in catalog by name, or from a description file by path.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A catalog name (``"tx40"``, ``"tx40-elastic"``, ``"puma560"``, ``"panda"`` …), the path
        of a TOML robot file, or the path of a URDF file (``.urdf``). A string that names an
        existing file is read as a file.
    tip : str, optional
        For a URDF, or a robot file or catalog robot that names one, the tip link of the chain
        (by default the file's ``tip``, else the end of the unique chain of movable joints).

    Returns
    -------
    Robot
        The robot.

    Raises
    ------
    RobotFileError
        For an unknown name or a bad file (the message names the file, joint or link and
        field); :class:`~identification.urdf.UrdfError`, a subclass, for a bad URDF.
    """
    path = Path(name_or_path)
    if path.suffix.lower() == ".urdf":
        from identification.urdf_chain import read_urdf_robot

        return read_urdf_robot(path, tip=tip)
    if isinstance(name_or_path, Path) or path.suffix == ".toml" or path.exists():
        return read_robot_file(path, tip=tip)
    return read_robot_file(catalog_path(str(name_or_path)), tip=tip)
