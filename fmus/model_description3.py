"""``modelDescription.xml`` of the FMI 3.0 plant FMU (FMI 3.0 standard, section 2.4).

The same scalar variables as the FMI 2.0 description
(:func:`fmus.model_description.plant_variables`, structured names ``tau_m[1]``…, allowed by the
structured naming convention of section 2.4.7.5.1), typed ``Float64`` and ``Int32`` (2.4.7.4),
plus the independent variable ``time`` that FMI 3.0 requires (2.4.7.4). Value references are
unique across types in FMI 3.0: the Float64 blocks keep the FMI 2.0 numbers and ``time``,
``substeps``, ``fault_status`` follow (:data:`fmus.fmi3_source.VR3_OFFSETS`). The model structure
(2.4.8) lists outputs and initial unknowns by value reference.
"""

from __future__ import annotations

import re
from dataclasses import replace
from xml.sax.saxutils import quoteattr

from fmus.fmi3_source import VR3_OFFSETS
from fmus.model_description import (
    DIRECT_FEEDTHROUGH,
    UNITS,
    Variable,
    fmu_document,
    plant_variables,
    unit_definitions,
)

_TYPES3 = {"Real": "Float64", "Integer": "Int32"}


def independent_time(reference: int) -> str:
    """The independent variable ``time`` that every FMI 3.0 model description declares (2.4.7.4).

    Parameters
    ----------
    reference : int
        Its value reference.

    Returns
    -------
    str
        The indented ``<Float64>`` element.
    """
    return (
        f'    <Float64 name="time" valueReference="{reference}" causality="independent"\n'
        '      variability="continuous" unit="s" description="simulation time"/>'
    )


def plant_variables3(n: int, *, elastic: bool, fault_injection: bool = False) -> list[Variable]:
    """The FMI 3.0 plant variables: the FMI 2.0 ones with FMI 3.0 value references.

    Parameters
    ----------
    n : int
        Number of axes.
    elastic : bool
        Add the motor-side outputs ``theta``, ``thetad``, ``thetadd``.
    fault_injection : bool
        Add the test parameters ``fault_time``, ``nan_time``, ``fault_status``.

    Returns
    -------
    list of Variable
        As :func:`fmus.model_description.plant_variables`, the Integer parameters moved after
        the Float64 ones (:data:`fmus.fmi3_source.VR3_OFFSETS`).
    """
    q0_block = 8 if elastic else 5
    first_extra = (q0_block + 1) * n
    variables = []
    for v in plant_variables(n, elastic=elastic, fault_injection=fault_injection):
        if v.kind == "Integer":
            v = replace(v, value_reference=first_extra + VR3_OFFSETS[v.name])
        variables.append(v)
    return variables


def as_arrays(variables: list[Variable], n: int) -> tuple[list[Variable], set[str]]:
    """Merge each block ``x[1]`` … ``x[n]`` into one array variable ``x`` (FMI 3.0, 2.4.7.4).

    The array takes the first element's value reference, the elements' start values joined and
    the description without its axis; other variables are kept as they are.

    Parameters
    ----------
    variables : list of Variable
        Scalar variables, from :func:`plant_variables3`.
    n : int
        Number of axes, the length of a block.

    Returns
    -------
    variables : list of Variable
        The variables, each block merged into one.
    arrays : set of str
        Names of the array variables.
    """
    grouped: dict[str, list[Variable]] = {}
    for v in variables:
        grouped.setdefault(v.name.split("[")[0] if "[" in v.name else v.name, []).append(v)
    merged, arrays = [], set()
    for name, members in grouped.items():
        if len(members) != n or "[" not in members[0].name:
            merged.extend(members)
            continue
        starts = [m.start for m in members]
        first = members[0]
        merged.append(
            replace(
                first,
                name=name,
                start=None if None in starts else " ".join(starts),
                description=re.sub(r", axis 1\b", "", first.description),
            )
        )
        arrays.add(name)
    return merged, arrays


def _variable_xml(v: Variable, substeps: int, dimension: int | None = None) -> str:
    attributes = {
        "input": 'variability="continuous"',
        "output": 'variability="continuous" initial="calculated"',
        "parameter": 'variability="fixed" initial="exact"',
    }[v.causality]
    start = str(substeps) if v.start == "{substeps}" else v.start
    typed = f' unit="{v.unit}"' if v.unit else ""
    typed += f' start="{start}"' if start is not None else ""
    description = v.description.replace("fmi2DoStep", "fmi3DoStep")
    head = (
        f"    <{_TYPES3[v.kind]} name={quoteattr(v.name)} valueReference="
        f'"{v.value_reference}" causality="{v.causality}" {attributes}{typed} '
        f"description={quoteattr(description)}"
    )
    if dimension is None:
        return head + "/>"
    return f'{head}><Dimension start="{dimension}"/></{_TYPES3[v.kind]}>'


def _structure(variables: list[Variable]) -> str:
    inputs = " ".join(str(v.value_reference) for v in variables if v.causality == "input")
    outputs = [v for v in variables if v.causality == "output"]
    lines = []
    for v in outputs:
        feedthrough = v.name.split("[")[0] in DIRECT_FEEDTHROUGH
        lines.append(
            f'    <Output valueReference="{v.value_reference}" '
            f'dependencies="{inputs if feedthrough else ""}"/>'
        )
    lines += [f'    <InitialUnknown valueReference="{v.value_reference}"/>' for v in outputs]
    return "\n".join(lines)


def model_description3_xml(
    *,
    model_identifier: str,
    description: str,
    guid: str,
    n: int,
    elastic: bool,
    substeps: int,
    step_size: float,
    fault_injection: bool = False,
    array_variables: bool = False,
) -> str:
    """The FMI 3.0 model description of a plant FMU, as text (co-simulation only).

    Parameters
    ----------
    model_identifier : str
        Model name and name of the shared library.
    description : str
        The model's description.
    guid : str
        The FMU's instantiation token.
    n : int
        Number of axes.
    elastic : bool
        Elastic-joint plant (with ``theta`` outputs).
    substeps : int
        Start value of the ``substeps`` parameter.
    step_size : float
        Step of the default experiment (s).
    fault_injection : bool
        Declare the fault-injection parameters.
    array_variables : bool
        Declare each block as one array variable of dimension n (:func:`as_arrays`).

    Returns
    -------
    str
        ``modelDescription.xml``.
    """
    variables = plant_variables3(n, elastic=elastic, fault_injection=fault_injection)
    arrays: set[str] = set()
    if array_variables:
        variables, arrays = as_arrays(variables, n)
    time_reference = (9 if elastic else 6) * n + VR3_OFFSETS["time"]
    units = unit_definitions(tuple(UNITS))
    body = "\n".join(_variable_xml(v, substeps, n if v.name in arrays else None) for v in variables)
    return fmu_document(
        fmi_version="3.0",
        identifier=model_identifier,
        guid=guid,
        description=description,
        fmu_state=True,
        units=units,
        experiment=f'startTime="0" stopTime="10" stepSize="{step_size!r}"',
        variables=independent_time(time_reference) + "\n" + body,
        structure=_structure(variables),
    )
