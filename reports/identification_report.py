"""The identification part of the report: an estimate's base parameters, σ, %σ (8) and, when the
data were simulated, the true values and errors (7)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from reports.canvas import new_figure, save_figure
from reports.files import write_table_csv
from reports.html import HtmlDocument, Section, write_html
from reports.provenance import add_provenance

ACCEPTABLE_PERCENT = 10.0
"""%σ below which an identified parameter is usually deemed acceptable (paper, Section II-B)."""


def percent_std_figure(table: pd.DataFrame):
    """Bar chart of %σ (8) per base parameter (log scale), with the 10 % acceptability line.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per base parameter, indexed by name, with a ``percent_std`` column (as
        ``Estimate.to_frame()`` gives).

    Returns
    -------
    matplotlib.figure.Figure
        The chart, on an Agg canvas.
    """
    figure, axes = new_figure(size=(10.0, 3.8))
    ax = axes[0, 0]
    values = np.clip(table["percent_std"].to_numpy(dtype=float), 1e-3, 1e4)
    ax.bar(np.arange(len(values)), values, color="tab:blue")
    ax.axhline(ACCEPTABLE_PERCENT, color="tab:red", linewidth=1.0, label="10 %")
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(values)), list(table.index), rotation=90, fontsize="x-small")
    ax.set_ylabel("%σ (8)")
    ax.legend(fontsize="small")
    ax.grid(True, axis="y", alpha=0.3)
    return figure


def add_identification_section(
    document: HtmlDocument, folder: Path, table: pd.DataFrame, summary: Mapping[str, object]
) -> Section:
    """Append the identification section: summary figures, %σ chart and parameter table.

    Writes ``folder/figures/percent_std.png`` (and ``.svg``) and ``folder/tables/estimate.csv``.

    Parameters
    ----------
    document : HtmlDocument
        The page to append to.
    folder : Path
        The report folder.
    table : pandas.DataFrame
        The estimate's parameter table (``Estimate.to_frame()``), indexed by base parameter.
    summary : mapping of str to object
        Quantity → value of the estimate (robot, method, cond(W) …), shown as a table.

    Returns
    -------
    Section
        The new section.
    """
    section = document.section("Identification")
    section.paragraph(
        "Base parameters χ* identified by least squares on the base regressor (5)/(6), with "
        "their standard deviations from σ²(WᵀW)⁻¹ and %σ = 100σ/|χ*| (8); a parameter is "
        "usually deemed well identified below 10 %. When the data were simulated the true "
        "values and the errors δχ = χ* − χ (7) stand beside them."
    )
    section.table(
        pd.DataFrame({"quantity": list(summary), "value": list(summary.values())}),
        caption="Estimate",
        index=False,
    )
    saved = save_figure(percent_std_figure(table), folder, "percent_std")
    section.figure(saved.png, caption="%σ per base parameter (figures/percent_std.png)")
    write_table_csv(table.reset_index(), folder, "estimate")
    section.table(table, caption="Base parameters (tables/estimate.csv)")
    return section


def build_identification_report(
    table: pd.DataFrame,
    *,
    out_dir: str | Path,
    summary: Mapping[str, object],
    config_text: str | None = None,
    seed: int | None = None,
    versions: Mapping[str, str] | None = None,
) -> Path:
    """Write the identification report of one estimate, paper (5)–(8).

    Parameters
    ----------
    table : pandas.DataFrame
        The estimate's parameter table (``Estimate.to_frame()``).
    out_dir : str or Path
        The report folder, created if needed.
    summary : mapping of str to object
        Quantity → value of the estimate, shown as a table.
    config_text : str, optional
        What produced the estimate, shown verbatim (escaped).
    seed : int, optional
        The seed of the data, None when nothing random was drawn.
    versions : mapping, optional
        Package versions for the provenance block; installed versions by default.

    Returns
    -------
    Path
        ``out_dir/report.html``.
    """
    folder = Path(out_dir)
    document = HtmlDocument(
        "Identification report",
        lead="Identified base parameters with their covariance, paper (5)–(8).",
    )
    add_identification_section(document, folder, table, summary)
    add_provenance(document, config_text=config_text, seed=seed, versions=versions)
    return write_html(document, folder / "report.html")
