"""Configuration keys, each declared once: its type, default, accepted values and meaning.

A configuration record is a frozen dataclass whose fields are declared with :func:`setting`
(a key) or :func:`table` (a sub-table of keys). From those declarations alone come the reader's
schema (:func:`schema_of`, checked by :func:`read_table`: unknown keys and wrong types are
refused with the key's path and the accepted values) and the commented default configuration
(:func:`commented_table`) that ``--print-config`` prints.
"""

from __future__ import annotations

import inspect
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from filters.errors import ConfigError


@dataclass(frozen=True)
class Field:
    """One configuration key.

    Parameters
    ----------
    kind : type or tuple of types
        Accepted Python type(s) of the TOML value (``float`` also accepts integers).
    default : object
        Value when the key is absent (``REQUIRED`` to make it mandatory).
    choices : tuple, optional
        Accepted values (for strings) or, for lists, accepted items.
    minimum : float, optional
        Smallest accepted number (inclusive).
    doc : str
        One line on the key's meaning and unit (the comment of the commented default).
    positive : bool
        Numbers must be > 0 (not only ≥ ``minimum``).
    nonempty : bool
        A list must hold at least one value.
    distinct : bool
        A list may not repeat a value (a repeated run or row); per-axis values may.
    """

    kind: type | tuple[type, ...]
    default: Any
    choices: tuple | None = None
    minimum: float | None = None
    doc: str = ""
    positive: bool = False
    nonempty: bool = False
    distinct: bool = True


REQUIRED = object()
_KEY = "workbench.key"
_TABLE = "workbench.table"


def setting(
    default: Any,
    doc: str,
    *,
    choices: tuple | None = None,
    minimum: float | None = None,
    positive: bool = False,
    nonempty: bool = False,
    kind: type | None = None,
    distinct: bool = True,
) -> Any:
    """Declare a dataclass field as a configuration key.

    Its TOML type follows from the default (a tuple is a TOML list, a float also accepts
    integers); the default is read as a list for tuple fields and turned back into a tuple by
    :func:`record_from_table`.

    Parameters
    ----------
    default : object
        The value when the key is absent (immutable: tuples for lists).
    doc : str
        One line on the meaning and unit.
    choices : tuple, optional
        Accepted values (for strings) or accepted items (for lists).
    minimum : float, optional
        Smallest accepted number (inclusive).
    positive : bool
        Numbers must be > 0.
    nonempty : bool
        A list key must hold at least one value.
    kind : type, optional
        The TOML type when the default does not tell it (a default of None: the key is optional
        and absent means None).
    distinct : bool
        A list may not repeat a value (False for per-axis values).

    Returns
    -------
    dataclasses.Field
    """
    kind = kind or (list if isinstance(default, tuple) else type(default))
    spec = Field(
        kind, list(default) if isinstance(default, tuple) else default, choices, minimum, doc,
        positive, nonempty, distinct,
    )  # fmt: skip
    return field(default=default, metadata={_KEY: spec})


def table(record: type, doc: str) -> Any:
    """Declare a dataclass field as a sub-table of keys, read into the dataclass ``record``.

    Parameters
    ----------
    record : type
        A dataclass whose fields are declared with :func:`setting`.
    doc : str
        One line on what the table holds.

    Returns
    -------
    dataclasses.Field
    """
    return field(default_factory=record, metadata={_TABLE: (record, doc)})


def schema_of(record: type) -> dict[str, Any]:
    """The :func:`read_table` schema of a dataclass declared with :func:`setting` and :func:`table`.

    Fields declared otherwise are not keys.

    Parameters
    ----------
    record : type
        The dataclass.

    Returns
    -------
    dict
        Key → :class:`Field`, or key → nested schema.
    """
    schema: dict[str, Any] = {}
    for item in fields(record):
        if _KEY in item.metadata:
            schema[item.name] = item.metadata[_KEY]
        elif _TABLE in item.metadata:
            schema[item.name] = schema_of(item.metadata[_TABLE][0])
    return schema


def record_from_table(record: type, values: Mapping[str, Any], **extra: Any) -> Any:
    """Build the dataclass ``record`` from the checked values of :func:`read_table`.

    Parameters
    ----------
    record : type
        The dataclass (declared with :func:`setting` and :func:`table`).
    values : mapping
        Key → value as :func:`read_table` returns them for :func:`schema_of` ``(record)``.
    **extra
        Values of fields that are not keys.

    Returns
    -------
    object
        An instance of ``record``: lists of tuple fields as tuples, sub-tables as records.
    """
    arguments = dict(extra)
    for item in fields(record):
        if item.name not in values:
            continue
        value = values[item.name]
        if _TABLE in item.metadata:
            value = record_from_table(item.metadata[_TABLE][0], value)
        elif isinstance(item.default, tuple):
            value = tuple(value)
        arguments[item.name] = value
    return record(**arguments)


def with_key_docs(record: type) -> type:
    """Class decorator: append a numpydoc Parameters section to ``record``'s docstring.

    One entry per field, from the :func:`setting` and :func:`table` declarations (fields declared
    otherwise keep the entries the docstring already gives them after a ``Parameters`` heading).

    Parameters
    ----------
    record : type
        A dataclass declared with :func:`setting` and :func:`table`.

    Returns
    -------
    type
        ``record``, with its ``__doc__`` completed.
    """
    entries = []
    for item in fields(record):
        if _KEY in item.metadata:
            spec = item.metadata[_KEY]
            kinds = spec.kind if isinstance(spec.kind, tuple) else (spec.kind,)
            kind = " or ".join(k.__name__ for k in kinds)
            entries.append(f"{item.name} : {kind}\n    {_doc_with_choices(spec)}")
        elif _TABLE in item.metadata:
            sub, doc = item.metadata[_TABLE]
            entries.append(f"{item.name} : {sub.__name__}\n    {doc}")
    text = inspect.cleandoc(record.__doc__ or "")
    head, marker, tail = text.partition("Parameters\n----------\n")
    listed = "\n".join(entries)
    record.__doc__ = (
        f"{head}Parameters\n----------\n{listed}\n{tail}"
        if marker
        else (f"{text}\n\nParameters\n----------\n{listed}\n")
    )
    return record


def _doc_with_choices(spec: Field) -> str:
    """A key's doc, with its accepted values when it has a short list of them."""
    if spec.choices is None or len(spec.choices) > 4:
        return spec.doc
    return f"{spec.doc}: {' | '.join(_toml_value(c) for c in spec.choices)}"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    return repr(value)


def _assignment(name: str, default: Any) -> str:
    """``name = default`` in TOML; commented out for a key that is absent by default (None)."""
    return f"# {name} = …" if default is None else f"{name} = {_toml_value(default)}"


def commented_table(record: type, path: str) -> str:
    """The TOML text of a record's defaults, one key a line with its doc as a comment.

    Its sub-tables follow, each headed by its doc as a comment.

    Parameters
    ----------
    record : type
        The dataclass (declared with :func:`setting` and :func:`table`).
    path : str
        The table's dotted path (``"study"``).

    Returns
    -------
    str
        The commented TOML, without a final newline.
    """
    lines, tables = [f"[{path}]"], []
    keys = [item for item in fields(record) if _KEY in item.metadata]
    assignments = {item.name: _assignment(item.name, item.default) for item in keys}
    width = max(len(text) for text in assignments.values())
    for item in keys:
        assignment = assignments[item.name]
        lines.append(f"{assignment:<{width}}  # {_doc_with_choices(item.metadata[_KEY])}")
    for item in fields(record):
        if _TABLE in item.metadata:
            sub, doc = item.metadata[_TABLE]
            tables.append(f"\n\n# {doc}\n{commented_table(sub, f'{path}.{item.name}')}")
    return "\n".join(lines) + "".join(tables)


def values_table(config: Any, path: str) -> str:
    """The TOML text of a record's values, its sub-tables after (the effective configuration).

    Keys whose value is None (absent) are left out; what :func:`commented_table` prints as the
    defaults, this prints as the run used them.

    Parameters
    ----------
    config : dataclass instance
        The record (declared with :func:`setting` and :func:`table`).
    path : str
        The table's dotted path (``"study"``).

    Returns
    -------
    str
        The TOML, without a final newline.
    """
    lines, tables = [f"[{path}]"], []
    for item in fields(config):
        value = getattr(config, item.name)
        if _KEY in item.metadata and value is not None:
            lines.append(f"{item.name} = {_toml_value(value)}")
        elif _TABLE in item.metadata:
            tables.append("\n\n" + values_table(value, f"{path}.{item.name}"))
    return "\n".join(lines) + "".join(tables)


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
    if spec.positive and isinstance(accepted, int | float) and not accepted > 0:
        raise ConfigError(f"{source}: {path} = {value!r} must be > 0")
    if spec.nonempty and isinstance(accepted, list) and not accepted:
        raise ConfigError(f"{source}: {path} = []: give at least one value")
    if spec.distinct and isinstance(accepted, list) and _repeats(accepted):
        raise ConfigError(f"{source}: {path}: {accepted!r} repeats a value")
    if spec.choices is not None:
        items = accepted if isinstance(accepted, list) else [accepted]
        for item in items:
            if item not in spec.choices:
                raise ConfigError(
                    f"{source}: {path} = {value!r}: {item!r} is not one of "
                    f"{', '.join(map(repr, spec.choices))}"
                )
    return accepted


def _repeats(items: list) -> bool:
    """Whether a list of plain values holds one twice (a repeated run or row, never meant)."""
    plain = [item for item in items if isinstance(item, str | int | float)]
    return len(set(plain)) != len(plain)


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

    Returns
    -------
    dict
        Key → checked value (integers as floats for float keys, defaults filled in), or key →
        dict for a sub-table.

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
    """Parse a TOML file, with a :class:`ConfigError` naming the file on failure.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ConfigError
        When the file cannot be read or is not valid TOML.
    """
    text = read_text_file(path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: is not valid TOML ({error})") from error


def read_text_file(path: str | Path) -> str:
    """The text of a UTF-8 file, with a :class:`ConfigError` naming the file on failure.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    str
        Its text.

    Raises
    ------
    ConfigError
        When the file cannot be read (naming the reason) or is not UTF-8 (naming the first
        bad byte and its line).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ConfigError(f"{path}: cannot be read ({error.strerror})") from error
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise ConfigError(
            f"{path}: line {line}: byte 0x{data[error.start]:02x} is not UTF-8; save the file "
            "as UTF-8"
        ) from None


ROBOT_FILE_SUFFIXES = (".toml", ".urdf")
"""Suffixes that make a robot key's value a file rather than a catalog name."""


def path_from_file(value: str, folder: Path | None) -> str:
    """A file path named in a configuration file, taken relative to that file's folder.

    Parameters
    ----------
    value : str
        The path as written ("" for none); an absolute path is kept as it is.
    folder : pathlib.Path or None
        The folder of the file that names it; None keeps ``value`` (a path from the command
        line or the working directory).

    Returns
    -------
    str
        ``folder / value``, or ``value`` when it is "" or ``folder`` is None.
    """
    if not value or folder is None:
        return value
    return str(folder / value)


def robot_from_file(value: str, folder: Path | None) -> str:
    """A robot key's value named in a configuration file, a robot file taken from its folder.

    A catalog name stays a name.

    Parameters
    ----------
    value : str
        A catalog name or a robot file (TOML or URDF).
    folder : pathlib.Path or None
        The folder of the configuration file; None keeps ``value``.

    Returns
    -------
    str
        The file's path relative to ``folder`` when ``value`` ends in ``.toml`` or ``.urdf``
        or names a file there, else ``value``.
    """
    if not value or folder is None:
        return value
    candidate = folder / value
    if Path(value).suffix.lower() in ROBOT_FILE_SUFFIXES or candidate.is_file():
        return str(candidate)
    return value
