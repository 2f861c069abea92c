"""User filters from a TOML file: one ``[filters.NAME]`` table per filter.

Example::

    [filters.slope5]            # an FIR filter: coefficients of z^0, z^-1, ... as applied
    num = [200.0, 100.0, 0.0, -100.0, -200.0]   # (a differentiator's carry the 1/ts)
    ts = 0.001                  # optional, seconds; the caller's default otherwise

    [filters.lowpass]           # an IIR filter
    num = [100.0, -100.0]
    den = [1.0, -0.9]

    [filters.D2_200Hz]          # a built-in scheme with another cut-off (rad/s)
    scheme = "D2"
    wc = 1256.6
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from filters.discrete import DiscreteFilter
from filters.errors import ConfigError
from filters.schemes import DEFAULT_OMEGA_C, DEFAULT_TS, filter_from_config


def filters_from_table(
    table: Mapping[str, Any],
    *,
    ts: float = DEFAULT_TS,
    omega_c: float = DEFAULT_OMEGA_C,
    source: str = "configuration",
) -> dict[str, DiscreteFilter]:
    """Return the filters of a parsed ``[filters]`` table, keyed by name, in file order.

    Parameters
    ----------
    table : mapping
        NAME → entry, each entry as accepted by :func:`~filters.schemes.filter_from_config`.
    ts : float, optional
        Sampling time for entries without ``ts``, seconds.
    omega_c : float, optional
        Cut-off pulsation for ``scheme = "D2"`` entries without ``wc``, rad/s.
    source : str, optional
        Where the table comes from, quoted in error messages.

    Returns
    -------
    dict of str to DiscreteFilter

    Raises
    ------
    ConfigError
        If an entry is not a table or holds a bad value; the message names the entry.
    """
    result: dict[str, DiscreteFilter] = {}
    for name, entry in table.items():
        where = f"{source}: [filters.{name}]"
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{where} = {entry!r}: must be a table with num/den or scheme")
        result[name] = filter_from_config(entry, ts=ts, omega_c=omega_c, name=name, source=where)
    return result


def load_filter_config(
    path: str | Path, *, ts: float = DEFAULT_TS, omega_c: float = DEFAULT_OMEGA_C
) -> dict[str, DiscreteFilter]:
    """Read the ``[filters.NAME]`` tables of a TOML file and return the filters by name.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    ts : float, optional
        Sampling time for tables without ``ts``, seconds.
    omega_c : float, optional
        Cut-off pulsation for ``scheme = "D2"`` tables without ``wc``, rad/s.

    Returns
    -------
    dict of str to DiscreteFilter

    Raises
    ------
    ConfigError
        If the file cannot be read, is not valid TOML, has no ``[filters]`` table, or a table
        holds a bad value; the message names the file and the table.
    """
    file = Path(path)
    try:
        document = tomllib.loads(file.read_text(encoding="utf-8"))
    except OSError as error:
        raise ConfigError(f"{file}: cannot read the filter file ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{file}: not valid TOML ({error})") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"{file}: byte {error.start} is not UTF-8; save it as UTF-8") from None
    table = document.get("filters")
    if not isinstance(table, Mapping) or not table:
        raise ConfigError(f"{file}: no [filters.NAME] table; define one per filter")
    return filters_from_table(table, ts=ts, omega_c=omega_c, source=str(file))
