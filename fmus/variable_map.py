"""The mapping file of an external FMU: our variable names → its names.

A TOML file with one table ``[variables]``; each key is one of our names, each value the FMU's
name. A whole block is mapped at once with a ``{j}`` template (j = 1 … n), written either on the
block's name or on its element::

    [variables]
    tau_m = "drive{j}.torque"         # tau_m[1] -> drive1.torque, …
    "qd[{j}]" = "joint{j}.speed"      # the same, written per element
    "q[1]" = "joint1.angle"           # one variable

An explicit entry wins over its block's template. Anything else (another table, a name that is
not ours, an index 0, a template without ``{j}``, a block given twice) is refused with the file
and the key.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from fmus.errors import FMUFileError

BLOCK_NAMES = ("tau_m", "tau_ext", "q", "qd", "qdd", "theta", "thetad", "thetadd", "q0")
"""Our variable blocks (their roles and units are in :data:`fmus.variables.BLOCKS`)."""

_KEY = re.compile(r"([A-Za-z_]\w*)(?:\[(\{j\}|\d+)\])?")


@dataclass(frozen=True)
class VariableMap:
    """Our variable names → the FMU's names.

    Parameters
    ----------
    names : mapping of str to str
        Explicit entries, ``"q[1]" -> "joint1.angle"``.
    templates : mapping of str to str
        Block templates, ``"tau_m" -> "drive{j}.torque"``.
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

    def maps(self, ours: str) -> bool:
        """Whether the map itself names ``ours`` (an entry or its block's template).

        Parameters
        ----------
        ours : str
            Our indexed name, ``"q[1]"``.

        Returns
        -------
        bool
            True when ``ours`` is given an FMU name by the file, not taken as it is.
        """
        return ours in self.names or ours.split("[")[0] in self.templates

    def entry(self, ours: str) -> str:
        """How the map gives ``ours`` its FMU name, quoted for messages.

        Parameters
        ----------
        ours : str
            Our indexed name, ``"q[1]"``.

        Returns
        -------
        str
            ``map file F: "q[1]" = "joint1.angle"`` (or the block's template); just
            ``q[1]`` when not mapped.
        """
        if not self.maps(ours):
            return ours
        where = f"map file {self.source}: " if self.source else "map: "
        if ours in self.names:
            return f'{where}"{ours}" = "{self.names[ours]}"'
        block = ours.split("[")[0]
        return f'{where}{block} = "{self.templates[block]}"'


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
    FMUFileError
        When ``name`` is not an identifier followed by ``[digits]``.
    """
    match = re.fullmatch(r"([A-Za-z_]\w*)\[(\d+)\]", name)
    if match is None:
        raise FMUFileError(f"not an indexed variable name: {name!r} (expected like 'tau_m[3]')")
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
        When the file cannot be read, is not TOML, has another table than ``[variables]``, or
        one of its entries is not ours, not a string, or a malformed index or template; the
        message names the file and the key.
    """
    path = Path(path)
    variables = _variables_table(path, _read_toml(path))
    names: dict[str, str] = {}
    templates: dict[str, str] = {}
    for key, theirs in variables.items():
        block, index = _parse_key(path, key)
        if not isinstance(theirs, str) or not theirs.strip():
            raise FMUFileError(
                f"map file {path}: [variables] {key!r} must be the FMU's variable name (a "
                f"non-empty string), got {theirs!r}"
            )
        if index is None or index == "{j}":
            if "{j}" not in theirs:
                raise FMUFileError(
                    f"map file {path}: [variables] {key!r} = {theirs!r} maps the whole block "
                    f'{block}: write the axis as {{j}}, e.g. "{theirs}{{j}}", or map one '
                    f'element, e.g. "{block}[1]"'
                )
            if block in templates:
                raise FMUFileError(f"map file {path}: [variables] block {block} is mapped twice")
            templates[block] = theirs
        else:
            names[key] = theirs
    return VariableMap(names=names, templates=templates, source=path)


def _read_toml(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FMUFileError(f"map file {path}: no such file") from None
    except IsADirectoryError:
        raise FMUFileError(f"map file {path}: is a directory, not a TOML file") from None
    except UnicodeDecodeError as error:
        raise FMUFileError(
            f"map file {path}: not UTF-8 text (byte {error.start}): a map is a TOML file"
        ) from None
    except OSError as error:
        raise FMUFileError(f"map file {path}: cannot be read: {error.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise FMUFileError(f"map file {path}: not valid TOML: {error}") from None


def _variables_table(path: Path, table: dict) -> dict:
    unknown = [key for key in table if key != "variables"]
    if unknown:
        raise FMUFileError(
            f"map file {path}: unknown key {unknown[0]!r}; a map has one table, [variables] "
            "(our name = its name)"
        )
    variables = table.get("variables")
    if not isinstance(variables, dict) or not variables:
        raise FMUFileError(f"map file {path}: needs a [variables] table (our name = its name)")
    return variables


def _parse_key(path: Path, key: str) -> tuple[str, str | None]:
    match = _KEY.fullmatch(key)
    if match is None or match.group(1) not in BLOCK_NAMES:
        raise FMUFileError(
            f"map file {path}: unknown variable {key!r} in [variables]; ours are "
            f'{", ".join(BLOCK_NAMES)}, as a block (tau_m = "drive{{j}}.torque"), a block '
            'per element ("tau_m[{j}]" = …) or one element ("q[1]" = …)'
        )
    block, index = match.group(1), match.group(2)
    if index is not None and index != "{j}" and int(index) < 1:
        raise FMUFileError(
            f"map file {path}: [variables] {key!r}: axes are numbered from 1 (structured names)"
        )
    return block, index
