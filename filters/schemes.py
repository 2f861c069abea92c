"""The differentiation schemes of the paper, D1 (11) and D2 (12), and user-defined filters."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy.typing as npt

from filters.defaults import DEFAULT_OMEGA_C, DEFAULT_TS
from filters.discrete import DiscreteFilter, check_sampling_time
from filters.errors import ConfigError

SchemeName = Literal["D1", "D2", "backward"]
"""Built-in schemes: D1 (11), D2 (12) and the first-order backward difference."""

SCHEME_NAMES: tuple[str, ...] = get_args(SchemeName)

CONFIG_KEYS = ("num", "den", "ts", "scheme", "wc", "name")


def check_cutoff(omega_c: float, *, ts: float) -> float:
    """Return the cut-off pulsation after checking 0 < ω_c < π/T_s (below Nyquist).

    Parameters
    ----------
    omega_c : float
        Cut-off pulsation ω_c of D2 (12) in rad/s.
    ts : float
        Sampling time T_s in seconds.

    Returns
    -------
    float
        ``omega_c`` as a float.

    Raises
    ------
    ConfigError
        If ω_c is not a finite number in (0, π/T_s).
    """
    ts = check_sampling_time(ts)
    nyquist = math.pi / ts
    try:
        value = float(omega_c)
    except (TypeError, ValueError):
        raise ConfigError(f"cut-off omega_c = {omega_c!r}: must be a number of rad/s") from None
    shown = omega_c if isinstance(omega_c, bool) else value
    if isinstance(omega_c, bool) or not math.isfinite(value) or not 0.0 < value < nyquist:
        raise ConfigError(
            f"cut-off omega_c = {shown!r} rad/s: must lie in (0, {nyquist:.6g}) rad/s, "
            f"below the Nyquist pulsation pi/ts for ts = {ts:g} s"
        )
    return value


@dataclass(frozen=True)
class FilteredDerivativeCoefficients:
    """Coefficients of the first-order filtered derivative D2 (12).

    Parameters
    ----------
    d : float
        d = 2/(ω_c T_s), dimensionless.
    alpha : float
        α = d ω_c/(1 + d), in 1/s.
    beta : float
        β = (d − 1)/(d + 1), the pole of G_2(z), dimensionless, |β| < 1.
    """

    d: float
    alpha: float
    beta: float


def filtered_derivative_coefficients(
    ts: float, *, omega_c: float = DEFAULT_OMEGA_C
) -> FilteredDerivativeCoefficients:
    """Return d, α and β of D2 (12) for a sampling time and a cut-off pulsation.

    Parameters
    ----------
    ts : float
        Sampling time T_s in seconds.
    omega_c : float, optional
        Cut-off pulsation ω_c in rad/s, 0 < ω_c < π/T_s.

    Returns
    -------
    FilteredDerivativeCoefficients

    Raises
    ------
    ConfigError
        If ``ts`` ≤ 0 or ω_c is outside (0, π/T_s).
    """
    ts = check_sampling_time(ts)
    omega_c = check_cutoff(omega_c, ts=ts)
    d = 2.0 / (omega_c * ts)
    return FilteredDerivativeCoefficients(
        d=d, alpha=d * omega_c / (1.0 + d), beta=(d - 1.0) / (d + 1.0)
    )


def fourth_order_backward_difference(ts: float) -> DiscreteFilter:
    """Return D1, the fourth-order backward finite difference (11).

    G_1(z) = (2 + z⁻¹ − z⁻³ − 2z⁻⁴)/(10 T_s), an FIR filter.

    Parameters
    ----------
    ts : float
        Sampling time T_s in seconds, > 0.

    Returns
    -------
    DiscreteFilter
        Named ``"D1"``.

    Raises
    ------
    ConfigError
        If ``ts`` ≤ 0 or is not finite.
    """
    ts = check_sampling_time(ts)
    a, b = 2.0 / (10.0 * ts), 1.0 / (10.0 * ts)
    return DiscreteFilter((a, b, 0.0, -b, -a), (1.0,), ts, name="D1")


def filtered_derivative(ts: float, *, omega_c: float = DEFAULT_OMEGA_C) -> DiscreteFilter:
    """Return D2, the first-order low-pass filtered derivative (12).

    G_2(z) = α (1 − z⁻¹)/(1 − β z⁻¹), the bilinear (Tustin) image of ω_c s/(s + ω_c).

    Parameters
    ----------
    ts : float
        Sampling time T_s in seconds, > 0.
    omega_c : float, optional
        Cut-off pulsation ω_c in rad/s, 0 < ω_c < π/T_s; the paper's 2π·110 by default.

    Returns
    -------
    DiscreteFilter
        Named ``"D2"``.

    Raises
    ------
    ConfigError
        If ``ts`` ≤ 0 or ω_c is outside (0, π/T_s).
    """
    coefficients = filtered_derivative_coefficients(ts, omega_c=omega_c)
    alpha = coefficients.alpha
    return DiscreteFilter((alpha, -alpha), (1.0, -coefficients.beta), ts, name="D2")


def backward_difference(ts: float) -> DiscreteFilter:
    """Return the first-order backward difference G(z) = (1 − z⁻¹)/T_s, a simple reference.

    Parameters
    ----------
    ts : float
        Sampling time T_s in seconds, > 0.

    Returns
    -------
    DiscreteFilter
        Named ``"backward"``.

    Raises
    ------
    ConfigError
        If ``ts`` ≤ 0 or is not finite.
    """
    ts = check_sampling_time(ts)
    return DiscreteFilter((1.0 / ts, -1.0 / ts), (1.0,), ts, name="backward")


def user_filter(
    numerator: Sequence[float] | npt.ArrayLike,
    denominator: Sequence[float] | npt.ArrayLike = (1.0,),
    *,
    ts: float,
    name: str = "user",
) -> DiscreteFilter:
    """Return a user's causal FIR or IIR filter from its coefficients in powers of z⁻¹.

    Parameters
    ----------
    numerator : sequence of float
        b_0, b_1, … (coefficients of z⁰, z⁻¹, …).
    denominator : sequence of float, optional
        a_0, a_1, …; ``(1.0,)`` (an FIR filter) by default.
    ts : float
        Sampling time T_s in seconds, > 0.
    name : str, optional
        Label for tables and messages.

    Returns
    -------
    DiscreteFilter

    Raises
    ------
    ConfigError
        If a coefficient is not finite, the filter is not causal or not stable, or ``ts`` ≤ 0
        (see :class:`~filters.discrete.DiscreteFilter` for the precise conditions).
    """
    return DiscreteFilter(tuple(numerator), tuple(denominator), ts, name=name)


def filter_by_name(
    name: SchemeName, *, ts: float = DEFAULT_TS, omega_c: float = DEFAULT_OMEGA_C
) -> DiscreteFilter:
    """Return a built-in scheme by name: ``"D1"`` (11), ``"D2"`` (12) or ``"backward"``.

    Parameters
    ----------
    name : {"D1", "D2", "backward"}
        The scheme.
    ts : float, optional
        Sampling time T_s in seconds.
    omega_c : float, optional
        Cut-off pulsation of D2 in rad/s (ignored by the others).

    Returns
    -------
    DiscreteFilter

    Raises
    ------
    ConfigError
        If the name is unknown or a parameter is out of range.
    """
    if name == "D1":
        return fourth_order_backward_difference(ts)
    if name == "D2":
        return filtered_derivative(ts, omega_c=omega_c)
    if name == "backward":
        return backward_difference(ts)
    raise ConfigError(f"filter scheme {name!r} is unknown: expected one of {list(SCHEME_NAMES)}")


def filter_from_config(
    spec: str | Mapping[str, Any],
    *,
    ts: float = DEFAULT_TS,
    omega_c: float = DEFAULT_OMEGA_C,
    name: str | None = None,
    source: str = "configuration",
) -> DiscreteFilter:
    """Return a filter from a configuration entry.

    Parameters
    ----------
    spec : str or mapping
        Either a scheme name (``"D1"``, ``"D2"``, ``"backward"``) or a table with either
        ``num`` (list of b_k) and optional ``den`` (list of a_k, default ``[1]``), or ``scheme``
        (a scheme name) and optional ``wc`` (ω_c of D2, rad/s); both forms accept ``ts``
        (seconds) and ``name``.
    ts : float, optional
        Sampling time used when the entry gives none.
    omega_c : float, optional
        Cut-off pulsation of D2 used when the entry gives none.
    name : str, optional
        Label of the filter (the table's key in a config file); the entry's ``name`` or the
        scheme name by default.
    source : str, optional
        Where the entry comes from (a file and table), quoted in error messages.

    Returns
    -------
    DiscreteFilter

    Raises
    ------
    ConfigError
        On an unknown key, a missing ``num``/``scheme``, a wrongly typed value, or any value
        the filter refuses; the message names ``source``, the key and the value.
    """
    if isinstance(spec, str):
        built = filter_by_name(spec, ts=ts, omega_c=omega_c)  # type: ignore[arg-type]
        return built if name is None else user_filter(built.b, built.a, ts=built.ts, name=name)
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{source}: filter entry {spec!r} must be a scheme name or a table")
    unknown = sorted(set(spec) - set(CONFIG_KEYS))
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {unknown[0]!r}; accepted keys: {list(CONFIG_KEYS)}"
        )
    label = name if name is not None else str(spec.get("name", spec.get("scheme", "user")))
    try:
        return _filter_from_table(spec, ts=ts, omega_c=omega_c, label=label)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def _filter_from_table(
    spec: Mapping[str, Any], *, ts: float, omega_c: float, label: str
) -> DiscreteFilter:
    entry_ts = spec.get("ts", ts)
    if ("num" in spec) == ("scheme" in spec):
        raise ConfigError(
            "give either 'num' (with optional 'den') or 'scheme', not both or neither"
        )
    if "scheme" in spec:
        if "den" in spec:
            raise ConfigError("'den' goes with 'num', not with 'scheme'")
        built = filter_by_name(spec["scheme"], ts=entry_ts, omega_c=spec.get("wc", omega_c))
        return user_filter(built.b, built.a, ts=built.ts, name=label)
    if "wc" in spec:
        raise ConfigError("'wc' goes with 'scheme', not with 'num'")
    for key in ("num", "den"):
        if key in spec and (isinstance(spec[key], str) or not isinstance(spec[key], Sequence)):
            raise ConfigError(f"{key} = {spec[key]!r} must be a list of numbers")
    return user_filter(spec["num"], spec.get("den", (1.0,)), ts=entry_ts, name=label)
