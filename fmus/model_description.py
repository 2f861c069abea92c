"""``modelDescription.xml`` of the plant FMU (FMI 2.0 standard, chapter 2.2).

Variables use the structured naming convention (section 2.2.9), 1-based: inputs ``tau_m[j]``,
``tau_ext[j]``; outputs ``q[j]``, ``qd[j]``, ``qdd[j]`` and, for elastic plants, ``theta[j]``,
``thetad[j]``, ``thetadd[j]``; parameters ``q0[j]`` and the Integer ``substeps``. Real value
references are blocks of n in the order of :data:`REAL_BLOCKS`, as the C wrapper expects.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal
from xml.sax.saxutils import quoteattr

Causality = Literal["input", "output", "parameter"]

UNITS = {
    "rad": 'rad="1"',
    "rad/s": 'rad="1" s="-1"',
    "rad/s2": 'rad="1" s="-2"',
    "N.m": 'kg="1" m="2" s="-2"',
    "s": 's="1"',
}

REAL_BLOCKS = (
    ("tau_m", "input", "N.m", "motor torque after the reduction, axis {j}"),
    ("tau_ext", "input", "N.m", "external (collision) joint torque, axis {j}"),
    ("q", "output", "rad", "joint position, axis {j}"),
    ("qd", "output", "rad/s", "joint velocity, axis {j}"),
    ("qdd", "output", "rad/s2", "joint acceleration, axis {j}"),
    ("theta", "output", "rad", "motor position after the reduction, axis {j}"),
    ("thetad", "output", "rad/s", "motor velocity after the reduction, axis {j}"),
    ("thetadd", "output", "rad/s2", "motor acceleration after the reduction, axis {j}"),
)
ELASTIC_ONLY = ("theta", "thetad", "thetadd")
DIRECT_FEEDTHROUGH = ("qdd", "thetadd")


def fmu_document(
    *,
    fmi_version: str,
    identifier: str,
    guid: str,
    description: str,
    fmu_state: bool,
    units: str,
    experiment: str,
    variables: str,
    structure: str,
) -> str:
    """A co-simulation model description (FMI 2.0, section 2.2; FMI 3.0, section 2.4), as text.

    The document every FMU of the project writes around its variables: the root element with
    the structured naming convention, the co-simulation capabilities (no directional
    derivatives, no Event Mode, no intermediate update), the units, the default experiment,
    the variables and the model structure.

    Parameters
    ----------
    fmi_version : {"2.0", "3.0"}
        FMI version (FMI 3.0: ``guid`` is the instantiation token).
    identifier : str
        Model name and model identifier (the library's name).
    guid : str
        The GUID or instantiation token.
    description : str
        The model's description.
    fmu_state : bool
        Whether the FMU can get, set and serialize its state.
    units : str
        The ``<Unit>`` elements (:func:`unit_definitions`).
    experiment : str
        The attributes of ``<DefaultExperiment>``.
    variables : str
        The variable elements, indented.
    structure : str
        The elements of ``<ModelStructure>``, indented.

    Returns
    -------
    str
        ``modelDescription.xml``.
    """
    state = "true" if fmu_state else "false"
    if fmi_version == "2.0":
        head = f"""<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{guid}"
  description={quoteattr(description)} generationTool="impact-workbench"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="{state}" canSerializeFMUstate="{state}"
    providesDirectionalDerivative="false"/>"""
    else:
        head = "\n".join([
            f'<fmiModelDescription fmiVersion="3.0" modelName="{identifier}" '
            f'instantiationToken="{guid}"',
            f'  description={quoteattr(description)} generationTool="impact-workbench"',
            '  variableNamingConvention="structured">',
            f'  <CoSimulation modelIdentifier="{identifier}" '
            'canHandleVariableCommunicationStepSize="true"',
            f'    canGetAndSetFMUState="{state}" canSerializeFMUState="{state}" '
            'providesDirectionalDerivatives="false"',
            '    providesAdjointDerivatives="false" hasEventMode="false"',
            '    canReturnEarlyAfterIntermediateUpdate="false" '
            'providesIntermediateUpdate="false"/>',
        ])  # fmt: skip
    return f"""<?xml version="1.0" encoding="UTF-8"?>
{head}
  <UnitDefinitions>
{units}
  </UnitDefinitions>
  <DefaultExperiment {experiment}/>
  <ModelVariables>
{variables}
  </ModelVariables>
  <ModelStructure>
{structure}
  </ModelStructure>
</fmiModelDescription>
"""


def unit_definitions(names: tuple[str, ...]) -> str:
    """The ``<Unit>`` elements of ``<UnitDefinitions>`` (FMI 2.0, 2.2.2; FMI 3.0, 2.4.3).

    Parameters
    ----------
    names : tuple of str
        Unit names of :data:`UNITS`.

    Returns
    -------
    str
        One indented ``<Unit>`` element a line, with its SI base-unit exponents.
    """
    return "\n".join(f'    <Unit name="{name}"><BaseUnit {UNITS[name]}/></Unit>' for name in names)


@dataclass(frozen=True)
class Variable:
    """One scalar variable of the model description.

    Parameters
    ----------
    name : str
        Its name, ``"tau_m[1]"``.
    value_reference : int
        Its value reference.
    causality : {"input", "output", "parameter"}
        Its causality.
    kind : {"Real", "Integer"}
        Its FMI 2.0 type.
    description : str
        Its description.
    unit : str, optional
        Its unit (a name of :data:`UNITS`).
    start : str, optional
        Its start value as written in the XML (``"{substeps}"`` is filled in later).
    """

    name: str
    value_reference: int
    causality: Causality
    kind: Literal["Real", "Integer"]
    description: str
    unit: str | None = None
    start: str | None = None

    def xml(self) -> str:
        """The ``<ScalarVariable>`` element.

        Returns
        -------
        str
            The element's XML text, indented for ``<ModelVariables>``.
        """
        attributes = {
            "input": 'variability="continuous"',
            "output": 'variability="continuous" initial="calculated"',
            "parameter": 'variability="fixed" initial="exact"',
        }[self.causality]
        typed = f' unit="{self.unit}"' if self.unit else ""
        typed += f' start="{self.start}"' if self.start is not None else ""
        return (
            f"    <ScalarVariable name={quoteattr(self.name)} valueReference="
            f'"{self.value_reference}" causality="{self.causality}" {attributes} '
            f"description={quoteattr(self.description)}>\n"
            f"      <{self.kind}{typed}/>\n    </ScalarVariable>"
        )


def plant_variables(n: int, *, elastic: bool, fault_injection: bool = False) -> list[Variable]:
    """The plant's variables in the order of the model description (index = position + 1).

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
        The Real blocks, ``q0``, ``substeps`` and the fault-injection parameters.
    """
    variables = []
    blocks = [b for b in REAL_BLOCKS if elastic or b[0] not in ELASTIC_ONLY]
    layout = [(block, index) for index, block in enumerate(REAL_BLOCKS) if block in blocks]
    q0_block = len(REAL_BLOCKS) if elastic else 5
    for (name, causality, unit, text), block_index in layout:
        for j in range(n):
            start = "0" if causality == "input" else None
            variables.append(
                Variable(
                    f"{name}[{j + 1}]",
                    block_index * n + j,
                    causality,
                    "Real",
                    text.format(j=j + 1),
                    unit,
                    start,
                )
            )
    for j in range(n):
        text = f"initial joint position, axis {j + 1} (the plant starts at rest)"
        variables.append(
            Variable(f"q0[{j + 1}]", q0_block * n + j, "parameter", "Real", text, "rad", "0")
        )
    return variables + _integer_and_fault_variables(n, q0_block, fault_injection)


def _integer_and_fault_variables(n: int, q0_block: int, fault_injection: bool) -> list[Variable]:
    variables = [
        Variable(
            "substeps",
            0,
            "parameter",
            "Integer",
            "RK4 steps per communication step",
            None,
            "{substeps}",
        )
    ]
    if fault_injection:
        first = (q0_block + 1) * n
        variables += [
            Variable(
                "fault_time",
                first,
                "parameter",
                "Real",
                "test aid: fmi2DoStep returns fault_status from this time on",
                "s",
                "1e300",
            ),
            Variable(
                "nan_time",
                first + 1,
                "parameter",
                "Real",
                "test aid: q[1] reads NaN from this time on",
                "s",
                "1e300",
            ),
            Variable(
                "fault_status",
                1,
                "parameter",
                "Integer",
                "test aid: status returned by fmi2DoStep (2 Discard, 3 Error, 4 Fatal)",
                None,
                "0",
            ),
        ]
    return variables


def _structure(variables: list[Variable]) -> str:
    index = {v.name: position + 1 for position, v in enumerate(variables)}
    inputs = " ".join(str(index[v.name]) for v in variables if v.causality == "input")
    outputs = [v for v in variables if v.causality == "output"]
    lines = ["    <Outputs>"]
    for v in outputs:
        feedthrough = v.name.split("[")[0] in DIRECT_FEEDTHROUGH
        lines.append(
            f'      <Unknown index="{index[v.name]}" dependencies='
            f'"{inputs if feedthrough else ""}"/>'
        )
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{index[v.name]}"/>' for v in outputs]
    lines.append("    </InitialUnknowns>")
    return "\n".join(lines)


def model_description_xml(
    *,
    model_identifier: str,
    description: str,
    guid: str,
    n: int,
    elastic: bool,
    substeps: int,
    step_size: float,
    fault_injection: bool = False,
) -> str:
    """The model description of a plant FMU, as text (FMI 2.0, co-simulation only).

    Parameters
    ----------
    model_identifier : str
        Model name and name of the shared library.
    description : str
        The model's description.
    guid : str
        The FMU's GUID.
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

    Returns
    -------
    str
        ``modelDescription.xml``.
    """
    variables = plant_variables(n, elastic=elastic, fault_injection=fault_injection)
    units = unit_definitions(tuple(UNITS))
    body = "\n".join(v.xml() for v in variables).replace("{substeps}", str(substeps))
    return fmu_document(
        fmi_version="2.0",
        identifier=model_identifier,
        guid=guid,
        description=description,
        fmu_state=True,
        units=units,
        experiment=f'startTime="0" stopTime="10" stepSize="{step_size!r}"',
        variables=body,
        structure=_structure(variables),
    )
