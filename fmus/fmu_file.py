"""Open an FMU file and refuse, with a clear message, the ones the master cannot drive.

Accepted: a zip with a ``modelDescription.xml`` of FMI 2.0 (or 3.0), a co-simulation interface
and a binary for this platform (FMI 2.0 standard, section 2.3 for the archive layout) whose ELF
headers describe a whole shared library of this machine (:mod:`fmus.shared_library`; a
truncated one would kill the process with SIGBUS when loaded).
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path
from xml.etree import ElementTree

import fmpy
from fmpy.model_description import ModelDescription, read_model_description

from fmus.errors import FMUFileError
from fmus.shared_library import shared_library_problem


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
        offers no co-simulation interface, has no binary for this platform or one that is not
        a whole shared library of this platform.
    """
    path = Path(path)
    names = _archive_names(path)
    if "modelDescription.xml" not in names:
        raise FMUFileError(f"FMU {path}: the archive has no modelDescription.xml")
    _check_root(path, _member(path, "modelDescription.xml"))
    try:
        description = read_model_description(str(path))
    except Exception as error:  # fmpy raises bare Exception for schema errors
        text = " ".join(str(error).split()) or type(error).__name__
        raise FMUFileError(f"FMU {path}: invalid modelDescription.xml: {text}") from error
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
    binary = binary_name(description)
    if binary not in names:
        available = sorted({n.split("/")[1] for n in names if n.startswith("binaries/")} - {""})
        raise FMUFileError(
            f"FMU {path}: no binary for this platform ({binary}); it has "
            f"{', '.join(available) or 'no binaries'}"
        )
    problem = shared_library_problem(_member(path, binary))
    if problem:
        raise FMUFileError(
            f"FMU {path}: its binary {binary} is {problem}; rebuild or re-export the FMU"
        )
    return description


def binary_name(description: ModelDescription) -> str:
    """The archive member of the co-simulation binary for this platform.

    Parameters
    ----------
    description : fmpy.model_description.ModelDescription
        The FMU's model description (FMI 2.0 or 3.0, with a co-simulation interface).

    Returns
    -------
    str
        ``binaries/<platform>/<modelIdentifier><extension>``.
    """
    major = int(str(description.fmiVersion).split(".")[0])
    identifier = description.coSimulation.modelIdentifier
    return f"binaries/{binary_folder(major)}/{identifier}{fmpy.sharedLibraryExtension}"


def _check_root(path: Path, xml: bytes) -> None:
    """Refuse text that is not XML, or XML that is not an FMI 2.0/3.0 model description."""
    try:
        root = ElementTree.fromstring(xml)
    except ElementTree.ParseError as error:
        raise FMUFileError(
            f"FMU {path}: modelDescription.xml is not well-formed XML ({error})"
        ) from None
    if root.tag != "fmiModelDescription":
        raise FMUFileError(
            f"FMU {path}: modelDescription.xml has the root element <{root.tag}>, not "
            "<fmiModelDescription>"
        )
    version = root.get("fmiVersion", "")
    if version.split(".")[0] not in ("2", "3"):
        raise FMUFileError(
            f"FMU {path}: modelDescription.xml of FMI {version or '(no fmiVersion)'}; the "
            "master drives FMI 2.0 and 3.0 only"
        )


def _archive_names(path: Path) -> set[str]:
    if path.is_dir():
        raise FMUFileError(f"FMU {path}: is a directory; an FMU is a zip file (.fmu)")
    if not path.is_file():
        raise FMUFileError(f"FMU {path}: no such file")
    if not zipfile.is_zipfile(path):
        raise FMUFileError(f"FMU {path}: not a valid zip archive (an FMU is a zip file)")
    try:
        with zipfile.ZipFile(path) as archive:
            return set(archive.namelist())
    except (zipfile.BadZipFile, OSError) as error:
        raise FMUFileError(f"FMU {path}: a damaged zip archive: {error}") from error


def _member(path: Path, name: str) -> bytes:
    try:
        with zipfile.ZipFile(path) as archive:
            return archive.read(name)
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as error:
        raise FMUFileError(f"FMU {path}: a damaged zip archive ({name}: {error})") from error
