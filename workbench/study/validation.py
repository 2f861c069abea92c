"""Checks and look-ups that several configuration readers share (the study's and a campaign's):
value lists, observer gains, filter names. Errors name the file and the key.
"""

from __future__ import annotations

import math
from typing import Any

from filters import DiscreteFilter, filter_by_name, load_filter_config
from filters.errors import ConfigError
from workbench.detection.observer import MomentumObserver, ObserverGainError
from workbench.detection.uncertainty import UConfiguration
from workbench.keys import Field, read_table


def filter_named(name: str, *, ts: float, filters_file: str) -> DiscreteFilter:
    """A differentiation filter by name: one of ``filters_file``'s, else a built-in scheme.

    Parameters
    ----------
    name : str
        ``"D1"``, ``"D2"``, ``"backward"`` or a ``[filters.NAME]`` of the file.
    ts : float
        Sampling time (s).
    filters_file : str
        A TOML file of user filters ("" for none).

    Returns
    -------
    filters.DiscreteFilter
    """
    user = load_filter_config(filters_file, ts=ts) if filters_file else {}
    return user[name] if name in user else filter_by_name(name, ts=ts)


def check_positive_values(values: tuple, path: str, source: str) -> None:
    """Refuse a list key holding anything but distinct positive finite numbers.

    Parameters
    ----------
    values : tuple
        The key's values.
    path : str
        The key's dotted path, for the message.
    source : str
        The file, for the message.

    Raises
    ------
    ConfigError
    """
    for value in values:
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and value > 0):
            raise ConfigError(f"{source}: {path}: {value!r} must be a positive finite number")
    if len(set(values)) != len(values):
        raise ConfigError(f"{source}: {path}: {list(values)} repeats a value")


def check_observer_gains(gains: tuple, *, ts: float, form: str, path: str, source: str) -> None:
    """Refuse observer gains that are not distinct positive numbers or unstable in the form.

    The discrete form's limits at ``ts`` are those of
    :class:`~workbench.detection.observer.MomentumObserver`.

    Parameters
    ----------
    gains : tuple
        K_O values (1/s).
    ts : float
        Sampling time (s).
    form : {"exact", "euler", "trapezoidal"}
        The observer's discrete form.
    path : str
        The key's dotted path, for the message.
    source : str
        The file, for the message.

    Raises
    ------
    ConfigError
    """
    check_positive_values(gains, path, source)
    for gain in gains:
        try:
            MomentumObserver(float(gain), ts=ts, form=form)
        except ObserverGainError as error:
            raise ConfigError(f"{source}: {path}: {error}") from error


def read_extra_uncertainties(tables: Any, source: str) -> tuple[UConfiguration, ...]:
    """The ``[study.uncertainty.NAME]`` tables: more U-configurations by name.

    Parameters
    ----------
    tables : dict
        Name → table with ``max_percent`` (default 5 %).
    source : str
        The file, for messages.

    Returns
    -------
    tuple of UConfiguration

    Raises
    ------
    ConfigError
        Not a table of tables, or ``max_percent`` not in [0, 100).
    """
    if not isinstance(tables, dict) or not all(isinstance(t, dict) for t in tables.values()):
        raise ConfigError(
            f"{source}: study.uncertainty must hold tables [study.uncertainty.NAME] with "
            "max_percent"
        )
    extras = []
    for name, entry in tables.items():
        path = f"study.uncertainty.{name}"
        schema = {"max_percent": Field(float, 5.0, minimum=0.0)}
        percent = read_table(entry, schema, path=path, source=source)["max_percent"]
        if not percent < 100.0:
            raise ConfigError(f"{source}: {path}.max_percent = {percent} must be below 100")
        extras.append(UConfiguration(name, percent))
    return tuple(extras)
