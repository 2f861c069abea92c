"""Tables of the reports: number formatting and HTML tables of pandas DataFrames."""

from __future__ import annotations

import html
import math
import numbers
from collections.abc import Callable

import pandas as pd


def format_number(value: object, *, digits: int = 4) -> str:
    """Return a table cell's text: ``digits`` significant digits, scientific when large or small.

    Parameters
    ----------
    value : object
        A number (int, float, numpy scalar), None/NaN (shown as an em dash) or anything else
        (shown with :class:`str`).
    digits : int, optional
        Significant digits of floats.

    Returns
    -------
    str
        E.g. ``"1.000e+05"``, ``"0.1257"``, ``"0.001"``, ``"42"``, ``"—"``.
    """
    if value is None:
        return "—"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    number = float(value)
    if math.isnan(number):
        return "—"
    if number == 0.0 or math.isinf(number):
        return f"{number:g}"
    if 1e-3 <= abs(number) < 1e4:
        return f"{number:.{digits}g}"
    return f"{number:.{digits - 1}e}"


def _looks_numeric(value: object) -> bool:
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return False
        return True
    return value is None or (isinstance(value, numbers.Real) and not isinstance(value, bool))


def _cell(value: object, formatter: Callable[[object], str]) -> str:
    css = ' class="num"' if _looks_numeric(value) else ""
    return f"<td{css}>{html.escape(formatter(value))}</td>"


def table_html(
    frame: pd.DataFrame,
    *,
    caption: str | None = None,
    formatter: Callable[[object], str] = format_number,
    index: bool | None = None,
) -> str:
    """Return an HTML ``<table>`` of a DataFrame, every cell formatted and escaped.

    Parameters
    ----------
    frame : DataFrame
        The table; column labels are shown as given (put units in them).
    caption : str, optional
        The table's caption.
    formatter : callable, optional
        Text of one cell; :func:`format_number` by default.
    index : bool, optional
        Show the index as the first column; by default when the index is named.

    Returns
    -------
    str
    """
    show_index = frame.index.name is not None if index is None else index
    head = _header_rows(frame, show_index)
    rows = []
    for key, row in zip(frame.index, frame.itertuples(index=False), strict=True):
        cells = [f'<th scope="row">{html.escape(str(key))}</th>'] if show_index else []
        cells += [_cell(_plain(value), formatter) for value in row]
        rows.append(f"<tr>{''.join(cells)}</tr>")
    parts = ['<div class="table-wrap"><table>']
    if caption:
        parts.append(f"<caption>{html.escape(caption)}</caption>")
    parts += [f"<thead>{head}</thead>", f"<tbody>{''.join(rows)}</tbody>", "</table></div>"]
    return "".join(parts)


def _header_rows(frame: pd.DataFrame, show_index: bool) -> str:
    """The ``<thead>`` rows: one for flat columns; a group row above for two-level columns."""
    corner = [str(frame.index.name or "")] if show_index else []
    if not isinstance(frame.columns, pd.MultiIndex):
        labels = corner + [str(c) for c in frame]
        return "<tr>" + "".join(f"<th>{html.escape(label)}</th>" for label in labels) + "</tr>"
    groups, spans = [], []
    for top, _ in frame.columns:
        if groups and groups[-1] == top:
            spans[-1] += 1
        else:
            groups.append(top)
            spans.append(1)
    first = "".join(f'<th rowspan="2">{html.escape(label)}</th>' for label in corner)
    first += "".join(
        f'<th colspan="{span}" class="group">{html.escape(str(top))}</th>'
        for top, span in zip(groups, spans, strict=True)
    )
    second = "".join(f"<th>{html.escape(str(sub))}</th>" for _, sub in frame.columns)
    return f"<tr>{first}</tr><tr>{second}</tr>"


def _plain(value: object) -> object:
    """Return None for missing values (None, NaN, pandas NA), the value otherwise."""
    if value is None or value is pd.NA:
        return None
    return value
