"""The Kalman detector in the study: its rows in every table, its findings stated from them, and
its bars in the head-to-head figure, on a small study (tx40, T1, U1, D1, 2 s, one swept κ); and its
link-side rows on the same small study of tx40-elastic.

References: the study's own tables (a finding's counts recomputed here from the comparison
table), and the consistency columns' ranges (rates in [0, 1], the state NEES's expectation
the state dimension).
"""

from __future__ import annotations

import numpy as np
import pytest

from reports.comparison_figure import comparison_figure
from workbench.study.config import StudyConfig
from workbench.study.run import run_study

CONFIG = """[study]
robot = "tx40"
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
duration = 2.0
monte_carlo_draws = 10
observer_gains = [30.0]
observer_kappas = [2.4e-5]
observer_speeds = []
kalman_intensities = [100.0]
[study.collision]
first = 0.3
spacing = 0.25
duration = 0.05
"""
LABEL = "kalman-rw-Q100"

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("test_study_kalman")]


@pytest.fixture(scope="module")
def study(compiled_cache):
    return run_study(StudyConfig.from_text(CONFIG, source="<kalman study>"))


def test_kalman_rows_in_every_table(study):
    """Six rows per table for the Kalman detector (one per axis), and in the comparison at the
    study's settings and at the swept κ."""
    for table in (study.summary, study.coverage, study.collision):
        assert sorted(table.loc[table["detector"] == LABEL, "axis"]) == list(range(1, 7))
    rows = study.comparison[study.comparison["detector"] == LABEL]
    assert sorted(rows["sweep"].unique()) == ["kappa", "none"] and len(rows) == 12


def test_kalman_coverage_columns(study):
    """The Kalman coverage rows hold rates in [0, 1], a positive NEES and whiteness figures."""
    rows = study.coverage[study.coverage["detector"] == LABEL]
    for column in ("outside_k_sigma_rate", "outside_k_sigma_rate_ideal", "outside_threshold_rate",
                   "nees_state_inside_95", "innovation_white_fraction"):  # fmt: skip
        assert rows[column].between(0.0, 1.0).all(), column
    assert (rows["nees_torque_mean"] > 0).all() and (rows["nees_state_expected"] == 18).all()


def test_kalman_findings_state_the_table(study):
    """The finding at the study's settings counts the axes where the Kalman detector's minimum
    detectable amplitude is below the best direct residual's, both without false alarms on the
    collision-free run, as the table has it."""
    table = study.comparison[study.comparison["sweep"] == "none"]
    clean = table[table["false_alarms_free"] == 0]
    direct = clean[clean["detector"].str.startswith("direct-")].groupby("axis")["min_detectable"]
    mine = clean[clean["detector"] == LABEL].set_index("axis")["min_detectable"]
    best = direct.min()
    shared = mine.index.intersection(best.index)
    below = int(np.count_nonzero(mine[shared] < best[shared]))
    line = next(f for f in study.findings if f.startswith(f"{LABEL}: at the study's settings"))
    assert f"below the best direct residual on {below} of {len(shared)} axes" in line
    assert any(f.startswith(f"{LABEL}: τ_ext outside ±kσ_τ̂") for f in study.findings)


def test_head_to_head_figure_has_the_kalman_bars(study):
    """The report's head-to-head figure draws the Kalman detector beside the other two."""
    figure = comparison_figure(study.comparison)
    labels = [text.get_text() for legend in figure.legends for text in legend.get_texts()]
    assert LABEL in labels and "direct-D1" in labels and "observer-K30" in labels


ELASTIC_CONFIG = """[study]
robot = "tx40-elastic"
model = "elastic"
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
duration = 2.0
monte_carlo_draws = 10
observer_gains = [30.0]
observer_kappas = []
observer_speeds = []
kalman_intensities = [100.0]
[study.collision]
first = 0.3
spacing = 0.25
duration = 0.05
"""


@pytest.fixture(scope="module")
def elastic_study(compiled_cache):
    return run_study(StudyConfig.from_text(ELASTIC_CONFIG, source="<elastic kalman study>"))


def test_elastic_study_has_the_link_side_rows(elastic_study):
    """tx40-elastic: six link-side Kalman rows in the summary, coverage and collision tables,
    no false alarm on the collision-free run (the summary's count), coverage rates in [0, 1]."""
    for table in (elastic_study.summary, elastic_study.coverage, elastic_study.collision):
        rows = table[table["detector"] == LABEL]
        assert sorted(rows["axis"]) == list(range(1, 7))
    summary = elastic_study.summary[elastic_study.summary["detector"] == LABEL]
    assert (summary["formulation"] == "link-side").all()
    assert (summary["false_alarm_samples"] == 0).all()
    coverage = elastic_study.coverage[elastic_study.coverage["detector"] == LABEL]
    assert coverage["outside_threshold_rate"].between(0.0, 1.0).all()
