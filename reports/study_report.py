"""The study report: what ``workbench run`` leaves for a reader (paper Figs. 1, 3, 4, 5).

It renders tables and arrays it is given — it knows nothing of how they were computed:

- the differentiation part: Fig. 1 and Table I of the filters used (:mod:`reports.filters_report`);
- the identification part, when an estimate was used: its parameter table;
- the uncertainty part: per configuration and axis, δτ^p and δτ^d with their envelopes along the
  trajectory (Figs. 3 and 4) and the summary table;
- the detection part: the residual of the collision run with the threshold and the collisions
  (Fig. 5), the verdicts, the adaptive-versus-static comparison, the Monte Carlo coverage;
- with ``[study] detector_fmu``: that FMU's outputs in the collision run's loop against the
  study's residual, per axis;
- the configuration, the seed and the versions that produced it.

Every figure is also written as ``figures/*.png`` (and ``*.svg`` for Figs. 1 and 5 and the
comparison: the time series' SVGs would be about 1 MB each). The study's own tables are written
once, by the study, into ``tables/`` (CSV at full precision); the report writes only the tables
it computes itself (Table I's noise gains, the estimate).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import pandas as pd

from filters import DiscreteFilter, frequency_response
from reports.canvas import SavedFigure, write_figure_files
from reports.comparison_figure import comparison_figure
from reports.figures import bode_figure
from reports.files import write_table_csv
from reports.filters_report import add_bode_section, add_gains_section
from reports.filters_tables import noise_gains_frame
from reports.html import HtmlDocument, Section, write_html
from reports.identification_report import add_identification_section
from reports.provenance import add_provenance
from reports.rendering import FigureJob, drawn_figures
from reports.study_figures import (
    CollisionSeries,
    EnvelopeSeries,
    collision_run_figure,
    collision_zoom_figure,
    error_traces,
    error_traces_figure,
)

__all__ = ["CollisionSeries", "EnvelopeSeries", "build_study_report"]

Progress = Callable[[str, int, int], None]

PAPER_REFERENCE = (
    'N. Briquet-Kerestedjian, M. Makarov, M. Grossard and P. Rodriguez-Ayerbe, "Quantifying '
    'the Uncertainties-Induced Errors in Robot Impact Detection Methods", IECON 2016, 42nd '
    "Annual Conference of the IEEE Industrial Electronics Society, Florence, 2016"
)
"""The paper whose equations (1)…(25) the report cites."""


class _Figures:
    """The report's figures, drawn before its page is made (:func:`drawn_figures`), each
    written to ``folder/figures/`` as soon as it is drawn and reported to ``progress``."""

    def __init__(self, folder: Path, progress: Progress | None, jobs: list[FigureJob]):
        self.folder, self.progress, self.jobs = folder, progress, jobs
        self.total, self.done = len(jobs) + 1, 0  # and the page
        self.saved: dict[str, SavedFigure] = {}

    def draw(self, workers: int) -> None:
        drawn_figures(self.jobs, workers=workers, done=self.write)

    def write(self, index: int, files: tuple[bytes, bytes | None]) -> None:
        name = self.jobs[index].name
        self.saved[name] = write_figure_files(self.folder, name, *files)
        self.tick(f"report: figure {name}")

    def __getitem__(self, name: str) -> SavedFigure:
        return self.saved[name]

    def tick(self, stage: str) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(stage, self.done, self.total)


def _figure_jobs(
    filters: Sequence[DiscreteFilter],
    omega_c: float,
    envelope_series: Sequence[EnvelopeSeries],
    collision_series: CollisionSeries | None,
    comparison: pd.DataFrame | None,
) -> list[FigureJob]:
    """The report's figures in the page's order (the SVG only where it stays small)."""
    responses = [frequency_response(filt) for filt in filters]
    jobs = [FigureJob("bode", functools.partial(bode_figure, omega_c=omega_c), (responses,))]
    for series in envelope_series:
        jobs += [
            FigureJob(
                f"errors_{series.label}_{part}",
                error_traces_figure,
                (error_traces(series, part),),  # decimated: what a worker is sent stays small
                svg=False,
            )
            for part in ("p", "d")
        ]
    if collision_series is not None:
        jobs += [
            FigureJob("residual_collision", collision_zoom_figure, (collision_series,)),
            FigureJob(
                "residual_collision_run", collision_run_figure, (collision_series,), svg=False
            ),
        ]
    if comparison is not None:
        jobs.append(FigureJob("comparison", comparison_figure, (comparison,)))
    return jobs


def _differentiation_part(document: HtmlDocument, figures: _Figures, filters, omega_c: float):
    add_bode_section(document, figures["bode"].png, filters, omega_c=omega_c)
    gains = noise_gains_frame(filters)
    write_table_csv(gains, figures.folder, "noise_gains")
    add_gains_section(document, gains)


def _uncertainty_part(section: Section, figures: _Figures, summary, series_list) -> None:
    section.paragraph(
        "For each configuration [T, U, D] and axis: the actual parametric error δτ^p = φ δχ and "
        "differentiation error δτ^d of (21) (in simulation the truth is known) against the "
        "±kσ_p envelope and the worst case [δτ^d_min, δτ^d_max] (Figs. 3 and 4 of the paper). "
        "The green band adds the Coulomb envelope (k σ_Fs, and 4|F_s*| near velocity reversals, "
        "where the friction's flip or a stop makes the spikes that the smooth-trajectory bounds "
        "cannot hold) and the dashed line is the total threshold; the y-range follows the error "
        "and its own envelope, so the Coulomb band and the threshold may leave it. "
        "The summary gives the maxima, ε = |(20) − (21)| and the samples where an actual error "
        "left its envelope; parametric_dominant_fraction says where the parametric part is the "
        "larger one. Rows and figures labelled observer-K… are the generalized-momentum "
        "observer's errors δr^p = Φ_O δχ and δr^d against its own envelopes, on the same data; "
        "its eps_max is its discretization error, which also holds the plant's Coulomb friction "
        "jumping within a step at velocity reversals, so it is not the ε of (20)–(21). Rows "
        "and figures labelled kalman-… are the Kalman detector's estimate of τ_ext: its "
        "parametric error against k σ_p and, as its differentiation part, the effect of the "
        "velocity estimate in the model against the filter's band k σ_τ̂ plus that effect's "
        "bound; its eps_max is the filter's own error with the true model."
    )
    section.table(
        summary, caption="Summary per configuration and axis (tables/summary.csv)", per="detector"
    )
    for series in series_list:
        for part in ("p", "d"):
            name = f"errors_{series.label}_{part}"
            saved = figures[name]
            section.figure(
                saved.png,
                caption=f"{series.label}, {series.error_symbol}^{part} and its envelope "
                f"(figures/{name}.png)",
            )


def _detection_part(section: Section, figures: _Figures, collision, coverage, series) -> None:
    section.paragraph(
        "The collision scenario: an external torque on each axis in turn. The adaptive threshold "
        "is the sum of the envelopes; the static one is the best constant per axis without false "
        "alarm on the collision-free run. min_detectable is the threshold at the collision "
        "(median over its window): the smallest amplitude the detector can see without false "
        "alarms."
    )
    if series is not None:
        saved = figures["residual_collision"]
        section.figure(
            saved.png,
            caption="Fig. 5: per axis, |r| around its collision (shaded) against the adaptive "
            "threshold, the collision amplitude and the static threshold; dots mark the samples "
            "beyond the threshold during the collision, triangles the spikes above the range "
            "(figures/residual_collision.png)",
        )
        whole = figures["residual_collision_run"]
        section.figure(
            whole.png,
            caption="The whole collision run: the peak |r| of every 1500th of the run against "
            "the adaptive and the static thresholds (figures/residual_collision_run.png)",
        )
    section.table(
        collision, caption="Verdicts per collision (tables/collision.csv)", per="detector"
    )
    section.paragraph(
        "Monte Carlo coverage: with χ* and Σ fixed, the truth is drawn as χ = χ* − δχ, "
        "δχ ~ N(0, Σ); the fraction of samples where δτ^p leaves ±kσ_p is shown beside the "
        "nominal P(|Z| > k), for the online envelope (at the estimated states) and at the true "
        "states; the differentiation bound's rate is that of the run. A bound that does not hold "
        "is reported as measured."
    )
    section.table(
        coverage, caption="Coverage of the envelopes (tables/coverage.csv)", per="detector"
    )


def _comparison_part(section: Section, figures: _Figures, comparison: pd.DataFrame) -> None:
    section.paragraph(
        "The same co-simulated data and χ* through the direct residual (16) with each "
        "differentiation filter and through the generalized-momentum observer (De Luca et al. "
        "2006) with each gain K_O, each bounded the same way: threshold, minimum detectable "
        "amplitude, measured detection delay beside the lag's prediction t_d = −ln(1 − h/F)/K_O, "
        "false alarms on the collision-free and the collision runs; repeated at further "
        "encoder resolutions κ and trajectory speeds (columns kappa, speed and sweep; the figure "
        "shows the study's own κ and speed, sweep = none, with a dashed line at each axis's "
        'collision amplitude and "not detected" where a detector missed the collision). '
        "Verdicts rank, per axis, only the detectors without false alarms there."
    )
    saved = figures["comparison"]
    section.figure(
        saved.png,
        caption="Threshold, minimum detectable amplitude, detection delay and false alarms per "
        "axis and detector (figures/comparison.png)",
    )
    section.table(
        comparison, caption="Detectors head to head (tables/comparison.csv)", per="detector"
    )


def _detector_fmu_part(section: Section, table: pd.DataFrame, name: str) -> None:
    section.paragraph(
        f"The detector FMU {name} (study.detector_fmu) stepped in the collision run's own loop: "
        "at every t_k the closed loop's encoders and motor torques are its inputs, and its r, "
        "threshold and alarms are compared, per axis, with the study's direct residual (16) and "
        "threshold on the same record, the study's alarms taken with the FMU's persistence. "
        "Differences at the 1e-12 N·m level are those of generated C against the compiled "
        "model; a threshold difference of the order of the threshold itself says the FMU was "
        "built with other settings (k, κ, bounds, uncertainty) than the study."
    )
    section.table(
        table, caption="Detector FMU against the study's residual (tables/detector_fmu.csv)"
    )


def build_study_report(
    out_dir: str | Path,
    *,
    summary: pd.DataFrame,
    collision: pd.DataFrame,
    coverage: pd.DataFrame,
    findings: Sequence[tuple[str, Sequence[str]]],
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
    progress: Progress | None = None,
    files: Mapping[str, Path] | None = None,
    effective_config: str | None = None,
    detector_fmu: pd.DataFrame | None = None,
    detector_fmu_name: str = "",
    figure_workers: int = 1,
) -> Path:
    """Write the study report ``out_dir/report.html`` with its figures.

    The verdict table, when given, opens the report: the answer before the analysis. The
    study's tables shown are not written here (the study writes them to ``tables/``).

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
    findings : sequence of (str, sequence of str)
        The findings per group (axis, detector, the whole study), after the verdicts.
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
        The detectors (direct residual, momentum observer, Kalman filter) per axis.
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
    progress : callable, optional
        ``progress(stage, done, total)`` after each figure and the page.
    files : mapping, optional
        The input files (robot file, plant FMU …) listed with their SHA-256.
    effective_config : str, optional
        The configuration as run, every key (defaults merged in).
    detector_fmu : pandas.DataFrame, optional
        Per axis, the detector FMU of the loop against the study's residual
        (``tables/detector_fmu.csv``).
    detector_fmu_name : str
        That FMU's file name, for the text.
    figure_workers : int, optional
        Processes drawing the figures, this one included (:func:`reports.rendering.drawn_figures`:
        more than one starts spawned workers, which re-import the main script of a program
        that has one; a script calling this with more than one keeps its work under
        ``if __name__ == "__main__":``).

    Returns
    -------
    Path
        ``out_dir/report.html``.
    """
    folder = Path(out_dir)
    jobs = _figure_jobs(filters, omega_c, envelope_series, collision_series, comparison)
    figures = _Figures(folder, progress, jobs)
    figures.draw(figure_workers)
    document = HtmlDocument(
        "Uncertainty-induced errors of collision detection: study report",
        lead="Residual r = τ* − τ_m of the inverse dynamic model (16), its parametric and "
        "differentiation errors (21) bounded along the trajectory, and the collisions it can "
        f"detect without false alarms. Equation and figure numbers are those of {PAPER_REFERENCE}.",
    )
    if verdicts is not None:
        part = document.section("Verdicts")
        if verdict_note:
            part.paragraph(verdict_note, note=True)
        part.table(
            verdicts, caption="Per axis, each detector on the collision scenario", compact=True
        )
        part.paragraph(verdict_context).paragraph(verdict_legend)
    document.section("Findings").grouped_items(findings)
    _differentiation_part(document, figures, list(filters), omega_c)
    if estimate is not None:
        add_identification_section(document, folder, estimate, {"parameters": len(estimate)})
    _uncertainty_part(
        document.section("Uncertainty-induced errors"), figures, summary, envelope_series
    )
    _detection_part(document.section("Detection"), figures, collision, coverage, collision_series)
    if detector_fmu is not None:
        _detector_fmu_part(
            document.section("Detector FMU in the loop"), detector_fmu, detector_fmu_name
        )
    if comparison is not None:
        _comparison_part(document.section("Detectors compared"), figures, comparison)
    add_provenance(
        document, config_text=config_text, seed=seed, settings=settings, versions=versions,
        files=files, effective_config=effective_config,
    )  # fmt: skip
    page = write_html(document, folder / "report.html")
    figures.tick("report: report.html")
    return page
