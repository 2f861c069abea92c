"""The numbers of the Bode / noise-variance report, as tables (what goes into ``tables/*.csv``).

Every value comes from :mod:`filters`; this module gathers them per filter and per axis and puts
the paper's printed Table I and trajectory T1 beside them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from filters.bounds import ResponseKind, derivative_bounds
from filters.discrete import DiscreteFilter
from filters.errors import ConfigError
from filters.frequency import FrequencyResponse
from filters.noise import noise_gain_table, quantization_variance
from filters.schemes import DEFAULT_OMEGA_C, DEFAULT_TS, filter_by_name

PAPER_TABLE_ONE: Mapping[str, tuple[float, float]] = {
    "D1": (1.00e5, 1.98e10),
    "D2": (3.55e5, 1.48e11),
}
"""Table I as printed: (σ_d²/σ_ξ², σ_dd²/σ_ξ²) for D1 and D2 at T_s = 1 ms, ω_c = 2π·110 rad/s."""

T1_AMPLITUDE = 0.2
"""Amplitude E0 of the paper's trajectory T1 on every axis, rad."""

T1_FREQUENCIES = (0.7, 0.6, 0.5, 0.4, 0.3, 0.2)
"""Frequencies f0 of T1 per axis, Hz."""

DEFAULT_KAPPA = 2.0 * math.pi / (2**15 * 32)
"""Default position resolution κ, rad: a 15-bit motor encoder behind 32:1 gears (paper-notes)."""


@dataclass(frozen=True, eq=False)
class TrajectoryBounds:
    """Velocity and acceleration bounds of a trajectory, per axis.

    Parameters
    ----------
    name : str
        The trajectory's name (e.g. ``"T1"``).
    v_max : ndarray, shape (n,)
        Velocity bounds, rad/s.
    a_max : ndarray, shape (n,)
        Acceleration bounds, rad/s².
    description : str
        One line saying where the bounds come from.
    """

    name: str
    v_max: np.ndarray
    a_max: np.ndarray
    description: str = ""

    @classmethod
    def sinusoids(
        cls, amplitude: npt.ArrayLike, frequencies: npt.ArrayLike, *, name: str
    ) -> TrajectoryBounds:
        """Return the bounds of E0·sin(2πf0·t) per axis: v_max = E0·2πf0, a_max = E0·(2πf0)².

        Parameters
        ----------
        amplitude : array_like
            Amplitudes E0, rad, scalar or per axis.
        frequencies : array_like
            Frequencies f0 per axis, Hz.
        name : str
            The trajectory's name.

        Returns
        -------
        TrajectoryBounds
            The bounds, described as sinusoids.
        """
        omega = 2.0 * np.pi * np.asarray(frequencies, dtype=float)
        amplitude = np.broadcast_to(np.asarray(amplitude, dtype=float), omega.shape)
        shown = ", ".join(f"{f:g}" for f in np.asarray(frequencies, dtype=float))
        text = f"sinusoids, E0 = {np.max(amplitude):g} rad, f0 = [{shown}] Hz"
        return cls(name, amplitude * omega, amplitude * omega**2, text)


def paper_t1() -> TrajectoryBounds:
    """Return the bounds of the paper's trajectory T1 (E0 = 0.2 rad, f0 = 0.7 … 0.2 Hz).

    Returns
    -------
    TrajectoryBounds
        Named ``"T1"``.
    """
    return TrajectoryBounds.sinusoids(T1_AMPLITUDE, T1_FREQUENCIES, name="T1")


def check_filter_list(
    filters: Iterable[DiscreteFilter] | Mapping[str, DiscreteFilter],
) -> list[DiscreteFilter]:
    """Return the filters as a list after checking there is at least one, each named apart.

    Parameters
    ----------
    filters : iterable or mapping of DiscreteFilter
        The filters; the values of a mapping.

    Returns
    -------
    list of DiscreteFilter
        The filters in order.

    Raises
    ------
    ConfigError
        If there is no filter or two share a name.
    """
    chosen = list(filters.values() if isinstance(filters, Mapping) else filters)
    names = [filt.name for filt in chosen]
    if not chosen or len(set(names)) != len(names):
        raise ConfigError(f"filters {names}: need at least one filter, each with its own name")
    return chosen


def paper_values(filt: DiscreteFilter) -> tuple[float, float] | None:
    """Return Table I's printed gains when ``filt`` is the paper's D1 or D2, else None.

    The printed values hold for the paper's settings only, so the filter must equal (to relative
    1e-12, rounding of the constructors) the built-in scheme at T_s = 1 ms, ω_c = 2π·110 rad/s.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter.

    Returns
    -------
    tuple of float or None
        (σ_d²/σ_ξ², σ_dd²/σ_ξ²) as printed, or None.
    """
    if filt.name not in PAPER_TABLE_ONE:
        return None
    reference = filter_by_name(filt.name, ts=DEFAULT_TS, omega_c=DEFAULT_OMEGA_C)
    same = (
        len(filt.numerator) == len(reference.numerator)
        and len(filt.denominator) == len(reference.denominator)
        and math.isclose(filt.ts, reference.ts, rel_tol=1e-12)
        and np.allclose(filt.numerator, reference.numerator, rtol=1e-12, atol=0.0)
        and np.allclose(filt.denominator, reference.denominator, rtol=1e-12, atol=0.0)
    )
    return PAPER_TABLE_ONE[filt.name] if same else None


def noise_gains_frame(filters: Sequence[DiscreteFilter]) -> pd.DataFrame:
    """Return :func:`filters.noise_gain_table` with the paper's printed values (NaN elsewhere).

    Parameters
    ----------
    filters : sequence of DiscreteFilter
        The filters.

    Returns
    -------
    pandas.DataFrame
        Table I, one row per filter, with columns ``paper_velocity_gain`` and
        ``paper_acceleration_gain`` added.
    """
    frame = noise_gain_table(filters)
    printed = [paper_values(filt) or (math.nan, math.nan) for filt in filters]
    frame["paper_velocity_gain"] = [p[0] for p in printed]
    frame["paper_acceleration_gain"] = [p[1] for p in printed]
    return frame


def bounds_frame(
    filters: Sequence[DiscreteFilter],
    trajectory: TrajectoryBounds,
    *,
    kappa: float,
    k: float = 3.0,
    response: ResponseKind = "discrete",
) -> pd.DataFrame:
    """Return :func:`filters.derivative_bounds` for each filter, stacked: index (filter, axis).

    Parameters
    ----------
    filters : sequence of DiscreteFilter
        The filters.
    trajectory : TrajectoryBounds
        Velocity and acceleration bounds per axis.
    kappa : float
        Position resolution κ, rad; the noise variance is κ²/12.
    k : float, optional
        Coverage factor of the noise terms.
    response : {"discrete", "bilinear"}, optional
        The response used for A_d, A_dd.

    Returns
    -------
    pandas.DataFrame
        The columns of :meth:`filters.DerivativeBounds.to_frame`, one row per filter and axis.
    """
    variance = quantization_variance(kappa)
    frames = {
        filt.name: derivative_bounds(
            filt,
            v_max=trajectory.v_max,
            a_max=trajectory.a_max,
            noise_variance=variance,
            k=k,
            response=response,
        ).to_frame()
        for filt in filters
    }
    return pd.concat(frames, names=["filter", "axis"])


def responses_frame(responses: Sequence[FrequencyResponse]) -> pd.DataFrame:
    """Return the curves of Fig. 1 (magnitudes, unwrapped phases in degrees) in long form.

    Parameters
    ----------
    responses : sequence of FrequencyResponse
        The responses, one per filter.

    Returns
    -------
    pandas.DataFrame
        A ``filter`` column, then the columns of :meth:`filters.FrequencyResponse.to_frame`.
    """
    frames = [r.to_frame().assign(filter=r.name) for r in responses]
    frame = pd.concat(frames, ignore_index=True)
    return frame[["filter", *[c for c in frame if c != "filter"]]]


def filters_frame(filters: Sequence[DiscreteFilter]) -> pd.DataFrame:
    """Return each G(z)'s sampling time and coefficients (as text), indexed by filter name.

    Parameters
    ----------
    filters : sequence of DiscreteFilter
        The filters.

    Returns
    -------
    pandas.DataFrame
        Columns ``Ts (s)`` and the numerator and denominator coefficients.
    """

    def coefficients(values: Sequence[float]) -> str:
        return ", ".join(f"{v:.6g}" for v in values)

    return pd.DataFrame(
        {
            "Ts (s)": [f.ts for f in filters],
            "numerator b (z⁰, z⁻¹, …)": [coefficients(f.numerator) for f in filters],
            "denominator a (z⁰, z⁻¹, …)": [coefficients(f.denominator) for f in filters],
        },
        index=pd.Index([f.name for f in filters], name="filter"),
    )
