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
    compact: bool = False,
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
    compact : bool, optional
        Smaller type and padding (class ``compact``), for a table that must fit one screen.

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
    css = ' class="compact"' if compact else ""
    parts = [f'<div class="table-wrap"><table{css}>']
    if caption:
        parts.append(f"<caption>{html.escape(caption)}</caption>")
    parts += [f"<thead>{head}</thead>", f"<tbody>{''.join(rows)}</tbody>", "</table></div>"]
    return "".join(parts)


def _header_rows(frame: pd.DataFrame, show_index: bool) -> str:
    """The ``<thead>`` rows: one for flat columns; a group row above for two-level columns."""
    corner = [str(frame.index.name or "")] if show_index else []
    if not isinstance(frame.columns, pd.MultiIndex):
        labels = corner + [str(c) for c in frame]
        return "<tr>" + "".join(f"<th>{_breakable(label)}</th>" for label in labels) + "</tr>"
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
    second = "".join(f"<th>{_breakable(str(sub))}</th>" for _, sub in frame.columns)
    return f"<tr>{first}</tr><tr>{second}</tr>"


def _breakable(label: str) -> str:
    """A header's text, escaped, with a break opportunity after each ``_``."""
    return html.escape(label).replace("_", "_<wbr>")


def _plain(value: object) -> object:
    """Return None for missing values (None, NaN, pandas NA), the value otherwise."""
    if value is None or value is pd.NA:
        return None
    return value


PAGE_CHARACTERS = 112
"""What fits across the report's page (72 rem, less its margins), in characters of a cell: a
cell costs its text at about 0.55 rem a character plus 1.3 rem of padding and border."""

CELL_PADDING = 2.4
"""A cell's padding and border, in characters."""

COMPACT = 1.45
"""How many more characters a compact table fits across the page (its type is 0.82 of the
normal size, its padding 0.5)."""

IDENTIFYING = (
    "detector", "trajectory", "uncertainty", "differentiation", "formulation", "sweep", "kappa",
    "speed", "axis",
)  # fmt: skip
"""Columns that say what a row is: repeated in every part of a split table, first."""


def header_characters(label: object) -> int:
    """Return the width of a header in characters: its longest piece between break points.

    Headers break after ``_`` and at spaces (:func:`table_html` marks ``_`` with ``<wbr>``).

    Parameters
    ----------
    label : object
        The column label.

    Returns
    -------
    int
    """
    pieces = str(label).replace("_", "_ ").split()
    return max((len(piece) for piece in pieces), default=0)


def column_characters(
    frame: pd.DataFrame,
    column: object,
    formatter: Callable[[object], str] = format_number,
    *,
    padding: float = CELL_PADDING,
) -> float:
    """Return the width of a column on the page in characters, its padding included.

    Parameters
    ----------
    frame : DataFrame
        The table.
    column : object
        A column label of ``frame``.
    formatter : callable, optional
        Text of one cell.
    padding : float, optional
        A cell's padding and border, in characters.

    Returns
    -------
    float
    """
    cells = [len(formatter(_plain(value))) for value in frame[column]]
    label = column[-1] if isinstance(column, tuple) else column
    return max([header_characters(label), *cells]) + padding


def split_for_page(
    frame: pd.DataFrame,
    *,
    width: float = PAGE_CHARACTERS,
    keep: tuple[str, ...] = IDENTIFYING,
    formatter: Callable[[object], str] = format_number,
    compact: bool = False,
) -> list[pd.DataFrame]:
    """Split a table by columns into parts that each fit the page.

    The identifying columns come first and are repeated in every part; two-level columns are
    split between groups, never inside one.

    Parameters
    ----------
    frame : DataFrame
        The table.
    width : float, optional
        The page's width in characters.
    keep : tuple of str, optional
        Columns repeated in every part (those of ``frame`` among them), and put first.
    formatter : callable, optional
        Text of one cell, for its width.
    compact : bool, optional
        The table is drawn compact (:data:`COMPACT` times as many characters fit).

    Returns
    -------
    list of DataFrame
        The parts, left to right; ``[frame]`` with its identifying columns first when it fits.
    """
    padding = CELL_PADDING / 2 if compact else CELL_PADDING
    width = width * COMPACT if compact else width
    index_width = 0.0
    if frame.index.name is not None:
        texts = [len(str(key)) for key in frame.index]
        index_width = max([header_characters(frame.index.name), *texts]) + padding
    two_level = isinstance(frame.columns, pd.MultiIndex)
    fixed = [] if two_level else [c for c in keep if c in frame.columns]
    units: list[list[object]] = []
    for column in frame.columns:
        if column in fixed:
            continue
        if two_level and units and units[-1][0][0] == column[0]:
            units[-1].append(column)
        else:
            units.append([column])
    start = index_width + sum(
        column_characters(frame, c, formatter, padding=padding) for c in fixed
    )
    parts: list[list[object]] = [[]]
    used = start
    for unit in units:
        need = sum(column_characters(frame, c, formatter, padding=padding) for c in unit)
        if two_level:
            need = max(need, header_characters(unit[0][0]) + padding)
        if parts[-1] and used + need > width:
            parts.append([])
            used = start
        parts[-1].extend(unit)
        used += need
    return [frame[[*fixed, *part]] for part in parts]
