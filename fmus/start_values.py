"""Start values of an FMU, named by us or by the FMU, grouped by FMI type for its setters.

:class:`fmus.driver.FMUDriver` sets them in Initialization Mode through the FMU's call set
(:mod:`fmus.fmi_calls`), whose ``start_types`` say which FMI types may be started and how a
value is converted for them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from fmus.errors import FMUFileError
from fmus.variables import BLOCKS, VariableMap, variable_lookup


def start_references(
    description,
    start_values: Mapping[str, object],
    mapping: VariableMap,
    *,
    types: Mapping[str, Callable[[object], object]],
    path: Path,
) -> dict[str, tuple[list, list]]:
    """Start values grouped by FMI type: ``{"Real": (refs, values), …}``.

    An FMI 3.0 array variable is set whole (nValues counts all its elements): named by its
    own name, it takes a sequence of all its values; named by its elements (``q0[2]``), the
    elements not given keep the array's declared start values.

    Parameters
    ----------
    description : fmpy.model_description.ModelDescription
        The FMU's model description.
    start_values : mapping
        Our parameter names (``"q0[2]"``) or FMU names → start values.
    mapping : VariableMap
        Our names → the FMU's names.
    types : mapping of str to callable
        The FMI types a start value may be given for → the conversion of a value
        (:data:`fmus.fmi_calls.SETTERS2`, :data:`fmus.fmi3_slave.SETTERS3`).
    path : pathlib.Path
        The FMU file, for messages.

    Returns
    -------
    dict
        FMI type name → (value references, converted values), in the order given (array
        variables last).

    Raises
    ------
    FMUFileError
        When a name is not a variable of one of ``types``, or an array variable is not given
        all its values and has no declared start values for the others.
    """
    lookup = variable_lookup(description)
    grouped: dict[str, tuple[list, list]] = {}
    arrays: dict[int, tuple[object, dict[int, object]]] = {}
    for name, value in start_values.items():
        ours = "[" in name and name.split("[")[0] in BLOCKS
        theirs = mapping.their_name(name) if ours else name
        element, variable = lookup.get(theirs, (None, None))
        if variable is None or variable.type not in types:
            raise FMUFileError(
                f"FMU {path}: no {', '.join(types)} variable {theirs!r} to start at {value}"
            )
        if getattr(variable, "shape", None) and element is None:
            values = _all_values(path, theirs, variable, value)
            arrays.setdefault(variable.valueReference, (variable, {}))[1].update(enumerate(values))
            continue
        if element is not None:
            arrays.setdefault(variable.valueReference, (variable, {}))[1][element] = value
            continue
        refs, values = grouped.setdefault(variable.type, ([], []))
        refs.append(variable.valueReference)
        values.append(types[variable.type](value))
    for reference, (variable, elements) in arrays.items():
        refs, values = grouped.setdefault(variable.type, ([], []))
        refs.append(reference)
        values.extend(map(types[variable.type], _whole(path, variable, elements)))
    return grouped


def _all_values(path: Path, theirs: str, variable, value) -> np.ndarray:
    """The values of an array variable started by its own name, all of them or refused."""
    values = np.atleast_1d(np.asarray(value, dtype=object)).ravel()
    if values.size != int(np.prod(variable.shape)):
        raise FMUFileError(
            f"FMU {path}: array variable {theirs!r} of shape {variable.shape} "
            f"started with {values.size} value(s): give all of them"
        )
    return values


def _whole(path: Path, variable, elements: dict[int, object]) -> list:
    """All values of an FMI 3.0 array variable (row-major): the given ``elements`` (index →
    value), the others from its declared start values."""
    declared = str(variable.start or "").split()
    size = int(np.prod(variable.shape))
    missing = [e for e in range(size) if e not in elements]
    if missing and len(declared) != size:
        raise FMUFileError(
            f"FMU {path}: array variable {variable.name!r} has no start values for its "
            f"elements {[e + 1 for e in missing]}: give all of them"
        )
    return [elements[e] if e in elements else declared[e] for e in range(size)]


__all__ = ["start_references"]
