"""Figures of :mod:`reports.figures`: Fig. 1 (Bode) and time series with envelope bands, drawn
headless without pyplot, saved as valid PNG and SVG files."""

from __future__ import annotations

import io
import re
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest

import reports
from filters import filter_by_name, frequency_response
from filters.errors import ConfigError, DimensionError
from reports.figures import (
    Band,
    Panel,
    Span,
    bode_figure,
    figure_bytes,
    panels_figure,
    save_figure,
    time_series_figure,
)

PYPLOT_IMPORT = re.compile(
    r"(?:import|from)\s+matplotlib\.pyplot|from\s+matplotlib\s+import.*pyplot"
)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
OMEGA_C = 2 * np.pi * 110


@pytest.fixture(scope="module")
def responses():
    """D1 and D2 at the paper's settings, on a short grid (the figure's content, not its size)."""
    return [frequency_response(filter_by_name(n), n_points=60) for n in ("D1", "D2")]


def test_bode_figure_is_fig_one(responses):
    figure = bode_figure(responses, omega_c=OMEGA_C, title="Fig. 1")
    magnitude, phase = figure.axes
    assert magnitude.get_xscale() == "log" and phase.get_xscale() == "log"
    assert "dB" in magnitude.get_ylabel() and "deg" in phase.get_ylabel()
    assert "rad/s" in phase.get_xlabel()
    labels = magnitude.get_legend_handles_labels()[1]
    assert labels[0].startswith("$s$")
    assert sum("D1" in label for label in labels) == 2  # H and G
    assert any("omega_c" in label and "110 Hz" in label for label in labels)
    assert any("Nyquist" in label for label in labels)
    # The exact derivative's magnitude is 20·log10(ω) dB (reference: |jω| = ω), to 1e-12 dB.
    exact = magnitude.get_lines()[0]
    np.testing.assert_allclose(exact.get_ydata(), 20 * np.log10(exact.get_xdata()), atol=1e-12)
    assert figure.get_layout_engine() is not None


def test_bode_ratio_scale_and_without_discrete(responses):
    figure = bode_figure(responses[:1], scale="ratio", discrete=False)
    magnitude = figure.axes[0]
    assert magnitude.get_yscale() == "log"
    assert not any("G(e" in label for label in magnitude.get_legend_handles_labels()[1])
    with pytest.raises(DimensionError, match="at least one"):
        bode_figure([])


def test_time_series_figure_draws_bands_and_spans():
    timepts = 0.001 * np.arange(500)
    signal = 0.3 * np.sin(2 * np.pi * timepts)
    figure = time_series_figure(
        timepts,
        {"δτ^p (N·m)": signal},
        title="axis 1",
        ylabel="torque (N·m)",
        bands=[Band.symmetric(0.5 + 0 * timepts, label="±3σ_p"), Band(-1.0, 1.0, "static")],
        spans=[Span(0.1, 0.2, "collision")],
    )
    (ax,) = figure.axes
    assert ax.get_ylabel() == "torque (N·m)" and ax.get_xlabel() == "time t (s)"
    assert ax.get_legend_handles_labels()[1] == ["collision", "±3σ_p", "static", "δτ^p (N·m)"]
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), signal)
    assert len(figure_bytes(figure)) > 1000


def test_panels_share_time_and_check_lengths():
    timepts = np.linspace(0.0, 1.0, 11)
    panels = [Panel({"r": timepts}, ylabel=f"r{j} (N·m)", title=f"axis {j}") for j in (1, 3, 4)]
    figure = panels_figure(timepts, panels, title="Fig. 5")
    assert [ax.get_title() for ax in figure.axes] == ["axis 1", "axis 3", "axis 4"]
    with pytest.raises(DimensionError, match="one value per time point"):
        time_series_figure(timepts, {"bad": np.zeros(3)}, ylabel="x")
    with pytest.raises(DimensionError, match="at least one panel"):
        panels_figure(timepts, [])


def test_saved_files_are_valid_png_and_svg(tmp_path, responses):
    saved = save_figure(bode_figure(responses, omega_c=OMEGA_C), tmp_path, "bode")
    assert saved.png_path == tmp_path / "figures" / "bode.png"
    assert saved.png_path.read_bytes()[:8] == PNG_SIGNATURE == saved.png[:8]
    root = ElementTree.parse(saved.svg_path).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["bode.png", "bode.svg"]
    # Reproducible files: the same figure gives the same bytes (no date, fixed SVG ids).
    again = save_figure(bode_figure(responses, omega_c=OMEGA_C), tmp_path, "bode")
    assert again.png == saved.png
    with pytest.raises(ConfigError, match="figure name"):
        save_figure(bode_figure(responses), tmp_path, "../escape")


def test_a_held_layout_gives_matplotlibs_own_png(responses, tmp_path):
    """Reference: ``savefig`` with the constrained-layout engine left on (matplotlib lays the
    figure out in a draw of its own). The held layout must give the same bytes, lay the figure
    out once per save (PNG and SVG alike), at the PNG's resolution, and keep the engine for
    later draws."""
    timepts = np.linspace(0.0, 2.0, 400)
    panels = [
        Panel({"r": 1e-4 * np.sin(j * timepts)}, ylabel=f"r{j} (N·m)", title=f"axis {j}")
        for j in range(1, 4)
    ]

    def counted(figure):
        """The figure, its engine, and the list that its engine's runs append to."""
        engine, runs = figure.get_layout_engine(), []
        run = engine.execute

        def execute(laid_out):
            runs.append(laid_out.dpi)
            return run(laid_out)

        engine.execute = execute
        return figure, engine, runs

    for dpi in (72, 110):
        buffer = io.BytesIO()
        panels_figure(timepts, panels, title="panels").savefig(buffer, format="png", dpi=dpi)
        figure, engine, runs = counted(panels_figure(timepts, panels, title="panels"))
        assert figure_bytes(figure, dpi=dpi) == buffer.getvalue(), f"another PNG at {dpi} dpi"
        assert runs == [dpi], "not laid out once, at the PNG's resolution"
        assert figure.get_layout_engine() is engine
    figure, engine, runs = counted(bode_figure(responses, omega_c=OMEGA_C))
    saved = save_figure(figure, tmp_path, "bode")
    assert saved.svg_path is not None and runs == [150], "PNG and SVG not of one layout"
    assert figure.get_layout_engine() is engine


def test_figures_stay_out_of_pyplot(responses):
    """The reports never use pyplot (python-control imports it, so only its registry can be
    checked at run time): building figures leaves pyplot's figure list as it was."""
    for path in sorted(Path(reports.__file__).parent.glob("*.py")):
        assert PYPLOT_IMPORT.search(path.read_text(encoding="utf-8")) is None, path.name
    pyplot = sys.modules.get("matplotlib.pyplot")
    before = None if pyplot is None else pyplot.get_fignums()
    bode_figure(responses)
    time_series_figure([0.0, 1.0], {"x": [0.0, 1.0]}, ylabel="x (rad)")
    assert (None if pyplot is None else pyplot.get_fignums()) == before
