"""``modelDescription.xml`` of the detector FMU, FMI 2.0 (section 2.2) or FMI 3.0 (section 2.4).

Both are written from one list of variables (:func:`detector_variables`): per axis j = 1…n the
inputs ``q_meas[j]``, ``tau_m[j]`` (and ``theta_meas[j]`` when elastic), the outputs ``r[j]``,
``threshold[j]``, the parameters ``k`` and ``persistence``, the Boolean outputs ``alarm[j]`` and
``alarm``. FMI 2.0 numbers each type on its own (Real, Integer, Boolean from 0); FMI 3.0 numbers
them all in one sequence and adds the independent ``time`` (2.4.7); the C layers
(:mod:`fmus.detector_fmi2`, :mod:`fmus.detector_fmi3`) read the same numbers. With FMI 3.0 array
variables (2.4.7.4) each per-axis Float64 block is one variable of dimension n (the Boolean
alarms stay scalars: an array ``alarm`` would take the name of the any-axis ``alarm``).
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from fmus.detector_source import DetectorSpec
from fmus.model_description import fmu_document, unit_definitions
from fmus.model_description3 import independent_time

_FMI2_TYPE = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
_UNIT_NAMES = ("rad", "N.m", "s")
_ATTRIBUTES = {
    "input": 'causality="input" variability="continuous"',
    "output": 'causality="output" variability="discrete" initial="calculated"',
    "parameter": 'causality="parameter" variability="fixed" initial="exact"',
}


@dataclass(frozen=True)
class DetectorVariable:
    """One per-axis block or one scalar of the detector FMU.

    Parameters
    ----------
    name : str
        The block's name (``q_meas``) or the scalar's (``k``).
    kind : {"Float64", "Int32", "Boolean"}
        FMI 3.0 type (FMI 2.0: Real, Integer, Boolean).
    causality : {"input", "output", "parameter"}
        Its causality.
    description : str
        What it is (per axis: ", axis j" is added).
    per_axis : bool
        A block of n elements ``name[j]`` rather than one scalar.
    unit : str
        A unit of :data:`fmus.model_description.UNITS`, or "".
    start : str, optional
        Start value (of each element).
    extra : str
        More attributes (``min``).
    """

    name: str
    kind: str
    causality: str
    description: str
    per_axis: bool
    unit: str = ""
    start: str | None = None
    extra: str = ""


def detector_variables(spec: DetectorSpec) -> list[DetectorVariable]:
    """The detector FMU's variables, in the order of their value references.

    Parameters
    ----------
    spec : DetectorSpec
        The detector.

    Returns
    -------
    list of DetectorVariable
    """
    inputs = [("q_meas", "joint encoder", "rad"), ("tau_m", "motor torque", "N.m")]
    if spec.elastic:
        inputs.append(("theta_meas", "motor encoder", "rad"))
    variables = [DetectorVariable(name, "Float64", "input", text, True, unit, "0")
                 for name, text, unit in inputs]  # fmt: skip
    variables += [
        DetectorVariable("r", "Float64", "output", "residual", True, "N.m"),
        DetectorVariable("threshold", "Float64", "output", "adaptive threshold", True, "N.m"),
        DetectorVariable(
            "k",
            "Float64",
            "parameter",
            "coverage factor of the envelopes",
            False,
            start=repr(spec.k),
            extra=' min="0"',
        ),
        DetectorVariable(
            "persistence",
            "Int32",
            "parameter",
            "samples beyond the threshold for an alarm",
            False,
            start=str(spec.persistence),
            extra=' min="1"',
        ),
        DetectorVariable("alarm", "Boolean", "output", "alarm", True),
        DetectorVariable("alarm", "Boolean", "output", "alarm of any axis", False),
    ]
    return variables


def _elements(variable: DetectorVariable, n: int):
    if not variable.per_axis:
        yield variable.name, variable.description
        return
    for j in range(1, n + 1):
        yield f"{variable.name}[{j}]", f"{variable.description}, axis {j}"


def _fmi2_rows(spec: DetectorSpec) -> list[tuple[str, str]]:
    rows, counters = [], dict.fromkeys(_FMI2_TYPE.values(), 0)
    for v in detector_variables(spec):
        kind = _FMI2_TYPE[v.kind]
        unit = f' unit="{v.unit}"' if v.unit else ""
        start = f' start="{v.start}"' if v.start is not None else ""
        for name, text in _elements(v, spec.n):
            rows.append((v.causality, (
                f"    <ScalarVariable name={quoteattr(name)} valueReference="
                f'"{counters[kind]}" {_ATTRIBUTES[v.causality]} description={quoteattr(text)}>'
                f"\n      <{kind}{unit}{start}{v.extra}/>\n    </ScalarVariable>")))  # fmt: skip
            counters[kind] += 1
    return rows


def _variables2(spec: DetectorSpec) -> tuple[str, str]:
    rows = _fmi2_rows(spec)
    outputs = [i + 1 for i, (causality, _) in enumerate(rows) if causality == "output"]
    inputs = " ".join(str(i + 1) for i, (causality, _) in enumerate(rows) if causality == "input")
    structure = "\n".join(f'      <Unknown index="{i}" dependencies="{inputs}"/>' for i in outputs)
    initial = "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
    body = "\n".join(row for _, row in rows)
    structure = (
        f"    <Outputs>\n{structure}\n    </Outputs>\n    <InitialUnknowns>\n"
        f"{initial}\n    </InitialUnknowns>"
    )
    return body, structure


def _fmi3_rows(spec: DetectorSpec, arrays: bool) -> tuple[list[tuple[str, int, str]], int]:
    rows, reference = [], 0
    for v in detector_variables(spec):
        unit = f' unit="{v.unit}"' if v.unit else ""
        as_array = arrays and v.per_axis and v.kind == "Float64"
        elements = [(v.name, v.description)] if as_array else list(_elements(v, spec.n))
        for name, text in elements:
            start = "" if v.start is None else " ".join([v.start] * (spec.n if as_array else 1))
            head = (
                f'    <{v.kind} name={quoteattr(name)} valueReference="{reference}" '
                f"{_ATTRIBUTES[v.causality]}{unit}{f' start={quoteattr(start)}' if start else ''}"
                f"{v.extra} description={quoteattr(text)}"
            )
            tail = f'><Dimension start="{spec.n}"/></{v.kind}>' if as_array else "/>"
            rows.append((v.causality, reference, head + tail))
            reference += spec.n if as_array else 1
    return rows, reference


def _variables3(spec: DetectorSpec, arrays: bool) -> tuple[str, str]:
    rows, time_reference = _fmi3_rows(spec, arrays)
    inputs = " ".join(str(r) for causality, r, _ in rows if causality == "input")
    outputs = [r for causality, r, _ in rows if causality == "output"]
    structure = [f'    <Output valueReference="{r}" dependencies="{inputs}"/>' for r in outputs]
    structure += [f'    <InitialUnknown valueReference="{r}"/>' for r in outputs]
    body = "\n".join(row for *_, row in rows)
    return independent_time(time_reference) + "\n" + body, "\n".join(structure)


def detector_description(
    spec: DetectorSpec,
    identifier: str,
    guid: str,
    *,
    fmi_version: str = "2.0",
    array_variables: bool = False,
) -> str:
    """``modelDescription.xml`` of the detector FMU (co-simulation only).

    Parameters
    ----------
    spec : DetectorSpec
        The detector.
    identifier : str
        Model identifier (the library's name).
    guid : str
        The GUID (FMI 3.0: the instantiation token).
    fmi_version : {"2.0", "3.0"}
        FMI version of the description.
    array_variables : bool
        FMI 3.0 only: declare each per-axis Float64 block as one array variable of dimension n.

    Returns
    -------
    str
        The XML text.
    """
    if fmi_version == "2.0":
        variables, structure = _variables2(spec)
    else:
        variables, structure = _variables3(spec, array_variables)
    return fmu_document(
        fmi_version=fmi_version,
        identifier=identifier,
        guid=guid,
        description=f"online collision detector {spec.label}: residual, adaptive threshold, alarms",
        fmu_state=False,
        units=unit_definitions(_UNIT_NAMES),
        experiment=f'startTime="0" stepSize="{spec.ts!r}"',
        variables=variables,
        structure=structure,
    )
