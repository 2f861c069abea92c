"""Figures of the reports, drawn with matplotlib's object API (no pyplot, no global state).

Every figure is a :class:`matplotlib.figure.Figure` on an Agg canvas, so it renders headless and
never touches pyplot's figure registry. matplotlib is imported when a figure is built, not when
this module is imported.

- :func:`bode_figure`: the paper's Fig. 1, magnitude and phase of s, H(jω) and G(e^{jωT_s}).
- :func:`time_series_figure`, :func:`panels_figure`: signals along a trajectory with shaded
  envelope bands and marked time spans (the paper's Fig. 3-5 style).
- :func:`save_figure`: PNG and SVG under ``DIR/figures/``, written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np

from filters.errors import DimensionError
from filters.frequency import FrequencyResponse
from reports.canvas import SavedFigure, figure_bytes, new_figure, save_figure
from reports.series import Band, Panel, Span, panels_figure, time_series_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "Band",
    "MagnitudeScale",
    "Panel",
    "SavedFigure",
    "Span",
    "bode_figure",
    "figure_bytes",
    "new_figure",
    "panels_figure",
    "save_figure",
    "time_series_figure",
]

MagnitudeScale = Literal["dB", "ratio"]
"""Magnitude axis of a Bode plot: 20·log10|·| in dB, or the plain ratio on a log axis."""

_EXACT_COLOR = "black"


def _magnitude(values: np.ndarray, scale: MagnitudeScale) -> np.ndarray:
    magnitude = np.maximum(np.abs(values), np.finfo(float).tiny)
    return 20.0 * np.log10(magnitude) if scale == "dB" else magnitude


def _phase_deg(values: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.angle(values)))


def bode_figure(
    responses: Sequence[FrequencyResponse],
    *,
    omega_c: float | None = None,
    discrete: bool = True,
    scale: MagnitudeScale = "dB",
    title: str | None = None,
) -> Figure:
    """Return the paper's Fig. 1: magnitude and phase of s, of each H(jω) and optionally G.

    The exact derivative s = jω is drawn once (from the first response), each filter's bilinear
    equivalent H(jω) as a solid line and, with ``discrete``, its exact discrete response
    G(e^{jωT_s}) dashed in the same colour. Frequencies are pulsations on a log axis, with the
    Nyquist pulsation π/T_s and ``omega_c`` marked.

    Parameters
    ----------
    responses : sequence of FrequencyResponse
        One per filter (see :func:`filters.frequency_response`).
    omega_c : float, optional
        A cut-off pulsation to mark, rad/s (the paper's ω_c = 2π·110 rad/s).
    discrete : bool, optional
        Also draw G(e^{jωT_s}).
    scale : {"dB", "ratio"}, optional
        Magnitude in dB, or the plain ratio |·| in 1/s on a log axis.
    title : str, optional
        The figure's title.

    Returns
    -------
    Figure

    Raises
    ------
    DimensionError
        If ``responses`` is empty.
    """
    if not responses:
        raise DimensionError("bode_figure needs at least one frequency response")
    figure, axes = new_figure(nrows=2, size=(8.0, 6.5), sharex=True)
    magnitude_axes, phase_axes = axes[0, 0], axes[1, 0]
    first = responses[0]
    exact = {"color": _EXACT_COLOR, "linewidth": 1.6, "label": "$s$, exact derivative"}
    magnitude_axes.plot(first.omega, _magnitude(first.exact, scale), **exact)
    phase_axes.plot(first.omega, _phase_deg(first.exact), **exact)
    colors = [f"C{i}" for i in range(len(responses))]
    for response, color in zip(responses, colors, strict=True):
        _plot_response(magnitude_axes, phase_axes, response, color, scale, discrete=discrete)
    _mark_pulsations(magnitude_axes, phase_axes, responses, omega_c)
    magnitude_axes.set_xscale("log")
    lowest = min(float(r.omega.min()) for r in responses)
    highest = max(float(r.omega.max()) for r in responses)
    magnitude_axes.set_xlim(lowest, highest * 1.05)
    if scale == "ratio":
        magnitude_axes.set_yscale("log")
    magnitude_axes.set_ylabel("magnitude (dB re 1/s)" if scale == "dB" else "magnitude (1/s)")
    phase_axes.set_ylabel("phase (deg)")
    phase_axes.set_xlabel(r"pulsation $\omega$ (rad/s)")
    for ax in (magnitude_axes, phase_axes):
        ax.grid(True, which="both", linewidth=0.4, alpha=0.6)
    magnitude_axes.legend(loc="upper left", fontsize="small")
    if title:
        figure.suptitle(title)
    return figure


def _plot_response(
    magnitude_axes: Axes,
    phase_axes: Axes,
    response: FrequencyResponse,
    color: str,
    scale: MagnitudeScale,
    *,
    discrete: bool,
) -> None:
    name = response.name.replace("$", r"\$")
    curves = [(response.continuous, "-", rf"{name}: $H(j\omega)$, bilinear")]
    if discrete:
        curves.append((response.discrete, "--", rf"{name}: $G(e^{{j\omega T_s}})$, discrete"))
    for values, style, label in curves:
        magnitude_axes.plot(
            response.omega, _magnitude(values, scale), style, color=color, label=label
        )
        phase_axes.plot(response.omega, _phase_deg(values), style, color=color)


def _mark_pulsations(
    magnitude_axes: Axes,
    phase_axes: Axes,
    responses: Sequence[FrequencyResponse],
    omega_c: float | None,
) -> None:
    marks = {
        rf"$\pi/T_s$ = {np.pi / r.ts:.4g} rad/s (Nyquist)": (np.pi / r.ts, ":") for r in responses
    }
    if omega_c is not None:
        marks[rf"$\omega_c$ = {omega_c:.4g} rad/s ({omega_c / (2 * np.pi):.4g} Hz)"] = (
            omega_c,
            "-.",
        )
    for text, (omega, style) in marks.items():
        magnitude_axes.axvline(omega, color="0.35", linestyle=style, linewidth=0.9, label=text)
        phase_axes.axvline(omega, color="0.35", linestyle=style, linewidth=0.9)
