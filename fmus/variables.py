"""Which FMU variable plays which role of the plant: our names, theirs, and the mapping file.

Our names (1-based, structured naming of FMI 2.0 section 2.2.9): inputs ``tau_m[j]``,
``tau_ext[j]``; outputs ``q[j]``, ``qd[j]``, ``qdd[j]``, ``theta[j]``, ``thetad[j]``,
``thetadd[j]``; parameters ``q0[j]``. An FMU with other names is used through a mapping file
(:mod:`fmus.variable_map`), a TOML table ``[variables]`` from our names to theirs.

FMI 3.0 array variables are matched too: ``tau_m`` of dimension n provides ``tau_m[1]``…

Refused, naming the variables: a map entry whose FMU variable does not exist, two of our
variables carried by one of theirs (a map that sends two of ours to one name, or a model
description that gives two variables one value reference), and the usual wrong causality, type
or unit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from fmus.variable_map import BLOCK_NAMES, VariableMap, read_variable_map, split_name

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
        Wrong causality, type or unit, and map entries naming variables the FMU lacks:
        what is asked for but unusable.
    """
    lookup = variable_lookup(model_description)
    found, missing, problems = {}, [], []
    for block, (role, unit) in BLOCKS.items():
        resolved, absent = [], []
        for j in range(1, n + 1):
            ours = f"{block}[{j}]"
            theirs = mapping.their_name(ours)
            if theirs not in lookup:
                missing.append(ours)
                absent.append(ours)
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
        problems += _absent_problems(mapping, absent)
        if len(resolved) == n:
            found[block] = resolved
    return found, missing, problems


def _absent_problems(mapping: VariableMap, absent: list[str]) -> list[str]:
    """The map's entries among our names ``absent`` from the FMU: each explicit one, and the
    first of those its block's template gives."""
    named = [ours for ours in absent if ours in mapping.names]
    templated = [ours for ours in absent if mapping.maps(ours) and ours not in mapping.names]
    return [
        f"{mapping.entry(ours)}: the FMU has no variable {mapping.their_name(ours)!r}"
        for ours in named + templated[:1]
    ]


def interface_problems(
    model_description, mapping: VariableMap
) -> tuple[int, dict[str, list[ResolvedVariable]], list[str], list[str]]:
    """Axes, our blocks found, our names missing, and why the FMU cannot be the plant.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription
        The FMU's model description.
    mapping : VariableMap
        Our names → the FMU's names.

    Returns
    -------
    n : int
        Number of axes (:func:`count_axes`).
    found : dict
        Block name → its n resolved variables (:func:`resolve_variables`).
    missing : list of str
        Our names not provided.
    problems : list of str
        Everything that prevents its use, each naming our variable and its own: no ``q[1]``,
        a required block incomplete, wrong causality, type or unit, map entries naming
        variables it lacks, shared value references, partial arrays, only one of ``theta``
        and ``thetad``. Empty when it can be the plant.
    """
    n = count_axes(model_description, mapping)
    if n == 0:
        if mapping.maps("q[1]"):
            theirs = mapping.their_name("q[1]")
            return 0, {}, [], [f"{mapping.entry('q[1]')}: the FMU has no variable {theirs!r}"]
        hint = (
            "no output 'q[1]' (our position of axis 1): map our names to its names with a map "
            "file (fmu check --map, or map in the study)"
        )
        return 0, {}, [], [hint]
    found, missing, problems = resolve_variables(model_description, mapping, n)
    problems += mapping_problems(mapping, n)
    for block in REQUIRED:
        absent = [name for name in missing if name.split("[")[0] == block]
        if block not in found and absent:
            which = f"{block}[1..{n}]" if len(absent) == n else f"{', '.join(absent)} of {n} axes"
            problems.append(f"missing {which} (required)")
    problems += aliasing_problems(found, mapping)
    problems += [problem for problem in (array_problem(found),) if problem]
    if sum(block in found for block in ELASTIC_BLOCKS) == 1:
        problems.append("provides only one of theta, thetad (an elastic plant needs both)")
    return n, found, missing, problems


def mapping_problems(mapping: VariableMap, n: int) -> list[str]:
    """Entries of the map for axes the FMU does not have.

    Parameters
    ----------
    mapping : VariableMap
        Our names → the FMU's names.
    n : int
        Number of axes of the FMU (:func:`count_axes`).

    Returns
    -------
    list of str
        One message per explicit entry ``x[j]`` with j > n.
    """
    return [
        f"{mapping.entry(ours)}: the FMU has {n} axes (q[1..{n}])"
        for ours in mapping.names
        if split_name(ours)[1] > n
    ]


def aliasing_problems(
    found: dict[str, list[ResolvedVariable]], mapping: VariableMap | None = None
) -> list[str]:
    """Pairs of our variables carried by one variable of the FMU.

    Each of our variables needs its own value (and element): two inputs on one value reference
    overwrite each other, two outputs read the same value. It happens when a map sends two of
    our names to one of theirs, or when the model description gives two variables one value
    reference (legal aliases in FMI 2.0, wrong for a plant).

    Parameters
    ----------
    found : dict
        Block name → its resolved variables (:func:`resolve_variables`).
    mapping : VariableMap, optional
        The map that named them, quoted in the message.

    Returns
    -------
    list of str
        One message per pair of blocks that share values, naming the first two variables that
        do and how many more.
    """
    seen: dict[tuple[int, int | None], ResolvedVariable] = {}
    pairs: dict[tuple[str, str], list[tuple[ResolvedVariable, ResolvedVariable]]] = {}
    for variables in found.values():
        for v in variables:
            first = seen.setdefault((v.value_reference, v.element), v)
            if first is not v:
                blocks = (first.ours.split("[")[0], v.ours.split("[")[0])
                pairs.setdefault(blocks, []).append((first, v))
    return [_alias_text(shared, mapping or VariableMap()) for shared in pairs.values()]


def _alias_text(shared: list[tuple[ResolvedVariable, ResolvedVariable]], mapping) -> str:
    first, second = shared[0]
    more = f" (and {len(shared) - 1} more like them)" if len(shared) > 1 else ""
    if first.theirs == second.theirs:
        how = next((mapping.entry(v.ours) for v in (second, first) if mapping.maps(v.ours)), "")
        return (
            f"our {first.ours} and {second.ours} both map to its {second.theirs!r}"
            f"{f' ({how})' if how else ''}{more}: each of our variables needs one of its own"
        )
    return (
        f"our {first.ours} and {second.ours} map to {first.theirs!r} and {second.theirs!r}, "
        f"which share value reference {second.value_reference} in its modelDescription.xml"
        f"{more}: each of our variables needs one of its own"
    )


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


__all__ = [
    "BLOCKS",
    "BLOCK_NAMES",
    "ELASTIC_BLOCKS",
    "REQUIRED",
    "ResolvedVariable",
    "VariableMap",
    "aliasing_problems",
    "array_problem",
    "block_references",
    "count_axes",
    "interface_problems",
    "mapping_problems",
    "read_variable_map",
    "resolve_variables",
    "split_name",
    "variable_lookup",
]
