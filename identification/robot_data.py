"""URDF files of the ``example-robot-data`` package, found where it installs them.

The package (the ``robots`` extra) ships its robot descriptions as data under
``cmeel.prefix/share/example-robot-data/robots``; robot files of the catalog name them as
``urdf = "example-robot-data:panda_description/urdf/panda.urdf"`` and no copy is kept here.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

from filters.errors import ConfigError

PREFIX = "example-robot-data:"
"""How a robot file names a URDF of the package."""
SHARE = "cmeel.prefix/share/example-robot-data/robots"


def robot_data_folder() -> Path:
    """The folder of the package's robot descriptions.

    Returns
    -------
    pathlib.Path
        The ``robots`` folder of the installed package.

    Raises
    ------
    ConfigError
        When the package is not installed (install the ``robots`` extra).
    """
    try:
        distribution = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as error:
        raise ConfigError(
            "the robot needs the URDF files of the 'example-robot-data' package: "
            "pip install 'impact-workbench[robots]'"
        ) from error
    return Path(str(distribution.locate_file(SHARE)))


def resolve_urdf(reference: str, *, relative_to: Path | None = None) -> Path:
    """The path of a URDF named in a robot file.

    Parameters
    ----------
    reference : str
        ``"example-robot-data:<path in the package's robots folder>"``, or a path (relative to
        ``relative_to`` when not absolute).
    relative_to : pathlib.Path, optional
        The folder of the robot file.

    Returns
    -------
    pathlib.Path
        The URDF file (not checked for existence).

    Raises
    ------
    ConfigError
        When a package path is given and the package is not installed.
    """
    if reference.startswith(PREFIX):
        return robot_data_folder() / reference[len(PREFIX) :]
    path = Path(reference)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    return path
