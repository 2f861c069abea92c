"""The study report: what ``workbench run`` leaves for a reader (paper Figs. 1, 3, 4, 5).

It renders tables and arrays it is given — it knows nothing of how they were computed:

- the differentiation part: Fig. 1 and Table I of the filters used (:mod:`reports.filters_report`);
- the identification part, when an estimate was used: its parameter table;
- the uncertainty part: per configuration and axis, δτ^p and δτ^d with their envelopes along the
  trajectory (Figs. 3 and 4) and the summary table;
- the detection part: the residual of the collision run with the threshold and the collisions
  (Fig. 5), the verdicts, the adaptive-versus-static comparison, the Monte Carlo coverage;
- the configuration, the seed and the versions that produced it.

Every figure is also written as ``figures/*.png`` and ``*.svg`` and every table as
``tables/*.csv``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from filters import DiscreteFilter, frequency_response
from reports.canvas import new_figure, save_figure
from reports.figures import bode_figure
from reports.files import write_table_csv
from reports.filters_report import add_bode_section, add_gains_section
from reports.filters_tables import noise_gains_frame
from reports.html import HtmlDocument, Section, write_html
from reports.identification_report import add_identification_section
from reports.provenance import add_provenance
from reports.series import Band, Panel, Span, panels_figure

PLOT_POINTS = 1500
"""Samples per curve in the time figures (the CSV/Parquet tables keep every sample)."""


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
    """

    label: str
    error_symbol: str
    timepts: np.ndarray
    parametric_error: np.ndarray
    parametric_envelope: np.ndarray
    differentiation_error: np.ndarray
    differentiation_envelope: np.ndarray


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
    """

    label: str
    timepts: np.ndarray
    residual: np.ndarray
    threshold: np.ndarray
    static_threshold: np.ndarray
    collisions: Sequence[tuple[int, float, float]]


def _every(timepts: np.ndarray) -> slice:
    return slice(None, None, max(1, len(timepts) // PLOT_POINTS))


def _error_figure(series: EnvelopeSeries, part: str):
    errors = series.parametric_error if part == "p" else series.differentiation_error
    widths = series.parametric_envelope if part == "p" else series.differentiation_envelope
    symbol = f"{series.error_symbol}^{part}"
    band = "±kσ_p" if part == "p" else f"[{symbol}_min, {symbol}_max]"
    pick = _every(series.timepts)
    panels = [
        Panel(
            {f"{symbol} (actual)": errors[pick, j]},
            ylabel=f"axis {j + 1} (N·m)",
            bands=[Band.symmetric(widths[pick, j], label=band)],
        )
        for j in range(errors.shape[1])
    ]
    title = f"{series.label}: {symbol} and its envelope"
    return panels_figure(series.timepts[pick], panels, title=title)


def _collision_figure(series: CollisionSeries):
    pick = _every(series.timepts)
    panels = []
    for j in range(series.residual.shape[1]):
        spans = [
            Span(start, stop, "collision")
            for axis, start, stop in series.collisions
            if axis == j + 1
        ]
        panels.append(
            Panel(
                {
                    "|r|": np.abs(series.residual[pick, j]),
                    "static threshold": np.full(
                        len(series.timepts[pick]), series.static_threshold[j]
                    ),
                },
                ylabel=f"axis {j + 1} (N·m)",
                bands=[Band(0.0, series.threshold[pick, j], label="below the adaptive threshold")],
                spans=spans,
            )
        )
    return panels_figure(series.timepts[pick], panels, title=f"{series.label}: residual (Fig. 5)")


def _differentiation_part(document: HtmlDocument, folder: Path, filters, omega_c: float):
    responses = [frequency_response(filt) for filt in filters]
    bode = save_figure(bode_figure(responses, omega_c=omega_c), folder, "bode")
    add_bode_section(document, bode.png, filters, omega_c=omega_c)
    gains = noise_gains_frame(filters)
    write_table_csv(gains, folder, "noise_gains")
    add_gains_section(document, gains)


def _uncertainty_part(section: Section, folder: Path, summary, series_list) -> None:
    section.paragraph(
        "For each configuration [T, U, D] and axis: the actual parametric error δτ^p = φ δχ and "
        "differentiation error δτ^d of (21) (in simulation the truth is known) against the "
        "±kσ_p envelope and the worst case [δτ^d_min, δτ^d_max] (Figs. 3 and 4 of the paper). "
        "The summary gives the maxima, ε = |(20) − (21)| and the samples where an actual error "
        "left its envelope; parametric_dominant_fraction says where the parametric part is the "
        "larger one. Rows and figures labelled observer-K… are the generalized-momentum "
        "observer's errors δr^p = Φ_O δχ and δr^d against its own envelopes, on the same data; "
        "its eps_max is its discretization error, which also holds the plant's Coulomb friction "
        "jumping within a step at velocity reversals, so it is not the ε of (20)–(21)."
    )
    section.table(summary, caption="Summary per configuration and axis (tables/summary.csv)")
    for series in series_list:
        for part in ("p", "d"):
            name = f"errors_{series.label}_{part}"
            saved = save_figure(_error_figure(series, part), folder, name)
            section.figure(
                saved.png,
                caption=f"{series.label}, {series.error_symbol}^{part} and its envelope "
                f"(figures/{name}.png)",
            )


def _detection_part(section: Section, folder: Path, collision, coverage, series) -> None:
    section.paragraph(
        "The collision scenario: an external torque on each axis in turn. The adaptive threshold "
        "is the sum of the envelopes; the static one is the best constant per axis without false "
        "alarm on the collision-free run. min_detectable is the threshold at the collision "
        "(median over its window): the smallest amplitude the detector can see without false "
        "alarms."
    )
    if series is not None:
        saved = save_figure(_collision_figure(series), folder, "residual_collision", svg=True)
        section.figure(
            saved.png,
            caption="Fig. 5: |residual| against the adaptive and static thresholds, "
            "collisions shaded (figures/residual_collision.png)",
        )
    section.table(collision, caption="Verdicts per collision (tables/collision.csv)")
    section.paragraph(
        "Monte Carlo coverage: with χ* and Σ fixed, the truth is drawn as χ = χ* − δχ, "
        "δχ ~ N(0, Σ); the fraction of samples where δτ^p leaves ±kσ_p is shown beside the "
        "nominal P(|Z| > k), for the online envelope (at the estimated states) and at the true "
        "states; the differentiation bound's rate is that of the run. A bound that does not hold "
        "is reported as measured."
    )
    section.table(coverage, caption="Coverage of the envelopes (tables/coverage.csv)")


COMPARISON_PANELS = (
    ("threshold_median", "median threshold (N·m)", True),
    ("min_detectable", "minimum detectable amplitude (N·m)", True),
    ("delay_ms", "detection delay (ms)", False),
    ("alarms", "false alarms (free + collision run)", False),
)
"""Panels of the comparison figure: column, axis label, logarithmic."""


def _own_setting(comparison: pd.DataFrame) -> pd.DataFrame:
    """The rows at the study's own κ and speed (``sweep`` = ``"none"``)."""
    if "sweep" in comparison:
        comparison = comparison[comparison["sweep"] == "none"]
    return comparison.assign(
        delay_ms=1e3 * comparison["delay_s"],
        alarms=comparison["false_alarms_free"] + comparison["false_alarms"],
    )


def _comparison_figure(comparison: pd.DataFrame):
    figure, axes = new_figure(nrows=2, ncols=2, size=(10.0, 6.5), sharex=True)
    rows = _own_setting(comparison)
    for ax, (column, label, log) in zip(axes.ravel(), COMPARISON_PANELS, strict=True):
        table = rows.pivot(index="axis", columns="detector", values=column)
        table = table[list(rows["detector"].unique())]  # the comparison's order, not sorted
        width = 0.8 / max(len(table.columns), 1)
        for i, detector in enumerate(table.columns):
            offset = (i - (len(table.columns) - 1) / 2) * width
            ax.bar(table.index + offset, table[detector], width=width, label=detector)
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("axis")
    axes[0, 0].legend(fontsize="small", ncols=2)
    return figure


def _comparison_part(section: Section, folder: Path, comparison: pd.DataFrame) -> None:
    section.paragraph(
        "The same co-simulated data and χ* through the direct residual (16) with each "
        "differentiation filter and through the generalized-momentum observer (De Luca et al. "
        "2006) with each gain K_O, each bounded the same way: threshold, minimum detectable "
        "amplitude, measured detection delay beside the lag's prediction t_d = −ln(1 − h/F)/K_O, "
        "false alarms on the collision-free and the collision runs; repeated at further "
        "encoder resolutions κ and trajectory speeds (columns kappa, speed and sweep; the figure "
        "shows the study's own κ and speed, sweep = none; a missing delay bar is a collision not "
        "detected). Verdicts rank, per axis, only the detectors without false alarms there."
    )
    write_table_csv(comparison, folder, "comparison")
    saved = save_figure(_comparison_figure(comparison), folder, "comparison")
    section.figure(
        saved.png,
        caption="Threshold, minimum detectable amplitude, detection delay and false alarms per "
        "axis and detector (figures/comparison.png)",
    )
    section.table(comparison, caption="Detectors head to head (tables/comparison.csv)")


def build_study_report(
    out_dir: str | Path,
    *,
    summary: pd.DataFrame,
    collision: pd.DataFrame,
    coverage: pd.DataFrame,
    findings: Sequence[str],
    envelope_series: Sequence[EnvelopeSeries],
    collision_series: CollisionSeries | None,
    filters: Sequence[DiscreteFilter],
    omega_c: float,
    estimate: pd.DataFrame | None = None,
    comparison: pd.DataFrame | None = None,
    config_text: str | None = None,
    seed: int | None = None,
    settings: Mapping[str, object] | None = None,
    versions: Mapping[str, str] | None = None,
    verdicts: pd.DataFrame | None = None,
    verdict_context: str = "",
    verdict_note: str | None = None,
    verdict_legend: str = "",
) -> Path:
    """Write the study report ``out_dir/report.html`` with its figures and tables.

    The verdict table, when given, opens the report: the answer before the analysis.

    Parameters
    ----------
    out_dir : str or Path
        The report folder, created if needed.
    summary : pandas.DataFrame
        Errors and envelopes per configuration and axis (``tables/summary.csv``).
    collision : pandas.DataFrame
        Verdicts per collision (``tables/collision.csv``).
    coverage : pandas.DataFrame
        Monte Carlo coverage of the envelopes (``tables/coverage.csv``).
    findings : sequence of str
        One sentence per finding, listed first.
    envelope_series : sequence of EnvelopeSeries
        The configurations whose errors are drawn (Figs. 3 and 4).
    collision_series : CollisionSeries or None
        The collision run drawn as Fig. 5; None for no figure.
    filters : sequence of DiscreteFilter
        The differentiation filters of the study (Fig. 1, Table I).
    omega_c : float
        The cut-off pulsation of D2 marked on Fig. 1, rad/s.
    estimate : pandas.DataFrame, optional
        The parameter table of the estimate used, when one was.
    comparison : pandas.DataFrame, optional
        Direct residual versus momentum observer per axis and detector.
    config_text : str, optional
        The configuration, shown verbatim (escaped).
    seed : int, optional
        The study's random seed.
    settings : mapping, optional
        Further named settings for the provenance block.
    versions : mapping, optional
        Package versions for the provenance block; installed versions by default.
    verdicts : pandas.DataFrame, optional
        One row per axis, a column group per detector (two-level columns), as text.
    verdict_context : str
        The sentence naming what the verdict rows describe.
    verdict_note : str, optional
        A warning shown beside the verdicts.
    verdict_legend : str
        The verdict table's headings spelled out.

    Returns
    -------
    Path
        ``out_dir/report.html``.
    """
    folder = Path(out_dir)
    for name, frame in (
        ("summary", summary),
        ("collision", collision),
        ("coverage", coverage),
        ("findings", pd.DataFrame({"finding": list(findings)})),
    ):
        write_table_csv(frame, folder, name)
    document = HtmlDocument(
        "Uncertainty-induced errors of collision detection: study report",
        lead="Residual r = τ* − τ_m of the inverse dynamic model (16), its parametric and "
        "differentiation errors (21) bounded along the trajectory, and the collisions it can "
        "detect without false alarms.",
    )
    if verdicts is not None:
        part = document.section("Verdicts")
        if verdict_note:
            part.paragraph(verdict_note, note=True)
        part.table(verdicts, caption="Per axis, each detector on the collision scenario")
        part.paragraph(verdict_context).paragraph(verdict_legend)
    document.section("Findings").items(list(findings))
    _differentiation_part(document, folder, list(filters), omega_c)
    if estimate is not None:
        add_identification_section(document, folder, estimate, {"parameters": len(estimate)})
    _uncertainty_part(
        document.section("Uncertainty-induced errors"), folder, summary, envelope_series
    )
    _detection_part(document.section("Detection"), folder, collision, coverage, collision_series)
    if comparison is not None:
        _comparison_part(
            document.section("Direct residual versus momentum observer"), folder, comparison
        )
    add_provenance(
        document, config_text=config_text, seed=seed, settings=settings, versions=versions
    )
    return write_html(document, folder / "report.html")
