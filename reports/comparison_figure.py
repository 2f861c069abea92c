"""The head-to-head figure of the study report: per axis and detector, the median threshold,
the minimum detectable amplitude, the detection delay and the false alarms.

Plain tick labels (0.5, 1, 2, not 10⁰), a line at each axis's collision amplitude on the two
amplitude panels (a bar below it is a detector that sees that collision), and "not detected"
written where a detector missed the collision (no delay bar).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from reports.canvas import new_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

COMPARISON_PANELS = (
    ("threshold_median", "median threshold (N·m)", True),
    ("min_detectable", "minimum detectable amplitude (N·m)", True),
    ("delay_ms", "detection delay (ms)", False),
    ("alarms", "false alarms (free + collision run)", False),
)
"""Panels of the comparison figure: column, axis label, logarithmic."""


def own_setting(comparison: pd.DataFrame) -> pd.DataFrame:
    """The rows at the study's own κ and speed (``sweep`` = ``"none"``), with two columns added.

    ``delay_ms``, the delay in ms, and ``alarms``, the false alarms of both runs added up.

    Parameters
    ----------
    comparison : pandas.DataFrame
        The head-to-head table.

    Returns
    -------
    pandas.DataFrame
    """
    if "sweep" in comparison:
        comparison = comparison[comparison["sweep"] == "none"]
    return comparison.assign(
        delay_ms=1e3 * comparison["delay_s"],
        alarms=comparison["false_alarms_free"] + comparison["false_alarms"],
    )


def _plain_ticks(ax: Axes, *, log: bool) -> None:
    """Tick labels as plain numbers (``%g``): 1-2-5 steps on a logarithmic axis, whole numbers
    (counts, milliseconds) on a linear one."""
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

    plain = FuncFormatter(lambda value, _: f"{value:g}")
    if log:
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0), numticks=30))
        ax.yaxis.set_minor_formatter(NullFormatter())
    else:
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.yaxis.set_major_formatter(plain)


def _amplitude_marks(ax: Axes, amplitudes: pd.Series, half: float) -> None:
    """A short line at each axis's collision amplitude, across its group of bars."""
    for i, (axis, amplitude) in enumerate(amplitudes.items()):
        label = "collision amplitude" if i == 0 else None
        ax.hlines(amplitude, axis - half, axis + half, colors="k", linestyles="--", label=label)


def _not_detected(ax: Axes, x: float, width: float) -> None:
    """Write "not detected" upright where a delay bar is missing."""
    ax.text(
        x, 0.02, "not detected", transform=ax.get_xaxis_transform(), rotation=90,
        ha="center", va="bottom", fontsize="xx-small", color="C3",
    )  # fmt: skip


def comparison_figure(comparison: pd.DataFrame) -> Figure:
    """The head-to-head figure, at the study's own κ and speed.

    Parameters
    ----------
    comparison : pandas.DataFrame
        The head-to-head table (``axis``, ``detector``, ``amplitude`` and the panels' columns).

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure, axes = new_figure(nrows=2, ncols=2, size=(10.0, 6.8), sharex=True)
    rows = own_setting(comparison)
    detectors = list(rows["detector"].unique())  # the comparison's order, not sorted
    width = 0.8 / max(len(detectors), 1)
    amplitudes = rows.groupby("axis")["amplitude"].first()
    for ax, (column, label, log) in zip(axes.ravel(), COMPARISON_PANELS, strict=True):
        table = rows.pivot(index="axis", columns="detector", values=column)[detectors]
        for i, detector in enumerate(detectors):
            x = table.index.to_numpy(dtype=float) + (i - (len(detectors) - 1) / 2) * width
            values = table[detector].to_numpy(dtype=float)
            ax.bar(x, values, width=width, label=detector, color=f"C{i}")
            if column == "delay_ms":
                for position in x[~np.isfinite(values)]:
                    _not_detected(ax, position, width)
        if column in ("threshold_median", "min_detectable"):
            _amplitude_marks(ax, amplitudes, 0.45)
        if log:
            ax.set_yscale("log")
        _plain_ticks(ax, log=log)
        ax.set_ylabel(label)
        ax.grid(True, axis="y", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("axis")
        ax.set_xticks(amplitudes.index.to_numpy())
    handles, labels = axes[0, 1].get_legend_handles_labels()
    figure.legend(
        handles, labels, loc="outside upper center", ncols=min(len(labels), 5),
        fontsize="small", frameon=False,
    )  # fmt: skip
    return figure
