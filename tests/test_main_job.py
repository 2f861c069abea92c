"""The main job ``workbench run`` and its report, on a small configuration."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest

from filters.errors import ConfigError
from workbench.cli import main
from workbench.main_job import DEFAULT_CONFIG, config_from_text
from workbench.study_config import StudyConfig

SMALL = """
[study]
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
duration = 4.0
monte_carlo_draws = 5
[study.collision]
first = 0.5
spacing = 0.55
duration = 0.3
"""


def test_printed_default_config_is_the_default(capsys):
    assert main(["run", "--print-config"]) == 0
    printed = capsys.readouterr().out
    assert printed == DEFAULT_CONFIG
    parsed = config_from_text(printed, source="printed")
    assert dataclasses.replace(parsed, source="<default>") == StudyConfig()


def test_unknown_key_is_refused_with_its_path(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text("[study]\nrobots = 'tx40'\n")
    assert main(["run", str(path), "--quiet"]) == 2
    assert "unknown key study.robots" in capsys.readouterr().err
    with pytest.raises(ConfigError, match=r"study\.k = -1\.0 must be ≥ 0"):
        config_from_text("[study]\nk = -1.0\n", source="text")


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    config = folder / "run.toml"
    config.write_text(SMALL)
    assert main(["run", str(config), "--out", str(folder / "report"), "--quiet"]) == 0
    return folder / "report"


def test_report_is_self_contained_with_every_part(report_dir):
    html = (report_dir / "report.html").read_text()
    for heading in (
        "Findings",
        "Frequency responses (Fig. 1)",
        "Noise-variance gains (Table I)",
        "Uncertainty-induced errors",
        "Detection",
        "Provenance",
    ):
        assert heading in html
    assert "http://" not in html and "https://" not in html
    assert html.count("data:image/png;base64,") >= 4  # Fig. 1, δτ^p, δτ^d, Fig. 5
    assert "1.00e+05" in html and "1.98e+10" in html  # Table I as printed in the paper


def test_figures_and_tables_are_written(report_dir):
    figures = {path.name for path in (report_dir / "figures").iterdir()}
    for stem in (
        "bode",
        "errors_T1_U1_D1_p",
        "errors_T1_U1_D1_d",
        "residual_collision",
        "comparison",
    ):
        assert f"{stem}.png" in figures and f"{stem}.svg" in figures
    for path in (report_dir / "figures").glob("*.png"):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    collision = pd.read_csv(report_dir / "tables" / "collision.csv")
    assert list(collision["axis"]) == [1, 2, 3, 4, 5, 6]
    assert (report_dir / "summary.csv").exists() and (report_dir / "signals").is_dir()


def test_run_prints_a_verdict_per_axis(tmp_path, capsys):
    config = tmp_path / "run.toml"
    config.write_text(SMALL)
    assert main(["run", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "report:" in out and out.count("axis ") == 6
