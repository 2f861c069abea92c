"""Which FMU variable plays which role of the plant: our names, theirs, and the mapping file.

Our names (1-based, structured naming of FMI 2.0 section 2.2.9): inputs ``tau_m[j]``,
``tau_ext[j]``; outputs ``q[j]``, ``qd[j]``, ``qdd[j]``, ``theta[j]``, ``thetad[j]``,
``thetadd[j]``; parameters ``q0[j]``. An FMU with other names is used through a mapping file, a
TOML table ``[variables]`` from our names to theirs; a whole block may be mapped at once with a
``{j}`` template::

    [variables]
    tau_m = "drive.torque[{j}]"    # tau_m[1] -> drive.torque[1], …
    "q[1]" = "joint1.angle"        # one variable

FMI 3.0 array variables are matched too: ``tau_m`` of dimension n provides ``tau_m[1]``…
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from filters.errors import ConfigError
from fmus.errors import FMUFileError

Role = Literal["input", "output", "parameter"]

BLOCKS: dict[str, tuple[Role, str]] = {
    "tau_m": ("input", "N.m"),
    "tau_ext": ("input", "N.m"),
    "q": ("output", "rad"),
    "qd": ("output", "rad/s"),
    "qdd": ("output", "rad/s2"),
    "theta": ("output", "rad"),
    "thetad": ("output", "rad/s"),
    "thetadd": ("output", "rad/s2"),
    "q0": ("parameter", "rad"),
}
REQUIRED = ("tau_m", "q", "qd")
"""Blocks every plant must provide; ``tau_ext`` is optional (the external torque is then added
to the motor torque), ``qdd`` optional (recorded as NaN), ``theta…`` needed by elastic plants."""
ELASTIC_BLOCKS = ("theta", "thetad")


@dataclass(frozen=True)
class VariableMap:
    """Our variable names → the FMU's names.

    Parameters
    ----------
    names : mapping of str to str
        Explicit entries, ``"q[1]" -> "joint1.angle"``.
    templates : mapping of str to str
        Block templates, ``"tau_m" -> "drive.torque[{j}]"``.
    source : pathlib.Path or None
        The mapping file, for messages.
    """

    names: Mapping[str, str] = field(default_factory=dict)
    templates: Mapping[str, str] = field(default_factory=dict)
    source: Path | None = None

    def their_name(self, ours: str) -> str:
        """The FMU name of our variable ``ours`` (itself when not mapped).

        Parameters
        ----------
        ours : str
            Our indexed name, ``"q[1]"``.

        Returns
        -------
        str
            Its explicit entry, else its block's template filled in, else ``ours``.
        """
        if ours in self.names:
            return self.names[ours]
        block, j = split_name(ours)
        if block in self.templates:
            return self.templates[block].replace("{j}", str(j))
        return ours


def split_name(name: str) -> tuple[str, int]:
    """``"tau_m[3]"`` → ``("tau_m", 3)``.

    Parameters
    ----------
    name : str
        An indexed name.

    Returns
    -------
    block : str
        The name before the brackets.
    index : int
        The index in the brackets.

    Raises
    ------
    ConfigError
        When ``name`` is not an identifier followed by ``[digits]``.
    """
    match = re.fullmatch(r"([A-Za-z_]\w*)\[(\d+)\]", name)
    if match is None:
        raise ConfigError(f"not an indexed variable name: {name!r} (expected like 'tau_m[3]')")
    return match.group(1), int(match.group(2))


def read_variable_map(path: str | Path) -> VariableMap:
    """Read a mapping file (module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML mapping file.

    Returns
    -------
    VariableMap
        Its explicit entries and block templates.

    Raises
    ------
    FMUFileError
        When the file is not TOML, has no ``[variables]`` table, or names an unknown variable.
    """
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise FMUFileError(f"mapping file {path}: {error}") from error
    variables = table.get("variables")
    if not isinstance(variables, dict):
        raise FMUFileError(f"mapping file {path}: needs a [variables] table (our name = theirs)")
    names, templates = {}, {}
    for ours, theirs in variables.items():
        if not isinstance(theirs, str):
            raise FMUFileError(f"mapping file {path}: {ours} must map to a string")
        block = ours.split("[")[0]
        if block not in BLOCKS:
            raise FMUFileError(
                f"mapping file {path}: unknown variable {ours!r}; ours are "
                f"{', '.join(BLOCKS)} (as a block with a {{j}} template, or indexed, e.g. q[1])"
            )
        (names if "[" in ours else templates)[ours] = theirs
    return VariableMap(names=names, templates=templates, source=path)


@dataclass(frozen=True)
class ResolvedVariable:
    """One of our variables found in the FMU.

    Parameters
    ----------
    ours : str
        Our name, ``"q[1]"``.
    theirs : str
        The FMU's name for it.
    value_reference : int
        The value reference of its variable (of the whole array for an array element).
    causality : str
        The causality declared by the FMU.
    unit : str or None
        The unit declared by the FMU.
    element : int, optional
        0-based index into an FMI 3.0 array variable (None for a scalar).
    array_size : int, optional
        Number of elements of that array variable (None for a scalar).
    """

    ours: str
    theirs: str
    value_reference: int
    causality: str
    unit: str | None
    element: int | None = None
    array_size: int | None = None


def variable_lookup(model_description) -> dict[str, tuple[int | None, object]]:
    """Name → (array element or None, variable), with FMI 3.0 arrays expanded to ``name[j]``.

    The element names are 1-based; the element indices they map to are 0-based.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription
        The FMU's model description.

    Returns
    -------
    dict
        Every variable under its name, and each element of a one-dimensional array under
        ``name[j]`` with its 0-based element index.
    """
    found = {}
    for variable in model_description.modelVariables:
        found[variable.name] = (None, variable)
        shape = getattr(variable, "shape", None) or ()
        if len(shape) == 1:
            for j in range(shape[0]):
                found[f"{variable.name}[{j + 1}]"] = (j, variable)
    return found


def count_axes(model_description, mapping: VariableMap) -> int:
    """Number of axes: how many of ``q[1]``, ``q[2]``, … the FMU provides.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription
        The FMU's model description.
    mapping : VariableMap
        Our names → the FMU's names.

    Returns
    -------
    int
        The largest n such that ``q[1]`` … ``q[n]`` are all found (0 when ``q[1]`` is not).
    """
    lookup = variable_lookup(model_description)
    n = 0
    while mapping.their_name(f"q[{n + 1}]") in lookup:
        n += 1
    return n


def resolve_variables(
    model_description, mapping: VariableMap, n: int
) -> tuple[dict[str, list[ResolvedVariable]], list[str], list[str]]:
    """Find each of our blocks in the FMU.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription
        The FMU's model description.
    mapping : VariableMap
        Our names → the FMU's names.
    n : int
        Number of axes (:func:`count_axes`).

    Returns
    -------
    found : dict
        Block name → its n resolved variables (only complete blocks).
    missing : list of str
        Our names not provided (every one of them, e.g. ``"tau_ext[1]"``).
    problems : list of str
        Wrong causality, type or unit: what is provided but unusable.
    """
    lookup = variable_lookup(model_description)
    found, missing, problems = {}, [], []
    for block, (role, unit) in BLOCKS.items():
        resolved = []
        for j in range(1, n + 1):
            ours = f"{block}[{j}]"
            theirs = mapping.their_name(ours)
            if theirs not in lookup:
                missing.append(ours)
                continue
            element, variable = lookup[theirs]
            problem = _check_variable(ours, theirs, variable, role, unit)
            if problem:
                problems.append(problem)
                continue
            resolved.append(
                ResolvedVariable(
                    ours,
                    theirs,
                    variable.valueReference,
                    variable.causality,
                    variable.unit,
                    element,
                    None if element is None else int(variable.shape[0]),
                )
            )
        if len(resolved) == n:
            found[block] = resolved
    return found, missing, problems


def block_references(variables: list[ResolvedVariable]) -> list[int]:
    """The value references that carry one of our blocks, in the order of its n values.

    One per scalar, or the one array variable that holds the whole block (see
    :func:`array_problem`).

    Parameters
    ----------
    variables : list of ResolvedVariable
        The block's n resolved variables.

    Returns
    -------
    list of int
        Their value references.
    """
    if variables[0].element is None:
        return [v.value_reference for v in variables]
    return [variables[0].value_reference]


def array_problem(found: dict[str, list[ResolvedVariable]]) -> str | None:
    """Why our blocks cannot be driven as FMI 3.0 array variables, or None.

    A block is driven from an array when our ``x[1]`` … ``x[n]`` are the elements 1 … n of one
    array variable of n elements, in order: then one value reference carries the block's n
    values. Scalar variables are always driven.

    Parameters
    ----------
    found : dict
        Block name → its resolved variables (:func:`resolve_variables`).

    Returns
    -------
    str or None
        The first block that cannot be driven, explained; None when all can.
    """
    for block, variables in found.items():
        elements = [v.element for v in variables]
        if all(e is None for e in elements):
            continue
        n = len(variables)
        whole = (
            elements == list(range(n))
            and len({v.value_reference for v in variables}) == 1
            and variables[0].array_size == n
        )
        if not whole:
            theirs = ", ".join(v.theirs for v in variables)
            return (
                f"our {block}[1..{n}] map to {theirs}: a block is driven from an FMI 3.0 array "
                f"only when it is the whole array, of {n} elements, in order"
            )
    return None


def _check_variable(ours: str, theirs: str, variable, role: Role, unit: str) -> str | None:
    kind = variable.type
    if kind not in ("Real", "Float64"):
        return f"{ours} -> {theirs}: type {kind}, expected Real (Float64)"
    allowed = {"input": ("input",), "output": ("output",), "parameter": ("parameter",)}[role]
    if variable.causality not in allowed:
        return f"{ours} -> {theirs}: causality {variable.causality!r}, expected {role!r}"
    if variable.unit and variable.unit not in (unit, unit.replace(".", "*")):
        return f"{ours} -> {theirs}: unit {variable.unit!r}, expected {unit!r}"
    return None
