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
from pathlib import Path

import pandas as pd

from filters import DiscreteFilter, frequency_response
from reports.canvas import save_figure
from reports.comparison_figure import comparison_figure
from reports.figures import bode_figure
from reports.files import write_table_csv
from reports.filters_report import add_bode_section, add_gains_section
from reports.filters_tables import noise_gains_frame
from reports.html import HtmlDocument, Section, write_html
from reports.identification_report import add_identification_section
from reports.provenance import add_provenance
from reports.study_figures import (
    CollisionSeries,
    EnvelopeSeries,
    collision_run_figure,
    collision_zoom_figure,
    error_figure,
)

__all__ = ["CollisionSeries", "EnvelopeSeries", "build_study_report"]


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
            saved = save_figure(error_figure(series, part), folder, name)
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
        saved = save_figure(collision_zoom_figure(series), folder, "residual_collision")
        section.figure(
            saved.png,
            caption="Fig. 5: per axis, |r| around its collision (shaded) against the adaptive "
            "threshold, the collision amplitude and the static threshold; dots mark the samples "
            "beyond the threshold during the collision, triangles the spikes above the range "
            "(figures/residual_collision.png)",
        )
        whole = save_figure(collision_run_figure(series), folder, "residual_collision_run")
        section.figure(
            whole.png,
            caption="The whole collision run: the peak |r| of every 1500th of the run against "
            "the adaptive and the static thresholds (figures/residual_collision_run.png)",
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
    saved = save_figure(comparison_figure(comparison), folder, "comparison")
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
