"""Direct residual and momentum observer head to head on the co-simulated tx40 (T1, U1)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from filters import filter_by_name
from fmus.build import build_plant_fmu
from workbench.detection import MomentumObserver, MomentumResidual, RigidResidual
from workbench.detection.coverage import observer_coverage_rows
from workbench.detection.uncertainty import U1, derived_seed, draw_uncertainty
from workbench.detection.verdicts import paper_collisions
from workbench.simulation import ExternalTorque, simulate_trajectory
from workbench.study.comparison import compare_detectors
from workbench.study.config import StudyConfig
from workbench.study.verdicts import comparison_verdicts, static_verdicts


@pytest.fixture(scope="module")
def cosim(tx40_model):
    config = StudyConfig(duration=4.0, monte_carlo_draws=20)
    fmu = build_plant_fmu(tx40_model.robot)
    collisions = paper_collisions(6, first=0.5, spacing=0.55, duration=0.3)
    external = [ExternalTorque(c.axis, c.amplitude, c.start, c.duration) for c in collisions]
    free = simulate_trajectory(fmu, tx40_model, "T1", config.simulation())
    hit = simulate_trajectory(fmu, tx40_model, "T1", config.simulation(), external)
    u = draw_uncertainty(
        U1, tx40_model.base_names, tx40_model.base_values, seed=derived_seed(0, "U1")
    )
    return config, collisions, free, hit, u


@pytest.mark.slow
def test_comparison_table_has_every_detector_and_axis(tx40_model, cosim):
    """One row per detector and axis, positive thresholds, a verdict per axis; the observer's
    predicted delays −ln(1 − h/F)/K_O are positive where finite (h < F)."""
    config, collisions, free, hit, u = cosim
    detectors = [RigidResidual(scheme, name) for name, scheme in config.filters().items()]
    detectors += [
        MomentumResidual(MomentumObserver(gain), filter_by_name("D1"), "D1") for gain in (10, 30)
    ]
    result = compare_detectors(
        detectors, tx40_model, (free, hit), u, config.analysis(), collisions,
        deadline=config.detection_deadline,
    )  # fmt: skip
    table = result.table
    assert set(table["detector"]) == {"direct-D1", "direct-D2", "observer-K10", "observer-K30"}
    assert len(table) == 4 * 6
    assert np.all(table["threshold_median"] > 0)
    assert any(line.startswith("axis 1:") for line in result.verdicts)
    observer = table[table["detector"] == "observer-K30"]
    onset = [c.amplitude for c in collisions]
    finite = observer["predicted_delay_s"] < np.inf
    assert np.all(observer["predicted_delay_s"][finite] > 0) and len(onset) == 6


@pytest.mark.slow
def test_observer_parametric_coverage_at_true_states_is_near_nominal(tx40_model, cosim):
    """At the true states Φ_O δχ is Gaussian with exactly σ_p: the sample rate outside ±3σ_p
    must come out near the nominal 0.27 %. Over 2000 seeded draws the mean over the 6 axes lies
    within 0.16 %–0.45 % (measured 0.20 %–0.33 % over six draw seeds, 1000 and 2000 draws; the
    observer's filtered regressor makes the samples of one draw strongly correlated, hence the
    many draws). A σ_p 10 % too large gives 0.07 %–0.14 %, one 10 % too small 0.58 %–0.78 %
    (measured with the same draws): both fail. Each axis below 2 % (an envelope 0.7× too narrow
    would give 3.6 %)."""
    config, _, free, _, u = cosim
    detector = MomentumResidual(MomentumObserver(30.0), filter_by_name("D1"), "D1")
    settings = replace(config.analysis(), settle_samples=200)
    output = detector.run(tx40_model, free, u, settings)
    rows = observer_coverage_rows(
        tx40_model, free, u, detector.observer, settings,
        computed=(output.analysis, output.envelopes), label=detector.label, draws=2000,
    )  # fmt: skip
    rates = np.array([row["outside_p_rate_true_states"] for row in rows])
    assert len(rows) == 6 and np.all(rates < 0.02)
    assert 0.0016 <= rates.mean() <= 0.0045, f"mean rate {rates.mean():.4%}"
    assert all(row["outside_d_rate"] == 0.0 for row in rows)


def test_verdicts_leave_out_detectors_with_false_alarms():
    """On a hand-made table where the detector with the lowest figures has false alarms on the
    collision-free run, the verdicts rank the others and name it as left out."""
    table = pd.DataFrame(
        {
            "detector": ["direct-D1", "observer-K30"] * 2,
            "axis": [1, 1, 2, 2],
            "min_detectable": [0.5, 0.8, 0.3, 0.9],
            "min_detectable_by_deadline": [0.5, 1.0, 0.3, 1.1],
            "deadline_s": 0.05,
            "detected": [True, True, True, True],
            "delay_s": [0.002, 0.03, 0.002, 0.03],
            "false_alarms_free": [4, 0, 0, 0],
            "false_alarms": [0, 0, 0, 0],
        }
    )
    verdicts = comparison_verdicts(table, ("direct-D1",))
    assert verdicts[0].startswith("axis 1: lowest minimum detectable amplitude 0.8 N·m with obs")
    assert "fastest detection 30 ms with observer-K30" in verdicts[0]
    assert verdicts[1].startswith("axis 2: lowest minimum detectable amplitude 0.3 N·m with dir")
    assert verdicts[2] == (
        "lowest minimum detectable amplitude per axis: observer-K30 on 1, direct-D1 on 1 of 2 "
        "axes (left out for false alarms: direct-D1 on axis 1)"
    )


def test_static_verdicts_name_the_axes_where_a_static_threshold_is_lower():
    collision = pd.DataFrame(
        {
            "detector": ["direct-D1"] * 2 + ["observer-K10"] * 2,
            "axis": [1, 2, 1, 2],
            "static_to_adaptive": [3.0, 0.5, 0.2, 0.4],
        }
    )
    assert static_verdicts(collision) == (
        "direct-D1: the best static threshold is below the adaptive one on axis 2 "
        "(static/adaptive 0.5); it holds only for this trajectory",
        "observer-K10: the best static threshold is below the adaptive one on axes 1, 2 "
        "(static/adaptive 0.2–0.4); it holds only for this trajectory",
    )
