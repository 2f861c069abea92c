"""Tables that fit the page (:func:`reports.tables.split_for_page`, ``Section.table(per=…)``):
split by columns with the identifying ones repeated first, or per detector, never mid-group."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from reports.html import HtmlDocument
from reports.tables import (
    IDENTIFYING,
    PAGE_CHARACTERS,
    column_characters,
    split_for_page,
    table_html,
)


def _wide(rows: int = 4) -> pd.DataFrame:
    rng = np.random.default_rng(5)
    values = {f"value_number_{i}": rng.normal(size=rows) * 10.0 ** (i % 5) for i in range(25)}
    return pd.DataFrame(
        {"detector": ["direct-D1", "direct-D1", "observer-K10", "observer-K10"][:rows],
         **values, "axis": np.arange(1, rows + 1)}
    )  # fmt: skip


def test_a_wide_table_is_split_with_its_identifying_columns_first_in_every_part():
    frame = _wide()
    parts = split_for_page(frame)
    assert len(parts) > 1
    values = [c for c in frame.columns if c not in IDENTIFYING]
    assert [c for part in parts for c in part.columns if c not in IDENTIFYING] == values
    for part in parts:
        assert list(part.columns[:2]) == ["detector", "axis"]
        width = sum(column_characters(part, c) for c in part.columns)
        assert width <= PAGE_CHARACTERS, (width, list(part.columns))
    assert split_for_page(frame[["detector", "axis", "value_number_0"]])[0].shape[1] == 3


def test_two_level_columns_split_between_groups_only():
    groups = {(f"observer-K{g}", m): ["1.234", "5 ms"] for g in range(8) for m in "abcd"}
    frame = pd.DataFrame(groups, index=pd.Index([1, 2], name="axis"))
    parts = split_for_page(frame)
    assert len(parts) > 1
    for part in parts:
        tops = list(dict.fromkeys(c[0] for c in part.columns))
        assert all(sum(c[0] == top for c in part.columns) == 4 for top in tops)


def test_per_detector_tables_and_breakable_headers():
    document = HtmlDocument("t")
    document.section("s").table(_wide(), caption="Summary", per="detector")
    page = document.render()
    captions = re.findall(r"<caption>([^<]*)</caption>", page)
    assert captions and all("— detector " in c for c in captions)
    assert {c.split("— detector ")[1].split(" (")[0] for c in captions} == {
        "direct-D1",
        "observer-K10",
    }
    assert "<th>detector</th>" not in page  # the detector is the caption's, not a column
    assert "value_<wbr>number_<wbr>0" in table_html(_wide())
    assert "td { white-space: nowrap; }" in page  # no number wraps
