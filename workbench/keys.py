"""Reading configuration tables with a schema: unknown keys and wrong types are refused with the
key's path and the accepted values.

A schema maps each key to a :class:`Field` (its type, default and accepted values) or to a nested
schema (a sub-table). :func:`read_table` returns a plain dict with defaults filled in.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from filters.errors import ConfigError


@dataclass(frozen=True)
class Field:
    """One configuration key.

    Attributes
    ----------
    kind : type or tuple of types
        Accepted Python type(s) of the TOML value (``float`` also accepts integers).
    default : object
        Value when the key is absent (``REQUIRED`` to make it mandatory).
    choices : tuple, optional
        Accepted values (for strings) or, for lists, accepted items.
    minimum : float, optional
        Smallest accepted number (inclusive).
    """

    kind: type | tuple[type, ...]
    default: Any
    choices: tuple | None = None
    minimum: float | None = None


REQUIRED = object()


def _describe(kind) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
    }
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def _check_value(value, spec: Field, path: str, source: str):
    kinds = spec.kind if isinstance(spec.kind, tuple) else (spec.kind,)
    accepted = value
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        accepted = float(value)
    if isinstance(value, bool) and bool not in kinds:
        accepted = None
    if accepted is None or not isinstance(accepted, kinds):
        raise ConfigError(f"{source}: {path} = {value!r} must be {_describe(spec.kind)}")
    if isinstance(accepted, float) and not math.isfinite(accepted):
        raise ConfigError(f"{source}: {path} = {value!r} must be finite")
    if spec.minimum is not None and isinstance(accepted, int | float) and accepted < spec.minimum:
        raise ConfigError(f"{source}: {path} = {value!r} must be ≥ {spec.minimum}")
    if spec.choices is not None:
        items = accepted if isinstance(accepted, list) else [accepted]
        for item in items:
            if item not in spec.choices:
                raise ConfigError(
                    f"{source}: {path} = {value!r}: {item!r} is not one of "
                    f"{', '.join(map(repr, spec.choices))}"
                )
    return accepted


def read_table(
    table: Mapping[str, Any], schema: Mapping[str, Any], *, path: str, source: str
) -> dict[str, Any]:
    """Check ``table`` against ``schema`` and fill in defaults.

    Parameters
    ----------
    table : mapping
        The parsed TOML table.
    schema : mapping
        Key → :class:`Field`, or key → nested schema for a sub-table.
    path : str
        Dotted path of the table (``"study"``), for messages.
    source : str
        The file name (or ``"<default>"``), for messages.

    Raises
    ------
    ConfigError
        Naming the file, the key's path and the accepted keys, types or values.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: {path} must be a table")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {path}.{unknown[0]}; accepted keys are {', '.join(schema)}"
        )
    result = {}
    for key, spec in schema.items():
        key_path = f"{path}.{key}"
        if isinstance(spec, Mapping):
            result[key] = read_table(table.get(key, {}), spec, path=key_path, source=source)
        elif key in table:
            result[key] = _check_value(table[key], spec, key_path, source)
        elif spec.default is REQUIRED:
            raise ConfigError(f"{source}: missing required key {key_path}")
        else:
            result[key] = spec.default
    return result


def load_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, with a :class:`ConfigError` naming the file on failure."""
    path = Path(path)
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except OSError as error:
        raise ConfigError(f"{path}: cannot be read ({error.strerror})") from error
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: is not valid TOML ({error})") from error
