"""``[study] detector_fmu``: the detector FMU stepped in the study's collision run.

Reference: the study's own direct residual on the same collision record
(``StudyResult.collision_run``), with the causal bounds of the planned trajectory on both sides
(``[study] bounds_from = "reference"``, ``[detector] bounds = "trajectory"``). Tolerance: 1e-9
N·m on r and the threshold (CasADi's generated C against the compiled library and numpy).
"""

from __future__ import annotations

import numpy as np
import pytest

from filters.errors import ConfigError
from workbench.cli import main
from workbench.study.config import StudyConfig
from workbench.study.run import run_study

STUDY = {
    "duration": 3.0, "trajectories": ["T1"], "uncertainties": ["U1"], "differentiations": ["D1"],
    "observer_gains": [], "monte_carlo_draws": 2, "bounds_from": "reference", "kappa": 2e-5,
    "collision": {"first": 0.5, "spacing": 0.4, "duration": 0.2},
}  # fmt: skip


@pytest.fixture(scope="module")
def detector_fmu(tmp_path_factory):
    folder = tmp_path_factory.mktemp("detector")
    (folder / "detector.toml").write_text("[detector]\nduration = 3.0\nkappa = 2e-5\n")
    fmu = folder / "detector.fmu"
    assert main(["detector", "build", str(folder / "detector.toml"), "-o", str(fmu)]) == 0
    return fmu


def test_detector_fmu_in_the_study_loop_equals_the_studys_residual(detector_fmu, tmp_path):
    config = StudyConfig.from_mapping({"study": STUDY | {"detector_fmu": str(detector_fmu)}})
    result = run_study(config)
    signals = result.detector_fmu
    run = result.collision_run
    r = signals[[f"r{j}" for j in range(1, 7)]].to_numpy()
    threshold = signals[[f"threshold{j}" for j in range(1, 7)]].to_numpy()
    np.testing.assert_allclose(r, run.analysis.residual, rtol=0, atol=1e-9)
    np.testing.assert_allclose(threshold, run.envelopes.threshold(), rtol=0, atol=1e-9)
    alarm = signals[[f"alarm{j}" for j in range(1, 7)]].to_numpy()
    expected = np.abs(r) > threshold
    expected[:200] = False  # the detector's settle_time, 0.2 s: no alarm while filters settle
    np.testing.assert_array_equal(alarm, expected)
    result.save(tmp_path / "out")
    assert (tmp_path / "out" / "signals" / "detector_fmu_collision.parquet").is_file()


def test_a_detector_fmu_of_another_ts_is_refused(detector_fmu):
    config = StudyConfig.from_mapping(
        {"study": STUDY | {"detector_fmu": str(detector_fmu), "ts": 2e-3}}, source="s.toml"
    )
    with pytest.raises(ConfigError, match=r"s.toml: study.detector_fmu = .* samples at 0.001 s"):
        run_study(config)


def test_a_campaign_refuses_fixed_per_axis_bounds(tmp_path, capsys):
    """A campaign with ``bounds_from = "axes"`` is refused before any run, naming the key."""
    config = tmp_path / "c.toml"
    lists = "v_max = [1.0, 1, 1, 1, 1, 1]\na_max = [2.0, 2, 2, 2, 2, 2]\n"
    config.write_text(f'[study]\nbounds_from = "axes"\n{lists}[campaign]\nseeds = [0]\n')
    assert main(["campaign", str(config), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    assert "study.bounds_from = 'axes': a campaign takes" in capsys.readouterr().err
