"""The HTML builder of :mod:`reports.html`: number formatting, escaping, self-contained pages,
provenance and atomic writes (references: the builder's documented behaviour)."""

from __future__ import annotations

import base64
import math
import os
import re

import numpy as np
import pandas as pd
import pytest

from filters.errors import ConfigError
from reports.files import check_file_stem, write_table_csv, write_text_atomic
from reports.html import HtmlDocument, image_data_uri, write_html
from reports.provenance import add_provenance, package_versions
from reports.tables import format_number, table_html

PNG_1X1 = base64.b64decode(
    "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNkYPhfDwAChwGA60e6kgAAAABJRU5ErkJggg=="
)
EXTERNAL = re.compile(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", re.IGNORECASE)


def assert_self_contained(page: str) -> None:
    """No resource is fetched: no http(s) or protocol-relative src/href, no <link>/<script>."""
    assert EXTERNAL.search(page) is None
    assert "<link" not in page and "<script" not in page.lower()
    assert all(src.startswith("data:") for src in re.findall(r'src="([^"]*)"', page))
    assert all(href.startswith("#") for href in re.findall(r'href="([^"]*)"', page))


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (1.0e5, "1.000e+05"),
        (1.98e10, "1.980e+10"),
        (355007.179, "3.550e+05"),
        (0.125663706, "0.1257"),
        (0.001, "0.001"),
        (5.99e-6, "5.990e-06"),
        (42, "42"),
        (np.int64(7), "7"),
        (np.float64(-2.5), "-2.5"),
        (0.0, "0"),
        (math.nan, "—"),
        (None, "—"),
        ("(24)", "(24)"),
        (True, "True"),
    ],
)
def test_format_number(value, text):
    assert format_number(value) == text


def test_table_cells_are_formatted_and_escaped():
    frame = pd.DataFrame(
        {"gain (1/s²)": [1.0e5, math.nan], "note": ["<b>bold</b>", "a & b"]},
        index=pd.Index(["D1", "<i>x</i>"], name="filter"),
    )
    text = table_html(frame, caption="T <1>")
    assert "<caption>T &lt;1&gt;</caption>" in text
    assert '<td class="num">1.000e+05</td>' in text and '<td class="num">—</td>' in text
    assert "&lt;b&gt;bold&lt;/b&gt;" in text and "a &amp; b" in text
    assert "&lt;i&gt;x&lt;/i&gt;" in text and "<b>" not in text and "<i>" not in text
    assert "<th>filter</th>" in text
    assert "<th>" not in table_html(frame.reset_index(drop=True)).split("<tbody>")[1]


def test_document_is_self_contained_and_embeds_images():
    document = HtmlDocument("Title & co", lead="Lead <text>")
    section = document.section("First")
    section.paragraph("x < y").items(["one", "<two>"]).figure(PNG_1X1, caption="Fig. <1>")
    section.section("Sub").preformatted("a\n  <b>")
    document.section("Second").table(pd.DataFrame({"a": [1.5]}))
    page = document.render()
    assert page.startswith("<!DOCTYPE html>") and '<meta charset="utf-8">' in page
    assert_self_contained(page)
    assert "<title>Title &amp; co</title>" in page and "Lead &lt;text&gt;" in page
    assert f'src="data:image/png;base64,{base64.b64encode(PNG_1X1).decode()}"' in page
    assert "<figcaption>Fig. &lt;1&gt;</figcaption>" in page
    assert "<h3" in page and "<pre>a\n  &lt;b&gt;</pre>" in page
    assert '<a href="#first">First</a>' in page and 'id="first"' in page


def test_image_kinds():
    assert image_data_uri(PNG_1X1).startswith("data:image/png;base64,")
    svg = b'<?xml version="1.0"?>\n<svg xmlns="http://www.w3.org/2000/svg"></svg>'
    assert image_data_uri(svg).startswith("data:image/svg+xml;base64,")
    with pytest.raises(ConfigError, match="neither PNG"):
        image_data_uri(b"GIF89a")


def test_provenance_escapes_the_configuration_and_lists_versions():
    document = HtmlDocument("R")
    config = 'name = "<script>alert(1)</script>"\n'
    add_provenance(document, config_text=config, seed=7, settings={"ts (s)": 0.001})
    page = document.render()
    assert "<script>" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert '<td>seed</td><td class="num">7</td>' in page and '<td class="num">0.001</td>' in page
    versions = package_versions(["numpy", "no-such-distribution-here"])
    assert versions["numpy"] == np.__version__
    assert versions["no-such-distribution-here"] == "not installed"
    assert versions["python"].count(".") == 2
    for name in ("numpy", "pandas", "matplotlib"):
        assert f"<td>{name}</td>" in page


def test_atomic_writes_leave_no_temporary_file(tmp_path, monkeypatch):
    page = write_html(HtmlDocument("A"), tmp_path / "sub" / "report.html")
    assert page.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert os.stat(page).st_mode & 0o777 == 0o644
    write_text_atomic(page, "new")
    assert [p.name for p in page.parent.iterdir()] == ["report.html"]

    def failing_replace(source, target):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        write_text_atomic(page, "never")
    assert page.read_text(encoding="utf-8") == "new"
    assert [p.name for p in page.parent.iterdir()] == ["report.html"]


def test_csv_tables_round_trip_at_full_precision(tmp_path):
    frame = pd.DataFrame({"x": [1 / 3, 2.0e-17]}, index=pd.Index(["a", "b"], name="name"))
    path = write_table_csv(frame, tmp_path, "third")
    assert path == tmp_path / "tables" / "third.csv"
    back = pd.read_csv(path, index_col="name")
    np.testing.assert_array_equal(back["x"].to_numpy(), frame["x"].to_numpy())  # exact: repr


@pytest.mark.parametrize("name", ["", ".hidden", "a/b", "..", "a b", "x\\y"])
def test_file_names_are_plain_stems(name):
    with pytest.raises(ConfigError, match="letters, digits"):
        check_file_stem(name)
    assert check_file_stem("bode_D1-2.v1") == "bode_D1-2.v1"
