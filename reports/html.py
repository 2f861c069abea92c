"""A small, self-contained HTML document builder for the workbench's reports.

The page has no external resources (styles inline, figures embedded as ``data:`` URIs), so it
reads offline and can be mailed as one file. Every text given to the builder is escaped with
:func:`html.escape`; only the builder writes markup.

Example::

    document = HtmlDocument("Differentiation filters")
    section = document.section("Noise-variance gains")
    section.paragraph("White position noise through G(z) (Table I).")
    section.table(frame, caption="Table I")
    section.figure(png_bytes, caption="Fig. 1")
    add_provenance(document, config_text=text, seed=None)  # reports.provenance
    write_html(document, "report/report.html")
"""

from __future__ import annotations

import base64
import html
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from filters.errors import ConfigError
from reports.files import write_text_atomic
from reports.tables import format_number, split_for_page, table_html

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 72rem;
       margin: 2rem auto; padding: 0 1rem; line-height: 1.45; color: #1a1a1a; }
h1 { border-bottom: 2px solid #444; padding-bottom: .3rem; }
h2 { border-bottom: 1px solid #bbb; padding-bottom: .2rem; margin-top: 2.2rem; }
table { border-collapse: collapse; margin: 1rem 0; font-size: .92rem; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: .3rem; }
th, td { border: 1px solid #ccc; padding: .25rem .6rem; }
th { background: #f0f0f0; }
td { white-space: nowrap; }
td.num { text-align: right; font-variant-numeric: tabular-nums; font-family: ui-monospace,
         "DejaVu Sans Mono", monospace; white-space: nowrap; }
.table-wrap { max-width: 100%; overflow-x: auto; }
.table-wrap tr > :first-child { position: sticky; left: 0; background: #fff; z-index: 1; }
.table-wrap thead tr > :first-child, .table-wrap tbody th { background: #f0f0f0; }
td { white-space: nowrap; }
table.compact { font-size: .82rem; }
table.compact th, table.compact td { padding: .12rem .3rem; }
nav ul { display: flex; flex-wrap: wrap; gap: .2rem 1.2rem; list-style: none; padding: 0; }
th.group { text-align: center; white-space: nowrap; }
p.note { background: #fff4d6; border-left: 4px solid #e0a800; padding: .4rem .6rem; }
figure { margin: 1.2rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: .92rem; color: #333; margin-top: .3rem; }
dl.groups dt { font-weight: 600; margin-top: .6rem; }
dl.groups dd { margin-left: 1.2rem; }
dl.groups ul { margin: .2rem 0; padding-left: 1.1rem; }
pre { background: #f6f6f6; border: 1px solid #ddd; padding: .6rem; overflow-x: auto; }
"""

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def image_data_uri(image: bytes) -> str:
    """Return a ``data:`` URI of a PNG or SVG image (recognized by its first bytes).

    Parameters
    ----------
    image : bytes
        An encoded PNG or SVG image.

    Returns
    -------
    str
        ``data:image/png;base64,…`` or ``data:image/svg+xml;base64,…``.

    Raises
    ------
    ConfigError
        If the bytes are neither a PNG nor an SVG document.
    """
    head = image[:512].lstrip()
    if image.startswith(_PNG_SIGNATURE):
        media = "image/png"
    elif head.startswith(b"<?xml") or head.startswith(b"<svg") or b"<svg" in head:
        media = "image/svg+xml"
    else:
        raise ConfigError("image is neither PNG (signature bytes) nor SVG (an <svg> element)")
    return f"data:{media};base64,{base64.b64encode(image).decode('ascii')}"


@dataclass(eq=False)
class Section:
    """A titled part of an :class:`HtmlDocument`; its methods append blocks and return ``self``.

    Parameters
    ----------
    title : str
        The heading's text.
    level : int, optional
        Heading level, 2 for a section, 3 for a sub-section, ….
    anchor : str, optional
        The ``id`` of the heading, for links within the page; the title's slug when empty.
    """

    title: str
    level: int = 2
    anchor: str = ""
    _blocks: list[str | Section] = field(default_factory=list, init=False, repr=False)

    def paragraph(self, text: str, *, note: bool = False) -> Section:
        """Append a paragraph of plain text.

        Parameters
        ----------
        text : str
            The paragraph, escaped.
        note : bool
            Set it off as a note the reader must not miss.

        Returns
        -------
        Section
            ``self``, for chaining.
        """
        css = ' class="note"' if note else ""
        self._blocks.append(f"<p{css}>{html.escape(text)}</p>")
        return self

    def items(self, texts: Sequence[str]) -> Section:
        """Append a bulleted list of plain-text items.

        Parameters
        ----------
        texts : sequence of str
            The items, escaped.

        Returns
        -------
        Section
            ``self``, for chaining.
        """
        entries = "".join(f"<li>{html.escape(text)}</li>" for text in texts)
        self._blocks.append(f"<ul>{entries}</ul>")
        return self

    def grouped_items(self, groups: Sequence[tuple[str, Sequence[str]]]) -> Section:
        """Append named groups of bulleted items (e.g. findings per axis and per detector).

        Parameters
        ----------
        groups : sequence of (str, sequence of str)
            Each group's name and its items, escaped.

        Returns
        -------
        Section
            ``self``, for chaining.
        """
        entries = "".join(
            f"<dt>{html.escape(name)}</dt><dd><ul>"
            + "".join(f"<li>{html.escape(text)}</li>" for text in texts)
            + "</ul></dd>"
            for name, texts in groups
        )
        self._blocks.append(f'<dl class="groups">{entries}</dl>')
        return self

    def preformatted(self, text: str) -> Section:
        """Append text kept as written (a configuration file, a log).

        Parameters
        ----------
        text : str
            The text, escaped, in a ``<pre>`` block.

        Returns
        -------
        Section
            ``self``, for chaining.
        """
        self._blocks.append(f"<pre>{html.escape(text)}</pre>")
        return self

    def table(
        self,
        frame: pd.DataFrame,
        *,
        caption: str | None = None,
        formatter: Callable[[object], str] = format_number,
        index: bool | None = None,
        per: str | None = None,
        compact: bool = False,
    ) -> Section:
        """Append a table of ``frame`` (see :func:`~reports.tables.table_html`), split to fit.

        A table wider than the page is split by columns, its identifying columns first and
        repeated in every part (:func:`~reports.tables.split_for_page`); with ``per``, it is
        first split by rows, one table per value of that column.

        Parameters
        ----------
        frame : pandas.DataFrame
            The table.
        caption : str, optional
            The table's caption.
        formatter : callable, optional
            Formats each cell; :func:`~reports.tables.format_number` by default.
        index : bool, optional
            Whether to write the index; by default when it is named.
        per : str, optional
            A column (``"detector"``): one table per value, without that column.
        compact : bool, optional
            Smaller type and padding (a table that should fit one screen).

        Returns
        -------
        Section
            ``self``, for chaining.
        """
        groups = [(None, frame)]
        if per is not None and per in frame.columns:
            groups = [
                (value, rows.drop(columns=per)) for value, rows in frame.groupby(per, sort=False)
            ]
        for value, rows in groups:
            parts = split_for_page(rows, formatter=formatter, compact=compact)
            for i, part in enumerate(parts, start=1):
                title = caption or ""
                if value is not None:
                    title = f"{title} — {per} {value}" if title else f"{per} {value}"
                if len(parts) > 1:
                    title += f" (part {i} of {len(parts)})"
                self._blocks.append(
                    table_html(
                        part,
                        caption=title or None,
                        formatter=formatter,
                        index=index,
                        compact=compact,
                    )
                )
        return self

    def figure(self, image: bytes, *, caption: str, alt: str | None = None) -> Section:
        """Append an embedded PNG or SVG image with its caption.

        Parameters
        ----------
        image : bytes
            The encoded image (PNG or SVG), embedded as a base64 ``data:`` URI.
        caption : str
            The figure's caption.
        alt : str, optional
            Alternative text; the caption by default.

        Returns
        -------
        Section
            ``self``, for chaining.

        Raises
        ------
        ConfigError
            If ``image`` is neither a PNG nor an SVG document.
        """
        source = image_data_uri(image)
        text = html.escape(caption if alt is None else alt, quote=True)
        self._blocks.append(
            f'<figure><img src="{source}" alt="{text}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
        return self

    def section(self, title: str) -> Section:
        """Append and return a sub-section one heading level down.

        Parameters
        ----------
        title : str
            The sub-section's heading.

        Returns
        -------
        Section
            The new sub-section (not ``self``).
        """
        child = Section(title, level=min(self.level + 1, 6), anchor=f"{self.anchor}-{title}")
        self._blocks.append(child)
        return child

    def render(self) -> str:
        """Return the section's HTML.

        Returns
        -------
        str
            A ``<section>`` element with its heading and blocks, sub-sections included.
        """
        anchor = html.escape(_slug(self.anchor or self.title), quote=True)
        heading = f'<h{self.level} id="{anchor}">{html.escape(self.title)}</h{self.level}>'
        body = "\n".join(b.render() if isinstance(b, Section) else b for b in self._blocks)
        return f"<section>\n{heading}\n{body}\n</section>"


def _slug(text: str) -> str:
    kept = "".join(c.lower() if c.isalnum() else "-" for c in text)
    return "-".join(part for part in kept.split("-") if part) or "section"


@dataclass(eq=False)
class HtmlDocument:
    """A self-contained HTML page: a title, an optional lead paragraph and sections.

    Parameters
    ----------
    title : str
        The page's title and first heading.
    lead : str, optional
        A paragraph under the title.
    """

    title: str
    lead: str | None = None
    _sections: list[Section] = field(default_factory=list, init=False, repr=False)

    def section(self, title: str) -> Section:
        """Append and return a new top-level section.

        Parameters
        ----------
        title : str
            The section's heading (and its anchor).

        Returns
        -------
        Section
            The new section.
        """
        child = Section(title, level=2, anchor=title)
        self._sections.append(child)
        return child

    def render(self) -> str:
        """Return the whole page as one HTML5 string.

        Returns
        -------
        str
            The page, with a table of contents when it has more than one section.
        """
        title = html.escape(self.title)
        lead = f"<p>{html.escape(self.lead)}</p>\n" if self.lead else ""
        contents = "".join(
            f'<li><a href="#{html.escape(_slug(s.anchor), quote=True)}">{html.escape(s.title)}'
            "</a></li>"
            for s in self._sections
        )
        toc = f"<nav><ul>{contents}</ul></nav>\n" if len(self._sections) > 1 else ""
        body = "\n".join(s.render() for s in self._sections)
        return (
            '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{title}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
            f"<h1>{title}</h1>\n{lead}{toc}{body}\n</body>\n</html>\n"
        )


def write_html(document: HtmlDocument, path: str | Path) -> Path:
    """Render ``document`` and write it to ``path`` atomically (UTF-8).

    Parameters
    ----------
    document : HtmlDocument
        The page.
    path : str or Path
        The HTML file; replaced if it exists.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    return write_text_atomic(path, document.render())
