"""The Bode / noise-variance report (``build_filters_report``, ``workbench report filters``):
every section, figure and table is there, and the tables hold the computed numbers.

References: Table I of the paper (printed to three digits), :func:`filters.noise_gains` and
:func:`filters.derivative_bounds` (the CSV files must equal them to relative 1e-12, i.e. the
text round trip of a float64, with margin)."""

from __future__ import annotations

import base64
import re
import xml.etree.ElementTree as ElementTree

import numpy as np
import pandas as pd
import pytest

from filters import (
    DEFAULT_OMEGA_C,
    derivative_bounds,
    filter_by_name,
    noise_gains,
    quantization_variance,
    user_filter,
)
from filters.errors import ConfigError
from reports.filters_report import build_filters_report
from reports.filters_tables import DEFAULT_KAPPA, PAPER_TABLE_ONE, paper_t1, paper_values
from workbench.cli import main

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = pytest.mark.xdist_group("test_reports_filters")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXTERNAL = re.compile(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", re.IGNORECASE)
CONFIG = (
    '# user filters <script>alert("x")</script>\n'
    "[filters.slope5]\nnum = [200.0, 100.0, 0.0, -100.0, -200.0]\n"
)
RTOL_CSV = 1e-12


@pytest.fixture(scope="module")
def chosen():
    """D1, D2 at the paper's settings and one user filter (an FIR slope, no closed form)."""
    slope = user_filter([150.0, 100.0, -20.0, -100.0, -130.0], ts=1e-3, name="slope<5>")
    return [filter_by_name("D1"), filter_by_name("D2"), slope]


@pytest.fixture(scope="module")
def report(tmp_path_factory, chosen):
    out = tmp_path_factory.mktemp("report")
    page = build_filters_report(
        chosen, out_dir=out, ts=1e-3, omega_c=DEFAULT_OMEGA_C, config_text=CONFIG, n_points=80
    )
    return page, page.read_text(encoding="utf-8")


def test_page_has_every_section_and_is_self_contained(report):
    page, text = report
    assert page.name == "report.html"
    assert EXTERNAL.search(text) is None and "<link" not in text
    assert all(src.startswith("data:") for src in re.findall(r'src="([^"]*)"', text))
    for heading in (
        "Filters",
        "Frequency responses (Fig. 1)",
        "Noise-variance gains (Table I)",
        "Derivative-approximation bounds",
        "Provenance",
    ):
        assert f">{heading}</h2>" in text
    for name in ("D1", "D2", "slope&lt;5&gt;"):
        assert f"{name}: bounds on" in text
    assert "slope<5>" not in text


def test_config_text_is_escaped(report):
    text = report[1]
    assert "<script" not in text
    assert "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt;" in text


def test_table_one_is_shown_beside_closed_forms_and_paper(report):
    text = report[1]
    rows = dict(re.findall(r'<tr><th scope="row">([^<]+)</th>(.*?)</tr>', text))
    cells = {name: re.findall(r"<td[^>]*>([^<]*)</td>", row) for name, row in rows.items()}
    # Energy, closed form, paper (velocity), the same for the acceleration, eq., agreement.
    assert cells["D1"] == [
        "1.000e+05", "1.000e+05", "1.00e+05", "1.980e+10", "1.980e+10", "1.98e+10", "(24)", "yes"
    ]  # fmt: skip
    assert cells["D2"] == [
        "3.550e+05", "3.550e+05", "3.55e+05", "1.478e+11", "1.478e+11", "1.48e+11", "(25)", "yes"
    ]  # fmt: skip
    # The user filter has no closed form and no printed value.
    assert [cells["slope&lt;5&gt;"][i] for i in (1, 2, 4, 5, 6, 7)] == ["—"] * 6


def test_figures_are_embedded_and_saved(report):
    page, text = report
    figures = page.parent / "figures"
    assert sorted(p.name for p in figures.iterdir()) == ["bode.png", "bode.svg"]
    png = (figures / "bode.png").read_bytes()
    assert png[:8] == PNG_SIGNATURE
    assert f'src="data:image/png;base64,{base64.b64encode(png).decode()}"' in text
    root = ElementTree.parse(figures / "bode.svg").getroot()
    assert root.tag.endswith("svg")


def test_noise_gain_csv_equals_the_computed_gains(report, chosen):
    table = pd.read_csv(report[0].parent / "tables" / "noise_gains.csv", index_col="name")
    assert list(table.index) == [f.name for f in chosen]
    for filt in chosen:
        gains = noise_gains(filt)
        row = table.loc[filt.name]
        np.testing.assert_allclose(row["velocity_gain"], gains.velocity_gain, rtol=RTOL_CSV)
        np.testing.assert_allclose(row["acceleration_gain"], gains.acceleration_gain, rtol=RTOL_CSV)
        if gains.equation is not None:
            np.testing.assert_allclose(
                row["velocity_closed_form"], gains.velocity_closed_form, rtol=RTOL_CSV
            )
    for name, (velocity, acceleration) in PAPER_TABLE_ONE.items():
        assert table.loc[name, "paper_velocity_gain"] == velocity
        assert table.loc[name, "paper_acceleration_gain"] == acceleration
    assert np.isnan(table.loc["slope<5>", "paper_velocity_gain"])


def test_bounds_csv_equals_the_computed_bounds_on_t1(report, chosen):
    table = pd.read_csv(report[0].parent / "tables" / "derivative_bounds.csv")
    trajectory = paper_t1()
    # Reference: T1 of the paper, v_max = E0·2πf0 and a_max = E0·(2πf0)², E0 = 0.2 rad.
    f0 = np.array([0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
    np.testing.assert_allclose(trajectory.v_max, 0.2 * 2 * np.pi * f0, rtol=1e-15)
    np.testing.assert_allclose(trajectory.a_max, 0.2 * (2 * np.pi * f0) ** 2, rtol=1e-15)
    for filt in chosen:
        expected = derivative_bounds(
            filt,
            v_max=trajectory.v_max,
            a_max=trajectory.a_max,
            noise_variance=quantization_variance(DEFAULT_KAPPA),
        ).to_frame()
        rows = table[table["filter"] == filt.name].set_index("axis")
        assert list(rows.index) == [1, 2, 3, 4, 5, 6]
        for column in ("a_d", "a_dd", "sigma_d", "sigma_dd", "total_d", "total_dd"):
            np.testing.assert_allclose(rows[column], expected[column], rtol=RTOL_CSV)


def test_other_tables_and_no_temporary_files(report):
    folder = report[0].parent
    names = sorted(p.name for p in (folder / "tables").iterdir())
    assert names == [
        "derivative_bounds.csv",
        "filters.csv",
        "frequency_responses.csv",
        "noise_gains.csv",
    ]
    curves = pd.read_csv(folder / "tables" / "frequency_responses.csv")
    assert set(curves["filter"]) == {"D1", "D2", "slope<5>"} and len(curves) == 3 * 80
    assert [p for p in folder.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"] == []


def test_paper_values_only_for_the_paper_settings():
    assert paper_values(filter_by_name("D1")) == PAPER_TABLE_ONE["D1"]
    assert paper_values(filter_by_name("D1", ts=2e-3)) is None
    assert paper_values(filter_by_name("D2", omega_c=2 * np.pi * 50)) is None
    assert paper_values(filter_by_name("backward")) is None


def test_refuses_no_filter_and_duplicate_names(tmp_path):
    with pytest.raises(ConfigError, match="at least one filter"):
        build_filters_report([], out_dir=tmp_path)
    with pytest.raises(ConfigError, match="own name"):
        build_filters_report([filter_by_name("D1")] * 2, out_dir=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_command_writes_the_report(tmp_path, capsys):
    config = tmp_path / "mine.toml"
    config.write_text(CONFIG, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["report", "filters", "--out", str(out), "--config", str(config)]) == 0
    printed = capsys.readouterr().out
    assert str(out / "report.html") in printed
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "slope5: bounds on" in text and "filters from mine.toml" in text
    assert str(tmp_path) not in text  # the page names the file, not the machine's folders
    table = pd.read_csv(out / "tables" / "noise_gains.csv", index_col="name")
    assert list(table.index) == ["D1", "D2", "slope5"]


def test_command_errors_are_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["report", "filters", "--out", str(out), "--kappa", "-1"]) == 2
    assert "kappa" in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(SystemExit):
        main(["report"])
