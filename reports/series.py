"""Signals along a time grid with shaded envelope bands (the paper's Fig. 3-5 style).

Example (one axis, an error and its ±3σ_p envelope, a collision window)::

    figure = time_series_figure(
        t,
        {"δτ^p": dtau_p},
        ylabel="torque (N·m)",
        bands=[Band.symmetric(3 * sigma_p, label="±3σ_p")],
        spans=[Span(2.0, 2.5, "collision")],
    )

Several axes stacked on one time axis: :func:`panels_figure` with one :class:`Panel` each.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from filters.errors import DimensionError
from reports.canvas import new_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


@dataclass(frozen=True, eq=False)
class Band:
    """A shaded band between two curves, e.g. an envelope [−3σ_p, 3σ_p] along the trajectory.

    Parameters
    ----------
    lower, upper : array_like
        The band's edges, one value per time point (or scalars).
    label : str
        The legend's text.
    color : str, optional
        A matplotlib colour; the next cycle colour by default.
    """

    lower: npt.ArrayLike
    upper: npt.ArrayLike
    label: str
    color: str | None = None

    @classmethod
    def symmetric(cls, half_width: npt.ArrayLike, *, label: str, color: str | None = None) -> Band:
        """Return the band ±``half_width`` around zero.

        Parameters
        ----------
        half_width : array_like
            Half widths (their absolute values), one per time point or a scalar.
        label : str
            The legend's text.
        color : str, optional
            A matplotlib colour; the next cycle colour by default.

        Returns
        -------
        Band
            The band [−|half_width|, |half_width|].
        """
        width = np.abs(np.asarray(half_width, dtype=float))
        return cls(-width, width, label, color)


@dataclass(frozen=True)
class Span:
    """A marked time interval, e.g. when a collision torque acts.

    Parameters
    ----------
    start, stop : float
        The interval's ends in seconds.
    label : str
        The legend's text.
    """

    start: float
    stop: float
    label: str


@dataclass(frozen=True, eq=False)
class Panel:
    """One axes of signals along a time grid, with bands and spans.

    Parameters
    ----------
    series : mapping of str to array_like
        Legend label → values, one per time point.
    ylabel : str
        The y axis' label with its unit, e.g. ``"δτ^p (N·m)"``.
    bands : sequence of Band, optional
        Shaded bands, drawn under the series.
    spans : sequence of Span, optional
        Marked time intervals.
    title : str, optional
        The axes' title (e.g. ``"axis 1"``).
    """

    series: Mapping[str, npt.ArrayLike]
    ylabel: str
    bands: Sequence[Band] = ()
    spans: Sequence[Span] = ()
    title: str | None = None


def _values_on(timepts: np.ndarray, values: npt.ArrayLike, *, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim == 0:
        return np.full(timepts.shape, float(array))
    if array.shape != timepts.shape:
        raise DimensionError(
            f"{what} has shape {array.shape}: expected one value per time point {timepts.shape}"
        )
    return array


_SERIES_COLORS = ("C0", "C3", "C4", "C7", "C8", "C9")
_BAND_COLORS = ("C1", "C2", "C5", "C6")
"""Bands and series draw from separate colours, so a signal never hides in its own envelope."""


def _draw_panel(ax: Axes, timepts: np.ndarray, panel: Panel) -> None:
    for span in panel.spans:
        ax.axvspan(span.start, span.stop, color="0.85", zorder=0, label=span.label)
    for i, band in enumerate(panel.bands):
        lower = _values_on(timepts, band.lower, what=f"band {band.label!r} lower")
        upper = _values_on(timepts, band.upper, what=f"band {band.label!r} upper")
        color = band.color or _BAND_COLORS[i % len(_BAND_COLORS)]
        ax.fill_between(
            timepts, lower, upper, alpha=0.3, linewidth=0, color=color, label=band.label
        )
    for i, (label, values) in enumerate(panel.series.items()):
        data = _values_on(timepts, values, what=f"series {label!r}")
        ax.plot(timepts, data, color=_SERIES_COLORS[i % len(_SERIES_COLORS)], label=label)
    ax.set_ylabel(panel.ylabel)
    if panel.title:
        ax.set_title(panel.title, fontsize="medium")
    ax.grid(True, linewidth=0.4, alpha=0.6)
    ax.legend(loc="upper right", fontsize="x-small")


def panels_figure(
    timepts: npt.ArrayLike,
    panels: Sequence[Panel],
    *,
    title: str | None = None,
    xlabel: str = "time t (s)",
    width: float = 8.0,
    panel_height: float = 2.4,
) -> Figure:
    """Return a figure of stacked panels sharing the time axis (e.g. one per robot axis).

    Parameters
    ----------
    timepts : array_like, shape (m,)
        The time grid in seconds.
    panels : sequence of Panel
        Top to bottom.
    title : str, optional
        The figure's title.
    xlabel : str, optional
        The time axis' label.
    width, panel_height : float, optional
        Figure width and height per panel, inches.

    Returns
    -------
    Figure

    Raises
    ------
    DimensionError
        If there is no panel, or a series or band does not have one value per time point.
    """
    grid = np.asarray(timepts, dtype=float)
    if grid.ndim != 1 or not panels:
        raise DimensionError(
            f"panels_figure needs a 1-D time grid and at least one panel; got timepts of "
            f"shape {grid.shape} and {len(panels)} panels"
        )
    figure, axes = new_figure(
        nrows=len(panels), size=(width, 1.0 + panel_height * len(panels)), sharex=True
    )
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        _draw_panel(ax, grid, panel)
    axes[-1, 0].set_xlabel(xlabel)
    if title:
        figure.suptitle(title)
    return figure


def time_series_figure(
    timepts: npt.ArrayLike,
    series: Mapping[str, npt.ArrayLike],
    *,
    title: str | None = None,
    ylabel: str,
    bands: Sequence[Band] = (),
    spans: Sequence[Span] = (),
    xlabel: str = "time t (s)",
) -> Figure:
    """Return one panel of signals along ``timepts`` with shaded bands (see :func:`panels_figure`).

    Example: ``time_series_figure(t, {"δτ^p": dtau}, ylabel="torque (N·m)",
    bands=[Band.symmetric(3 * sigma_p, label="±3σ_p")])``.

    Parameters
    ----------
    timepts : array_like, shape (m,)
        The time grid in seconds.
    series : mapping of str to array_like
        Legend label → values, one per time point.
    title : str, optional
        The figure's title.
    ylabel : str
        The y axis' label with its unit.
    bands : sequence of Band, optional
        Shaded bands, drawn under the series.
    spans : sequence of Span, optional
        Marked time intervals.
    xlabel : str, optional
        The time axis' label.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, on an Agg canvas.

    Raises
    ------
    DimensionError
        If a series or band does not have one value per time point.
    """
    panel = Panel(series=series, ylabel=ylabel, bands=bands, spans=spans)
    return panels_figure(timepts, [panel], title=title, xlabel=xlabel, panel_height=3.5)
