"""Build the arm-plant FMU: generated C, FMI 2.0 (or 3.0) wrapper, model description, zip.

The FMU is built in the cache folder (:func:`identification.compiled.cache_directory`) under the
SHA-256 of everything that goes into it (C source, model description, compiler and flags), so a
changed robot or option never reuses a stale FMU. Beside it a record holds the built file's
SHA-256 and size; a cached FMU that no longer matches it (truncated, altered) is rebuilt, never
used. Nothing is built at import time.
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import shutil
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

from filters.errors import ConfigError, ToolchainError
from fmus.model_description import model_description_xml
from fmus.model_description3 import model_description3_xml
from fmus.plant_terms import plant_terms_from_robot
from fmus.wrapper_source import FMIVersion, wrapper_source
from identification.robot import Robot
from identification.toolchain import (
    c_compiler,
    cache_directory,
    cached_build,
    compile_shared,
    compiler_identity,
)

FMU_COMPILE_FLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-fvisibility=hidden")
DEFAULT_SUBSTEPS = {False: 1, True: 8}
"""RK4 substeps per communication step: 1 for the rigid plant, 8 for the elastic one, whose
joint modes (up to sqrt(K/J) ≈ 500–800 rad/s on tx40-elastic) need h ≲ 0.2 ms for accuracy."""
DEFAULT_STEP_SIZE = 1e-3


@dataclass(frozen=True)
class PlantSources:
    """Everything an FMU is made of, before compilation.

    Parameters
    ----------
    model_identifier : str
        Name of the shared library and of the model.
    c_source : str
        The one C translation unit (generated terms, RK4, FMI 2.0 or 3.0 functions).
    model_description : str
        ``modelDescription.xml``.
    digest : str
        Hash of the sources, compiler and flags (the cache key).
    fmi_version : {"2.0", "3.0"}
        The FMI version of the wrapper and model description.
    """

    model_identifier: str
    c_source: str
    model_description: str
    digest: str
    fmi_version: FMIVersion = "2.0"


def _identifier(robot: Robot, elastic: bool) -> str:
    kind = "elastic" if elastic else "rigid"
    return re.sub(r"[^A-Za-z0-9]+", "_", f"{robot.name}_{kind}_plant")


def plant_sources(
    robot: Robot,
    *,
    elastic: bool = False,
    substeps: int | None = None,
    fault_injection: bool = False,
    compiler: str = "cc",
    fmi_version: FMIVersion = "2.0",
    array_variables: bool = False,
) -> PlantSources:
    """Generate the sources of the plant FMU of ``robot`` (no compilation).

    The GUID is derived from the hash of the sources written with a placeholder GUID, so that the
    same inputs always give the same FMU.

    Parameters
    ----------
    robot : Robot
        The robot (catalog or file, see :func:`identification.load_robot`).
    elastic : bool
        Generate the elastic-joint plant (2)–(3) instead of the rigid one (1).
    substeps : int, optional
        RK4 steps per communication step, at least 1; default :data:`DEFAULT_SUBSTEPS`.
    fault_injection : bool
        Add the test parameters ``fault_time``, ``fault_status``, ``nan_time``.
    compiler : str
        C compiler command; its identity is part of the digest.
    fmi_version : {"2.0", "3.0"}
        FMI version of the wrapper and model description.
    array_variables : bool
        FMI 3.0 only: each block as one array variable of dimension n.

    Returns
    -------
    PlantSources
        The C source, model description and digest.

    Raises
    ------
    ConfigError
        When ``fmi_version`` is neither "2.0" nor "3.0", ``array_variables`` is asked with FMI
        2.0, or ``substeps`` < 1.
    """
    if fmi_version not in ("2.0", "3.0"):
        raise ConfigError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    if array_variables and fmi_version != "3.0":
        raise ConfigError("array variables need fmi_version '3.0' (FMI 2.0 has scalars only)")
    substeps = DEFAULT_SUBSTEPS[elastic] if substeps is None else int(substeps)
    if substeps < 1:
        raise ConfigError(f"substeps must be at least 1, got {substeps}")
    terms = plant_terms_from_robot(robot, elastic=elastic)
    identifier = _identifier(robot, elastic)
    kind = "elastic-joint (2)-(3)" if elastic else "rigid (1)"
    description = f"{robot.name}: {kind} arm plant, RK4 with {substeps} substep(s) per step"

    def render(guid: str) -> tuple[str, str]:
        wrapper = wrapper_source(
            n=terms.n,
            elastic=elastic,
            guid=guid,
            substeps=substeps,
            work_sizes=terms.work_sizes,
            motor_inertia=terms.motor_inertia,
            stiffness=terms.stiffness,
            coulomb=terms.coulomb,
            fault_injection=fault_injection,
            fmi_version=fmi_version,
            array_variables=array_variables,
        )
        describe = model_description_xml if fmi_version == "2.0" else model_description3_xml
        xml = describe(
            model_identifier=identifier,
            description=description,
            guid=guid,
            n=terms.n,
            elastic=elastic,
            substeps=substeps,
            step_size=DEFAULT_STEP_SIZE,
            fault_injection=fault_injection,
            **({"array_variables": True} if array_variables else {}),
        )
        return terms.c_source() + wrapper, xml

    # FMI 2.0 keeps its historical key; any other version is part of the key too.
    version_key = [] if fmi_version == "2.0" else [f"fmi_version={fmi_version}"]
    version_key += ["array_variables"] if array_variables else []
    identity = compiler_identity(compiler)
    draft = "\0".join([*render("{GUID}"), identity, *FMU_COMPILE_FLAGS, *version_key])
    digest = hashlib.sha256(draft.encode()).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    source, xml = render(guid)
    return PlantSources(identifier, source, xml, digest[:20], fmi_version)


ARCHITECTURES = {"x86_64": "x86_64", "amd64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}
"""``platform.machine()`` names → the architecture of FMI 3.0's platform tuples."""


def platform_folder(fmi_version: FMIVersion = "2.0") -> str:
    """The binaries folder of this platform for an FMU of the given FMI version.

    From the machine's architecture: ``linux64`` for FMI 2.0 on any 64-bit Linux (section 2.3
    names no architecture), ``<arch>-linux`` for FMI 3.0 (section 2.5.1.1: ``x86_64-linux``,
    ``aarch64-linux``), the names fmpy looks for.

    Parameters
    ----------
    fmi_version : {"2.0", "3.0"}
        FMI version of the FMU.

    Returns
    -------
    str
        The folder's name under ``binaries/``.

    Raises
    ------
    ToolchainError
        On a platform the plant FMU cannot be built for.
    """
    architecture = ARCHITECTURES.get(platform.machine().lower())
    if platform.system() == "Linux" and platform.architecture()[0] == "64bit" and architecture:
        return "linux64" if fmi_version == "2.0" else f"{architecture}-linux"
    raise ToolchainError(
        f"building the plant FMU needs 64-bit Linux on x86_64 or aarch64 (found "
        f"{platform.system()} {platform.architecture()[0]} {platform.machine()})"
    )


def _compile(sources: PlantSources, compiler: str, scratch: Path) -> Path:
    return compile_shared(
        sources.c_source,
        scratch / f"{sources.model_identifier}.so",
        compiler=compiler,
        flags=FMU_COMPILE_FLAGS,
        what="the plant FMU",
    )


def _zip_fmu(sources: PlantSources, library: Path, target: Path) -> None:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", sources.model_description)
        folder = platform_folder(sources.fmi_version)
        archive.write(library, f"binaries/{folder}/{library.name}")
        archive.writestr(f"sources/{sources.model_identifier}.c", sources.c_source)


def build_plant_fmu(
    robot: Robot,
    *,
    elastic: bool = False,
    substeps: int | None = None,
    output: str | os.PathLike | None = None,
    fault_injection: bool = False,
    compiler: str | None = None,
    fmi_version: FMIVersion = "2.0",
    array_variables: bool = False,
) -> Path:
    """Build (or take from the cache) the FMI 2.0 (or 3.0) co-simulation FMU of a robot's plant.

    The plant integrates the rigid model (1) or the elastic-joint model (2)–(3), with viscous
    and stick–slip Coulomb friction (:mod:`fmus.wrapper_source`), by classical RK4 with
    ``substeps`` steps per communication step, the stops of the axes located inside the step.

    Parameters
    ----------
    robot : Robot
        The robot (catalog or file, see :func:`identification.load_robot`).
    elastic : bool
        Build the elastic-joint plant.
    substeps : int, optional
        RK4 steps per communication step (default :data:`DEFAULT_SUBSTEPS`); also the start
        value of the FMU's ``substeps`` parameter.
    output : path, optional
        Copy the FMU there too (written atomically).
    fault_injection : bool
        Add the test parameters ``fault_time``, ``fault_status``, ``nan_time`` with which a
        master's fault handling can be exercised. Off for every real use.
    compiler : str, optional
        C compiler command; default :func:`identification.compiled.c_compiler`.
    fmi_version : {"2.0", "3.0"}
        FMI version of the FMU: the same generated plant behind an FMI 2.0 or an FMI 3.0
        co-simulation interface (:mod:`fmus.fmi3_source`); part of the cache key.
    array_variables : bool
        FMI 3.0 only: declare each block (``tau_m``, ``q`` …) as one array variable of
        dimension n instead of n scalars ``tau_m[1]`` …; part of the cache key.

    Returns
    -------
    pathlib.Path
        ``output`` when given, else the cached FMU.

    Raises
    ------
    ToolchainError
        When no C compiler is found, compilation fails or the platform is not 64-bit Linux.
    ConfigError
        When ``output`` is a folder, lies under a file, or cannot be written (the message
        names it).
    """
    compiler = compiler or c_compiler()
    if compiler is None:
        raise ToolchainError(
            "no C compiler found (looked for $CC, cc, gcc): building an FMU needs one; install "
            "it, e.g. 'apt-get install gcc', or set CC"
        )
    platform_folder()
    target = None if output is None else check_output(Path(output), _identifier(robot, elastic))
    sources = plant_sources(
        robot,
        elastic=elastic,
        substeps=substeps,
        fault_injection=fault_injection,
        compiler=compiler,
        fmi_version=fmi_version,
        array_variables=array_variables,
    )
    cached = cached_fmu(sources, compiler)
    if target is None:
        return cached
    try:
        return copy_atomically(cached, target)
    except OSError as error:
        raise ConfigError(
            f"FMU output {target}: cannot be written ({error.strerror or error}); give a file "
            "in a folder you can write"
        ) from error


def check_output(target: Path, identifier: str) -> Path:
    """Refuse, before any work, an output path the FMU cannot be written to.

    Parameters
    ----------
    target : pathlib.Path
        Where the FMU is to be written.
    identifier : str
        The model identifier, to suggest a file name.

    Returns
    -------
    pathlib.Path
        ``target``.

    Raises
    ------
    ConfigError
        When ``target`` is a folder, an existing file that is not an FMU (a zip archive), or
        one of its parents is an existing file.
    """
    if target.is_dir():
        raise ConfigError(
            f"FMU output {target}: is a directory; give the FMU's file name, e.g. "
            f"{target / (identifier + '.fmu')}"
        )
    for parent in target.parents:
        if parent.exists() and not parent.is_dir():
            raise ConfigError(
                f"FMU output {target}: {parent} is a file, not a folder; give a file in a folder"
            )
    if target.is_file() and not zipfile.is_zipfile(target):
        raise ConfigError(
            f"FMU output {target}: an existing file that is not an FMU; it is not replaced: "
            "remove it or give another name"
        )
    return target


def cached_fmu(sources: PlantSources, compiler: str) -> Path:
    """The cached FMU of ``sources``, built when absent or damaged.

    A cached FMU is used only when its size and SHA-256 match the record written beside it when
    it was built (:func:`identification.toolchain.cache_problem`); a truncated or altered one,
    or one without a record, is logged and rebuilt.

    Parameters
    ----------
    sources : PlantSources
        The FMU's sources (their digest names the cached file).
    compiler : str
        The C compiler command.

    Returns
    -------
    pathlib.Path
        The cached FMU, intact.

    Raises
    ------
    ToolchainError
        When compilation fails.
    """
    cached = cache_directory() / "fmus" / f"{sources.model_identifier}-{sources.digest}.fmu"

    def build_into(scratch: Path) -> Path:
        archive = scratch / cached.name
        _zip_fmu(sources, _compile(sources, compiler, scratch), archive)
        return archive

    return cached_build(cached, build_into, what="cached FMU")


def copy_atomically(source: Path, target: Path) -> Path:
    """Copy ``source`` to ``target`` through a temporary file in the target's folder.

    Parameters
    ----------
    source : pathlib.Path
        The file to copy.
    target : pathlib.Path
        Where to write it (replaced atomically; its folder is created).

    Returns
    -------
    pathlib.Path
        ``target``.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    os.close(handle)
    try:
        shutil.copyfile(source, temporary)
        # mkstemp creates the file private (0600); an FMU is meant to be shared.
        os.chmod(temporary, 0o644)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target
