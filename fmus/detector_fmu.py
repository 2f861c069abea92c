"""Build the detector FMU: FMI 2.0 co-simulation, one C translation unit, cached by content.

The sources are the detector's (:mod:`fmus.detector_source`, :mod:`fmus.detector_wrapper`)
behind the FMI layer of :mod:`fmus.detector_fmi2`; the archive, the cache keyed by the SHA-256
of everything that goes into it and the integrity record beside it are the plant FMU's
(:func:`fmus.build.cached_fmu`, :func:`fmus.build.copy_atomically`).
"""

from __future__ import annotations

import hashlib
import os
import re
import uuid
from pathlib import Path
from xml.sax.saxutils import quoteattr

from filters.errors import ConfigError, ToolchainError
from fmus.build import PlantSources, cached_fmu, check_output, copy_atomically, platform_folder
from fmus.detector_fmi2 import fmi2_layer
from fmus.detector_source import DetectorSpec, terms_source
from fmus.detector_wrapper import wrapper_source
from fmus.model_description import UNITS
from fmus.wrapper_source import _FMI2_TYPES
from identification.toolchain import c_compiler, compiler_identity


def _variables(spec: DetectorSpec) -> list[str]:
    n = spec.n
    blocks = [("q_meas", "joint encoder", "rad"), ("tau_m", "motor torque", "N.m")]
    if spec.elastic:
        blocks.append(("theta_meas", "motor encoder", "rad"))
    rows, reference = [], 0
    for name, text, unit in blocks:
        for j in range(1, n + 1):
            rows.append(_scalar(f"{name}[{j}]", reference, 'causality="input" '
                                'variability="continuous"', f"{text}, axis {j}",
                                f'<Real unit="{unit}" start="0"/>'))  # fmt: skip
            reference += 1
    outputs = 'causality="output" variability="discrete" initial="calculated"'
    for name, text in (("r", "residual"), ("threshold", "adaptive threshold")):
        for j in range(1, n + 1):
            rows.append(_scalar(f"{name}[{j}]", reference, outputs, f"{text}, axis {j}",
                                '<Real unit="N.m"/>'))  # fmt: skip
            reference += 1
    parameter = 'causality="parameter" variability="fixed" initial="exact"'
    rows.append(_scalar("k", reference, parameter, "coverage factor of the envelopes",
                        f'<Real start="{spec.k!r}" min="0"/>'))  # fmt: skip
    for j in range(1, n + 1):
        rows.append(_scalar(f"alarm[{j}]", j - 1, outputs, f"alarm of axis {j}", "<Boolean/>"))
    rows.append(_scalar("alarm", n, outputs, "alarm of any axis", "<Boolean/>"))
    rows.append(_scalar("persistence", 0, parameter, "samples beyond the threshold for an alarm",
                        f'<Integer start="{spec.persistence}" min="1"/>'))  # fmt: skip
    return rows


def _scalar(name, reference, attributes, description, typed) -> str:
    return (
        f'    <ScalarVariable name={quoteattr(name)} valueReference="{reference}" '
        f"{attributes} description={quoteattr(description)}>\n      {typed}\n"
        "    </ScalarVariable>"
    )


def detector_description(spec: DetectorSpec, identifier: str, guid: str) -> str:
    """``modelDescription.xml`` of the detector FMU (FMI 2.0, co-simulation only).

    Parameters
    ----------
    spec : DetectorSpec
        The detector.
    identifier : str
        Model identifier (the library's name).
    guid : str
        The GUID.

    Returns
    -------
    str
        The XML text.
    """
    rows = _variables(spec)
    units = "\n".join(
        f'    <Unit name="{name}"><BaseUnit {UNITS[name]}/></Unit>' for name in ("rad", "N.m")
    )
    outputs = [i + 1 for i, row in enumerate(rows) if 'causality="output"' in row]
    inputs = " ".join(str(i + 1) for i, row in enumerate(rows) if 'causality="input"' in row)
    structure = "\n".join(
        [f'      <Unknown index="{i}" dependencies="{inputs}"/>' for i in outputs]
    )
    initial = "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
    body = "\n".join(rows)
    text = f"online collision detector {spec.label}: residual, adaptive threshold, alarms"
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{guid}"
  description={quoteattr(text)} generationTool="impact-workbench"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"
    providesDirectionalDerivative="false"/>
  <UnitDefinitions>
{units}
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stepSize="{spec.ts!r}"/>
  <ModelVariables>
{body}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{structure}
    </Outputs>
    <InitialUnknowns>
{initial}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def detector_sources(spec: DetectorSpec, *, compiler: str) -> PlantSources:
    """The FMU's C source and model description, the GUID from their hash.

    Parameters
    ----------
    spec : DetectorSpec
        The detector.
    compiler : str
        The C compiler command (its identity is part of the digest).

    Returns
    -------
    PlantSources
        Source, model description and digest (the plant FMU's record of them).
    """
    identifier = re.sub(r"[^A-Za-z0-9]+", "_", f"detector_{spec.label}")

    def render(guid: str) -> tuple[str, str]:
        source = (
            _FMI2_TYPES.format()
            + f'#define GUID "{guid}"\n'
            + terms_source(spec, export=False)
            + wrapper_source(spec, standalone=False)
            + fmi2_layer()
        )
        return source, detector_description(spec, identifier, guid)

    draft = "\0".join([*render("{GUID}"), compiler_identity(compiler), "detector"])
    digest = hashlib.sha256(draft.encode()).hexdigest()
    source, xml = render("{" + str(uuid.UUID(digest[:32])) + "}")
    return PlantSources(identifier, source, xml, digest[:20], "2.0")


def build_detector_fmu(spec: DetectorSpec, output: str | os.PathLike | None = None) -> Path:
    """Build (or take from the cache) the detector's FMI 2.0 co-simulation FMU.

    Parameters
    ----------
    spec : DetectorSpec
        The detector (:func:`workbench.deploy.codegen.detector_spec`).
    output : path, optional
        Copy the FMU there too (written atomically).

    Returns
    -------
    pathlib.Path
        ``output`` when given, else the cached FMU.

    Raises
    ------
    ToolchainError
        No C compiler, a failed compilation, or not 64-bit Linux.
    ConfigError
        An ``output`` that is a folder or cannot be written.
    """
    compiler = c_compiler()
    if compiler is None:
        raise ToolchainError("no C compiler found (looked for $CC, cc, gcc): install gcc or set CC")
    platform_folder()
    sources = detector_sources(spec, compiler=compiler)
    target = None if output is None else check_output(Path(output), sources.model_identifier)
    cached = cached_fmu(sources, compiler)
    if target is None:
        return cached
    try:
        return copy_atomically(cached, target)
    except OSError as error:
        raise ConfigError(f"FMU output {target}: cannot be written ({error.strerror})") from error
