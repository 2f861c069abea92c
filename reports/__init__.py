"""Rendering of results (tables and arrays) into figures and an HTML report.

Knows matplotlib and HTML, not how the results were computed; among the project's packages it
imports only :mod:`filters`. matplotlib is imported when a figure is built, not at import.

- :mod:`reports.html`: :class:`HtmlDocument` and its sections (text, tables, embedded figures).
- :mod:`reports.tables`: number formatting and HTML tables of DataFrames.
- :mod:`reports.provenance`: configuration, seed and package versions of a report.
- :mod:`reports.canvas`: Agg figures and their PNG/SVG files under ``DIR/figures/``.
- :mod:`reports.figures`: Fig. 1 (Bode) and, from :mod:`reports.series`, time series with
  envelope bands (Fig. 3-5 style).
- :mod:`reports.files`: atomic writes and CSV tables under ``DIR/tables/``.
- :mod:`reports.filters_tables`, :mod:`reports.filters_report`: the Bode / noise-variance report.
"""

from reports.canvas import SavedFigure, figure_bytes, new_figure, save_figure
from reports.figures import bode_figure
from reports.files import write_bytes_atomic, write_table_csv, write_text_atomic
from reports.filters_report import build_filters_report
from reports.html import HtmlDocument, Section, write_html
from reports.provenance import add_provenance, package_versions
from reports.series import Band, Panel, Span, panels_figure, time_series_figure
from reports.tables import format_number, table_html

__all__ = [
    "Band",
    "HtmlDocument",
    "Panel",
    "SavedFigure",
    "Section",
    "Span",
    "add_provenance",
    "bode_figure",
    "build_filters_report",
    "figure_bytes",
    "format_number",
    "new_figure",
    "package_versions",
    "panels_figure",
    "save_figure",
    "table_html",
    "time_series_figure",
    "write_bytes_atomic",
    "write_html",
    "write_table_csv",
    "write_text_atomic",
]
