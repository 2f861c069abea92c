"""The study report's time figures: the errors against their envelopes (the paper's Figs. 3–4)
and the residual of the collision run against its thresholds (Fig. 5).

They are drawn for a reader who asks one question per figure:

- Figs. 3–4, "does the error stay inside what the workbench predicts?": the error, its own
  envelope, the Coulomb envelope added to it (which holds the spikes at velocity reversals) and
  the total threshold; the y-range follows the error and its own envelope, and what leaves it is
  clipped at the frame and marked.
- Fig. 5, "was the collision detected?": one panel per axis zoomed on its collision window (± a
  margin), with a y-range that holds the collision amplitude and the threshold there; the samples
  where |r| crosses the threshold during the collision are marked, spikes above the range are
  clipped and marked, one legend for the figure. The whole run is a second figure.

Long signals are reduced for drawing by keeping, in each bucket of samples, the smallest and the
largest value (min–max decimation, as oscilloscopes do), so that no spike is lost; the CSV and
Parquet tables keep every sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from reports.canvas import new_figure
from reports.series import Band, Panel, Span, panels_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PLOT_POINTS = 1500
"""Buckets per curve of a whole-run figure (two samples kept in each)."""

HEADROOM = 1.35
"""The y-range's top over the largest value it must show."""

_CLIP = {"marker": "^", "color": "C3", "markersize": 5, "linestyle": "none", "clip_on": False}
_CROSS = {"marker": "o", "color": "C3", "markersize": 3, "linestyle": "none"}


@dataclass(frozen=True, eq=False)
class EnvelopeSeries:
    """One configuration's actual errors and envelopes along the trajectory (Figs. 3 and 4).

    Parameters
    ----------
    label : str
        The configuration's label, e.g. ``"T1_U1_D1"``.
    error_symbol : str
        How its detector writes its errors: δτ (direct residual), δr (momentum observer).
    timepts : numpy.ndarray, shape (N,)
        The time grid, s.
    parametric_error : numpy.ndarray, shape (N, n)
        The actual parametric error δτ^p = φ δχ of (21), N·m.
    parametric_envelope : numpy.ndarray, shape (N, n)
        Half width kσ_p of its envelope, N·m.
    differentiation_error : numpy.ndarray, shape (N, n)
        The actual differentiation error δτ^d of (21), N·m.
    differentiation_envelope : numpy.ndarray, shape (N, n)
        Half width of its worst-case bound, N·m.
    coulomb_envelope : numpy.ndarray, shape (N, n)
        Half width of the Coulomb envelope (velocity reversals), N·m.
    threshold : numpy.ndarray, shape (N, n)
        The total threshold, the sum of the envelopes, N·m.
    """

    label: str
    error_symbol: str
    timepts: np.ndarray
    parametric_error: np.ndarray
    parametric_envelope: np.ndarray
    differentiation_error: np.ndarray
    differentiation_envelope: np.ndarray
    coulomb_envelope: np.ndarray
    threshold: np.ndarray


@dataclass(frozen=True, eq=False)
class CollisionSeries:
    """The residual of the collision run with its thresholds and the collision windows (Fig. 5).

    Parameters
    ----------
    label : str
        The run's label.
    timepts : numpy.ndarray, shape (N,)
        The time grid, s.
    residual : numpy.ndarray, shape (N, n)
        The residual r = τ* − τ_m (16), N·m.
    threshold : numpy.ndarray, shape (N, n)
        The adaptive threshold (the sum of the envelopes), N·m.
    static_threshold : numpy.ndarray, shape (n,)
        The best constant threshold per axis without false alarm, N·m.
    collisions : sequence of tuple of (int, float, float)
        (axis 1..n, start s, stop s) of each collision torque.
    amplitudes : numpy.ndarray, shape (n,)
        The collision torque applied on each axis, N·m.
    """

    label: str
    timepts: np.ndarray
    residual: np.ndarray
    threshold: np.ndarray
    static_threshold: np.ndarray
    collisions: Sequence[tuple[int, float, float]]
    amplitudes: np.ndarray


def minmax_indices(length: int, buckets: int = PLOT_POINTS) -> np.ndarray:
    """Bucket edges for min–max decimation: ``buckets`` equal runs of samples.

    Parameters
    ----------
    length : int
        Samples of the signal.
    buckets : int, optional
        Runs to reduce it to.

    Returns
    -------
    numpy.ndarray
        The first sample of each run (all samples when the signal is short).
    """
    if length <= 2 * buckets:
        return np.arange(length)
    return np.linspace(0, length, buckets + 1).astype(int)[:-1]


def minmax_decimate(timepts: np.ndarray, values: np.ndarray, buckets: int = PLOT_POINTS):
    """Keep, in each of ``buckets`` runs of samples, the smallest and the largest value.

    NaN samples are not compared: a run's extremes are those of its other samples, and its first
    NaN is kept beside them, so that the line shows the gap where the signal has one.

    Parameters
    ----------
    timepts : numpy.ndarray, shape (N,)
        The time grid.
    values : numpy.ndarray, shape (N,)
        One signal.
    buckets : int, optional
        Runs of samples.

    Returns
    -------
    tuple of numpy.ndarray
        Time points and values, in time order: at most two of each run, three in a run that
        holds a NaN.
    """
    starts = minmax_indices(len(values), buckets)
    if len(starts) == len(values):
        return timepts, values
    bucket = np.repeat(np.arange(len(starts)), np.diff(starts, append=len(values)))
    missing = np.isnan(values)
    with np.errstate(invalid="ignore"):  # a run of NaN alone: its extremes are NaN
        firsts = [
            _first_in_bucket(values == extreme.reduceat(values, starts)[bucket], bucket, starts)
            for extreme in (np.fmin, np.fmax)
        ]
    first_nan = _first_in_bucket(missing, bucket, starts)
    has_nan = np.logical_or.reduceat(missing, starts)
    picked = np.sort(np.column_stack([*firsts, np.where(has_nan, first_nan, firsts[0])]), axis=1)
    kept = np.ones(picked.shape, dtype=bool)
    kept[:, 1:] = picked[:, 1:] != picked[:, :-1]  # a sample picked twice is kept once
    index = picked[kept]
    return timepts[index], values[index]


def _first_in_bucket(hits: np.ndarray, bucket: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per bucket, the first sample where ``hits`` holds (its first sample where none does: a
    bucket of NaN alone, whose minimum and maximum are NaN)."""
    where = np.flatnonzero(hits)
    if not where.size:
        return starts.copy()
    wanted = np.arange(len(starts))
    found = where[np.minimum(np.searchsorted(bucket[where], wanted), where.size - 1)]
    return np.where(bucket[found] == wanted, found, starts)


def _mark_clipped(ax: Axes, timepts: np.ndarray, values: np.ndarray, top: float, label: str):
    """Clip ``values`` at ``±top`` and put a marker on the frame where they left it."""
    above = values > top
    below = values < -top
    if above.any():
        ax.plot(timepts[above], np.full(above.sum(), top), label=label, **_CLIP)
    if below.any():
        marks = dict(_CLIP, marker="v")
        ax.plot(timepts[below], np.full(below.sum(), -top), label=label, **marks)


ErrorPart = Literal["p", "d"]
"""Which error of (21) a figure shows: the parametric (Fig. 3) or the differentiation (Fig. 4)."""

Trace = tuple[np.ndarray, np.ndarray]
"""One decimated curve: its time points (s) and values."""


@dataclass(frozen=True, eq=False)
class ErrorTraces:
    """What one of Figs. 3–4 draws, min–max decimated (:func:`minmax_decimate`).

    At most ``2 * PLOT_POINTS`` points per curve whatever the run's length, so that a figure
    drawn in a worker process (:mod:`reports.rendering`) is sent kilobytes, not the run.

    Parameters
    ----------
    title : str
        The figure's title.
    symbol : str
        The error's symbol, e.g. ``"δτ^p"``.
    envelope : str
        The legend of its own envelope.
    axes : tuple of tuple of Trace
        Per axis, four curves: the error, its own envelope's half width, that plus the Coulomb
        envelope, and the total threshold.
    """

    title: str
    symbol: str
    envelope: str
    axes: tuple[tuple[Trace, Trace, Trace, Trace], ...]


def error_traces(series: EnvelopeSeries, part: ErrorPart) -> ErrorTraces:
    """The curves of Fig. 3 (``part = "p"``) or Fig. 4 (``"d"``), decimated for drawing.

    Parameters
    ----------
    series : EnvelopeSeries
        The configuration.
    part : {"p", "d"}
        The parametric or the differentiation error.

    Returns
    -------
    ErrorTraces

    Raises
    ------
    ValueError
        ``part`` is neither ``"p"`` nor ``"d"``.
    """
    if part not in ("p", "d"):
        raise ValueError(f"part must be 'p' or 'd', not {part!r}")
    errors = series.parametric_error if part == "p" else series.differentiation_error
    widths = series.parametric_envelope if part == "p" else series.differentiation_envelope
    symbol = f"{series.error_symbol}^{part}"
    t = series.timepts
    axes = tuple(
        # each signal at its own kept samples: a flat run keeps one, not two
        (
            minmax_decimate(t, errors[:, j]),
            minmax_decimate(t, widths[:, j]),
            minmax_decimate(t, widths[:, j] + series.coulomb_envelope[:, j]),
            minmax_decimate(t, series.threshold[:, j]),
        )
        for j in range(errors.shape[1])
    )
    own = "±kσ_p" if part == "p" else f"[{symbol}_min, {symbol}_max]"
    return ErrorTraces(f"{series.label}: {symbol} and its envelopes", symbol, own, axes)


def error_traces_figure(traces: ErrorTraces) -> Figure:
    """Figs. 3–4 from their decimated curves: one panel per axis, one legend under them.

    The y-range follows the error and its own envelope (their largest values survive the
    decimation, which keeps each bucket's extremes, NaN samples aside).

    Parameters
    ----------
    traces : ErrorTraces
        From :func:`error_traces`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(traces.axes)
    figure, axes = new_figure(nrows=n, size=(9.0, 0.8 + 1.7 * n), sharex=True)
    for j, (ax, curves) in enumerate(zip(axes[:, 0], traces.axes, strict=True)):
        (t, error), (t_width, width), (t_coulomb, coulomb), (t_threshold, threshold) = curves
        largest = (np.nanmax(np.abs(curve), initial=0.0) for curve in (error, width))
        top = HEADROOM * max(*map(float, largest), 1e-9)
        plus = "+ Coulomb envelope"
        ax.fill_between(t_coulomb, -coulomb, coulomb, color="C2", alpha=0.18, lw=0, label=plus)
        ax.fill_between(t_width, -width, width, color="C1", alpha=0.4, lw=0, label=traces.envelope)
        ax.plot(t_threshold, threshold, color="0.25", lw=0.7, ls="--", label="total threshold")
        ax.plot(t_threshold, -threshold, color="0.25", lw=0.7, ls="--")
        ax.plot(t, error, color="C0", lw=0.7, label=f"{traces.symbol} (actual)")
        ax.set_ylim(-top, top)
        ax.set_ylabel(f"axis {j + 1} (N·m)")
        ax.grid(True, linewidth=0.4, alpha=0.6)
    axes[-1, 0].set_xlabel("time t (s)")
    _figure_legend(figure, list(axes[:, 0]))
    figure.suptitle(traces.title)
    return figure


def _figure_legend(figure: Figure, axes: Sequence[Axes]) -> None:
    """One legend for the figure, each label once, under the panels (none on the panels)."""
    seen: dict[str, object] = {}
    for ax in axes:
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, handle)
    figure.legend(
        list(seen.values()), list(seen), loc="outside lower center", ncols=min(len(seen), 4),
        fontsize="small", frameon=False,
    )  # fmt: skip


def _window(series: CollisionSeries, axis: int) -> tuple[float, float, float, float]:
    """The axis's collision (start, stop) and the zoom's range: ± half a collision, ≥ 0.1 s."""
    start, stop = next((s, e) for a, s, e in series.collisions if a == axis)
    margin = max(0.5 * (stop - start), 0.1)
    t0, t1 = float(series.timepts[0]), float(series.timepts[-1])
    return start, stop, max(start - margin, t0), min(stop + margin, t1)


def _zoom_panel(ax: Axes, series: CollisionSeries, j: int) -> None:
    """One axis of Fig. 5 around its collision."""
    start, stop, left, right = _window(series, j + 1)
    keep = (series.timepts >= left) & (series.timepts <= right)
    t = series.timepts[keep]
    r = np.abs(series.residual[keep, j])
    threshold = series.threshold[keep, j]
    during = (t >= start) & (t < stop)
    amplitude = float(series.amplitudes[j])
    inside = during if during.any() else np.ones_like(during)
    # The range holds the amplitude and what the threshold and |r| mostly are during the
    # collision; Coulomb zones (up to 30 N·m) and spikes go off the top, marked.
    top = HEADROOM * max(
        amplitude,
        float(np.percentile(threshold[inside], 75)),
        float(np.percentile(r[inside], 95)),
    )
    ax.axvspan(start, stop, color="0.88", zorder=0, label="collision")
    ax.fill_between(t, 0.0, threshold, color="C1", alpha=0.3, lw=0, label="adaptive threshold")
    ax.axhline(amplitude, color="C2", ls=":", lw=1.2, label="collision amplitude")
    static = float(series.static_threshold[j])
    if static <= top:
        ax.axhline(static, color="C3", lw=1.0, label="static threshold")
    ax.plot(t, r, color="C0", lw=0.8, label="|r|")
    crossed = during & (r > threshold)
    ax.plot(t[crossed], np.minimum(r[crossed], top), label="|r| beyond the threshold", **_CROSS)
    _mark_clipped(ax, t, r, top, "clipped above the range")
    ax.set_xlim(left, right)
    ax.set_ylim(0.0, top)
    verdict = f"{crossed.sum()} samples beyond" if crossed.any() else "not crossed"
    above = f"; static threshold {static:.3g} N·m, above" if static > top else ""
    ax.set_title(f"axis {j + 1}: {amplitude:.3g} N·m, {verdict}{above}", fontsize="small")
    ax.set_ylabel("N·m")
    ax.grid(True, linewidth=0.4, alpha=0.6)


def collision_zoom_figure(series: CollisionSeries) -> Figure:
    """Fig. 5: per axis, |r| around its collision against the adaptive and static thresholds.

    Parameters
    ----------
    series : CollisionSeries
        The collision run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = series.residual.shape[1]
    ncols = 1 if n <= 3 else 2
    nrows = -(-n // ncols)
    figure, axes = new_figure(nrows=nrows, ncols=ncols, size=(10.0, 1.0 + 2.3 * nrows))
    for j, ax in enumerate(axes.ravel()):
        if j < n:
            _zoom_panel(ax, series, j)
        else:
            ax.set_visible(False)
    for j, ax in enumerate(axes.ravel()[:n]):
        if j + ncols >= n:  # the lowest panel of its column
            ax.set_xlabel("time t (s)")
    _figure_legend(figure, list(axes.ravel()[:n]))
    figure.suptitle(f"{series.label}: |r| at each collision (Fig. 5)")
    return figure


def collision_run_figure(series: CollisionSeries) -> Figure:
    """The whole collision run: |r| against the adaptive and the static thresholds, per axis.

    Parameters
    ----------
    series : CollisionSeries
        The collision run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    starts = minmax_indices(len(series.timepts))
    stride = slice(None) if len(starts) == len(series.timepts) else starts
    timepts = series.timepts[stride]
    panels = []
    for j in range(series.residual.shape[1]):
        peaks = np.abs(series.residual[:, j])
        if len(starts) < len(series.timepts):
            peaks = np.maximum.reduceat(peaks, starts)
            threshold = np.maximum.reduceat(series.threshold[:, j], starts)
        else:
            threshold = series.threshold[:, j]
        spans = [Span(s, e, "collision") for a, s, e in series.collisions if a == j + 1]
        panels.append(
            Panel(
                {
                    "|r|": peaks,
                    "static threshold": np.full(len(timepts), series.static_threshold[j]),
                },
                ylabel=f"axis {j + 1} (N·m)",
                bands=[Band(0.0, threshold, label="below the adaptive threshold")],
                spans=spans,
            )
        )
    figure = panels_figure(
        timepts, panels, title=f"{series.label}: residual over the whole run (peaks kept)"
    )
    _figure_legend(figure, figure.axes)
    return figure
