"""Build the detector FMU: FMI 2.0 (or 3.0) co-simulation, one C translation unit, cached.

The sources are the detector's (:mod:`fmus.detector_source`, :mod:`fmus.detector_wrapper`)
behind the FMI layer of :mod:`fmus.detector_fmi2` or :mod:`fmus.detector_fmi3`, with the model
description of :mod:`fmus.detector_description`; the archive, the cache keyed by the SHA-256
of everything that goes into it and the integrity record beside it are the plant FMU's
(:func:`fmus.build.cached_fmu`, :func:`fmus.build.copy_atomically`).
"""

from __future__ import annotations

import hashlib
import os
import re
import uuid
from pathlib import Path

from filters.errors import ConfigError, ToolchainError
from fmus.build import PlantSources, cached_fmu, check_output, copy_atomically, platform_folder
from fmus.detector_description import detector_description
from fmus.detector_fmi2 import fmi2_layer
from fmus.detector_fmi3 import fmi3_layer, fmi3_types
from fmus.detector_source import DetectorSpec, terms_source
from fmus.detector_wrapper import wrapper_source
from fmus.fmi2_skeleton import FMI2_TYPES
from fmus.wrapper_source import FMIVersion
from identification.toolchain import c_compiler, compiler_identity


def _check_version(fmi_version: str, array_variables: bool) -> None:
    if fmi_version not in ("2.0", "3.0"):
        raise ConfigError(f"detector FMU: fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    if array_variables and fmi_version != "3.0":
        raise ConfigError(
            "detector FMU: array variables need fmi_version '3.0' (FMI 2.0 has scalars only)"
        )


def detector_sources(spec: DetectorSpec, *, compiler: str, fmi_version: FMIVersion = "2.0",
                     array_variables: bool = False) -> PlantSources:  # fmt: skip
    """The FMU's C source and model description, the GUID from their hash.

    Parameters
    ----------
    spec : DetectorSpec
        The detector.
    compiler : str
        The C compiler command (its identity is part of the digest).
    fmi_version : {"2.0", "3.0"}
        FMI version of the FMU.
    array_variables : bool
        FMI 3.0 only: each per-axis block as one array variable of dimension n.

    Returns
    -------
    PlantSources
        Source, model description and digest (the plant FMU's record of them).

    Raises
    ------
    ConfigError
        Another ``fmi_version``, or array variables with FMI 2.0.
    """
    _check_version(fmi_version, array_variables)
    suffix = "" if fmi_version == "2.0" else "_fmi3" + ("_arrays" if array_variables else "")
    identifier = re.sub(r"[^A-Za-z0-9]+", "_", f"detector_{spec.label}{suffix}")

    def render(guid: str) -> tuple[str, str]:
        head = FMI2_TYPES.format() if fmi_version == "2.0" else fmi3_types()
        model = terms_source(spec, export=False) + wrapper_source(spec, standalone=False)
        layer = (
            fmi2_layer() if fmi_version == "2.0" else fmi3_layer(array_variables=array_variables)
        )
        xml = detector_description(spec, identifier, guid, fmi_version=fmi_version,
                                   array_variables=array_variables)  # fmt: skip
        return head + f'#define GUID "{guid}"\n' + model + layer, xml

    draft = "\0".join([*render("{GUID}"), compiler_identity(compiler), "detector"])
    digest = hashlib.sha256(draft.encode()).hexdigest()
    source, xml = render("{" + str(uuid.UUID(digest[:32])) + "}")
    return PlantSources(identifier, source, xml, digest[:20], fmi_version)


def build_detector_fmu(spec: DetectorSpec, output: str | os.PathLike | None = None, *,
                       fmi_version: FMIVersion = "2.0",
                       array_variables: bool = False) -> Path:  # fmt: skip
    """Build (or take from the cache) the detector's FMI 2.0 (or 3.0) co-simulation FMU.

    Parameters
    ----------
    spec : DetectorSpec
        The detector (:func:`workbench.deploy.codegen.detector_spec`).
    output : path, optional
        Copy the FMU there too (written atomically).
    fmi_version : {"2.0", "3.0"}
        FMI version of the FMU: the same generated detector behind either layer.
    array_variables : bool
        FMI 3.0 only: declare each per-axis block (``q_meas``, ``r``, ``alarm`` …) as one array
        variable of dimension n instead of n scalars.

    Returns
    -------
    pathlib.Path
        ``output`` when given, else the cached FMU.

    Raises
    ------
    ToolchainError
        No C compiler, a failed compilation, or not 64-bit Linux.
    ConfigError
        An ``output`` that is a folder or cannot be written; another ``fmi_version``, or array
        variables with FMI 2.0.
    """
    _check_version(fmi_version, array_variables)
    compiler = c_compiler()
    if compiler is None:
        raise ToolchainError("no C compiler found (looked for $CC, cc, gcc): install gcc or set CC")
    platform_folder(fmi_version)
    sources = detector_sources(spec, compiler=compiler, fmi_version=fmi_version,
                               array_variables=array_variables)  # fmt: skip
    target = None if output is None else check_output(Path(output), sources.model_identifier)
    cached = cached_fmu(sources, compiler)
    if target is None:
        return cached
    try:
        return copy_atomically(cached, target)
    except OSError as error:
        raise ConfigError(f"FMU output {target}: cannot be written ({error.strerror})") from error
