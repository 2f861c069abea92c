"""Rendering of results (tables and arrays) into figures and an HTML report.

Knows matplotlib and HTML, not how the results were computed; among the project's packages it
imports only :mod:`filters`. matplotlib is imported when a figure is built, not at import, and
the public names below when first used: importing ``reports`` or one of its modules (the
output folders of every command) stays cheap.

- :mod:`reports.html`: :class:`HtmlDocument` and its sections (text, tables, embedded figures).
- :mod:`reports.tables`: number formatting and HTML tables of DataFrames.
- :mod:`reports.provenance`: configuration, seed and package versions of a report.
- :mod:`reports.canvas`: Agg figures and their PNG/SVG files under ``DIR/figures/``.
- :mod:`reports.figures`: Fig. 1 (Bode) and, from :mod:`reports.series`, time series with
  envelope bands (Fig. 3-5 style).
- :mod:`reports.files`: atomic writes and CSV tables under ``DIR/tables/``.
- :mod:`reports.filters_tables`, :mod:`reports.filters_report`: the Bode / noise-variance report.
"""

from __future__ import annotations

from filters.lazy import lazy_exports

_EXPORTS = {
    "add_provenance": "reports.provenance",
    "Band": "reports.series",
    "bode_figure": "reports.figures",
    "build_filters_report": "reports.filters_report",
    "figure_bytes": "reports.canvas",
    "format_number": "reports.tables",
    "HtmlDocument": "reports.html",
    "new_figure": "reports.canvas",
    "package_versions": "reports.provenance",
    "Panel": "reports.series",
    "panels_figure": "reports.series",
    "save_figure": "reports.canvas",
    "SavedFigure": "reports.canvas",
    "Section": "reports.html",
    "Span": "reports.series",
    "table_html": "reports.tables",
    "time_series_figure": "reports.series",
    "write_bytes_atomic": "reports.files",
    "write_html": "reports.html",
    "write_table_csv": "reports.files",
    "write_text_atomic": "reports.files",
}
"""Public name → the module that defines it, imported on first use (PEP 562): a figure
worker or a command that writes a result folder does not import the whole package, scipy.signal
included."""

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


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
