"""Open an FMU file and refuse, with a clear message, the ones the master cannot drive.

Accepted: a zip with a ``modelDescription.xml`` of FMI 2.0 (or 3.0), a co-simulation interface
and a binary for this platform (FMI 2.0 standard, section 2.3 for the archive layout).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
from fmpy.model_description import ModelDescription, read_model_description

from fmus.errors import FMUFileError


def binary_folder(fmi_major: int) -> str:
    """The ``binaries/`` folder of this platform for an FMI major version.

    Parameters
    ----------
    fmi_major : int
        2 or 3.

    Returns
    -------
    str
        fmpy's platform name (FMI 2.0, ``linux64``) or platform tuple (FMI 3.0,
        ``x86_64-linux``).
    """
    return fmpy.platform if fmi_major == 2 else fmpy.platform_tuple


def read_checked_description(path: str | Path) -> ModelDescription:
    """Read the model description of ``path`` after checking that the master can drive it.

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU file.

    Returns
    -------
    fmpy.model_description.ModelDescription
        Its model description.

    Raises
    ------
    FMUFileError
        When the file is missing, not a zip, has no model description, is not FMI 2.0/3.0,
        offers no co-simulation interface or has no binary for this platform.
    """
    path = Path(path)
    if not path.is_file():
        raise FMUFileError(f"FMU {path}: no such file")
    if not zipfile.is_zipfile(path):
        raise FMUFileError(f"FMU {path}: not a valid zip archive (an FMU is a zip file)")
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
    if "modelDescription.xml" not in names:
        raise FMUFileError(f"FMU {path}: the archive has no modelDescription.xml")
    try:
        description = read_model_description(str(path))
    except Exception as error:  # fmpy raises bare Exception for schema errors
        raise FMUFileError(f"FMU {path}: invalid modelDescription.xml: {error}") from error
    major = int(str(description.fmiVersion).split(".")[0])
    if major not in (2, 3):
        raise FMUFileError(
            f"FMU {path}: FMI {description.fmiVersion}; the master drives FMI 2.0 and 3.0 only"
        )
    if description.coSimulation is None:
        raise FMUFileError(
            f"FMU {path}: no co-simulation interface (model exchange only); export it as "
            "co-simulation"
        )
    identifier = description.coSimulation.modelIdentifier
    folder = binary_folder(major)
    binary = f"binaries/{folder}/{identifier}{fmpy.sharedLibraryExtension}"
    if binary not in names:
        available = sorted({n.split("/")[1] for n in names if n.startswith("binaries/")} - {""})
        raise FMUFileError(
            f"FMU {path}: no binary for this platform ({binary}); it has "
            f"{', '.join(available) or 'no binaries'}"
        )
    return description
