"""Checks and look-ups that several configuration readers share (the study's and a campaign's):
value lists, observer gains, filter names, the files a configuration names. Errors name the file
and the key.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from filters import DiscreteFilter, filter_by_name, load_filter_config
from filters.errors import ConfigError
from workbench.detection.observer import MomentumObserver, ObserverGainError
from workbench.detection.uncertainty import UConfiguration
from workbench.keys import Field, path_from_file, read_table, robot_from_file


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

    Raises
    ------
    ConfigError
        A filter of the file that is not a differentiator at the study's ``ts``
        (:func:`check_differentiator`).
    """
    user = load_filter_config(filters_file, ts=ts) if filters_file else {}
    if name not in user:
        return filter_by_name(name, ts=ts)
    check_differentiator(user[name], ts=ts, where=f"{filters_file}: [filters.{name}]")
    return user[name]


DIFFERENTIATOR_SLOPE_TOLERANCE = 0.01
"""Largest relative error of a differentiator's low-frequency slope: |G(e^{jωT})/(jω) − 1| as
ω → 0. One per cent of the velocity is already a large error; coefficients typed to four
digits stay well inside it."""


def check_differentiator(filt: DiscreteFilter, *, ts: float, where: str) -> None:
    """Refuse a filter used as a differentiation scheme that is not one at the study's ``ts``.

    A filter G(z) = B(z⁻¹)/A(z⁻¹) estimates velocities, as (11) and (12) do, when it is sampled
    at the study's ``ts`` (its coefficients carry 1/T_s), removes constants, B(1) = 0, and
    has unit slope at low frequency: with B(1) = 0, G(e^{jωT}) → −jωT·Σ k b_k / Σ a_k, so
    −T Σ k b_k / Σ a_k = 1.

    Parameters
    ----------
    filt : filters.DiscreteFilter
        The filter.
    ts : float
        The study's sampling time (s).
    where : str
        The file and table it comes from, for the message.

    Raises
    ------
    ConfigError
        Naming the filter, the value found and the value needed.
    """
    if not math.isclose(filt.ts, ts, rel_tol=1e-9):
        raise ConfigError(
            f"{where}: ts = {filt.ts!r} s differs from the study's ts = {ts!r} s (study.ts); "
            "a filter's coefficients hold at one sampling time: drop its ts or make them agree"
        )
    b, a = filt.b, filt.a
    dc_gain = float(b.sum() / a.sum())
    if abs(b.sum()) > 1e-9 * np.abs(b).sum():
        raise ConfigError(
            f"{where}: G(1) = sum(num)/sum(den) = {dc_gain:.6g}, not 0: the filter does not "
            "remove constants, so it is not a differentiator of positions"
        )
    slope = float(-ts * (np.arange(b.size) * b).sum() / a.sum())
    if abs(slope - 1.0) > DIFFERENTIATOR_SLOPE_TOLERANCE:
        raise ConfigError(
            f"{where}: low-frequency gain G(e^(jwT))/(jw) = {slope:.6g}, not 1 "
            f"(within {DIFFERENTIATOR_SLOPE_TOLERANCE:.0%}): not a differentiator of positions "
            f"at ts = {ts!r} s (its num must carry the 1/ts)"
        )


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


PATH_KEYS = ("fmu", "map", "estimate", "filters_file")
"""Keys of ``[study]`` that name files: relative to the configuration file that names them."""


def paths_from_file(study: dict[str, Any], folder: Path | None) -> dict[str, Any]:
    """A copy of a ``[study]`` table whose file paths are taken from ``folder``.

    Parameters
    ----------
    study : dict
        The table as read.
    folder : pathlib.Path or None
        The folder of the file it was read from; None leaves the paths as given.

    Returns
    -------
    dict
        The table, :data:`PATH_KEYS` and a robot file's path joined to ``folder`` (values of
        the wrong type are left for the reader to refuse).
    """
    study = dict(study)
    for key in PATH_KEYS:
        if isinstance(study.get(key), str):
            study[key] = path_from_file(study[key], folder)
    if isinstance(study.get("robot"), str):
        study["robot"] = robot_from_file(study["robot"], folder)
    return study
