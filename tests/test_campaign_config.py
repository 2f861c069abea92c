"""The ``[campaign]`` table (axes, ranges, validation, stable keys) and ``workbench campaign``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from filters.errors import ConfigError
from workbench.campaign.spec import campaign_from_mapping
from workbench.cli import main

STUDY = {"duration": 1.0, "trajectories": ["T1"], "differentiations": ["D1"]}
CLI_CONFIG = """
[study]
duration = 1.0
trajectories = ["T1"]
differentiations = ["D1"]
[campaign]
uncertainties = ["U1"]
seeds = [0, 1]
"""


def campaign(table: dict, study: dict = STUDY):
    return campaign_from_mapping({"study": study, "campaign": table}, source="<test>")


def test_axes_are_crossed_and_default_to_the_study():
    runs = campaign({"seeds": {"start": 3, "count": 2}, "kappa": [1e-6, 2e-6]}).runs
    assert len(runs) == 2 * 2 * 2  # U1, U2 (the study's) x 2 kappa x 2 seeds
    assert {run.seed for run in runs} == {3, 4}
    assert {run.uncertainty_name for run in runs} == {"U1", "U2"}


def test_ranges_include_both_ends():
    """Reference: numpy.geomspace; tolerance 1e-12 relative (float formatting of the ends)."""
    runs = campaign(
        {"uncertainties": [], "percents": {"start": 5, "stop": 20, "num": 3}, "k": [2, 3]}
    ).runs
    assert sorted({run.uncertainty_name for run in runs}) == ["U12.5pct", "U20pct", "U5pct"]
    kappas = campaign(
        {
            "uncertainties": ["U1"],
            "kappa": {"start": 1e-6, "stop": 1e-4, "num": 3, "spacing": "log"},
        }
    ).runs
    np.testing.assert_allclose(
        [run.kappa for run in kappas], np.geomspace(1e-6, 1e-4, 3), rtol=1e-12
    )


def test_keys_are_stable_and_change_with_any_input():
    first, second = campaign({}).runs, campaign({}).runs
    assert [run.key for run in first] == [run.key for run in second]
    longer = replace(first[0], settings=replace(first[0].settings, duration=2.0))
    assert longer.key != first[0].key and longer.label == first[0].label
    assert len({run.key for run in first}) == len(first)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"kappa": [-1e-6]}, "campaign.kappa"),
        ({"seeds": {"count": 0}}, "campaign.seeds.count"),
        ({"trajectory": ["T1"]}, "unknown key campaign.trajectory"),
        ({"uncertainties": ["U9"]}, "'U9'"),
        ({"executor": "threads"}, "campaign.executor"),
        ({"observer_gains": [-1.0]}, r"campaign\.observer_gains: -1\.0 must be a positive"),
    ],
)
def test_bad_values_are_refused_with_the_key(table, message):
    with pytest.raises(ConfigError, match=message):
        campaign(table)


@pytest.mark.parametrize(
    "key", ["observer_gains", "observer_kappas", "detection_deadline", "kalman_intensities"]
)
def test_study_keys_campaigns_do_not_use_are_refused(key):
    with pytest.raises(ConfigError, match=rf"study\.{key} is not used by campaigns"):
        campaign({}, study=STUDY | {key: [30.0] if key != "detection_deadline" else 0.1})


def test_the_study_speed_reaches_every_run():
    runs = campaign({}, study=STUDY | {"speed": 2.0}).runs
    assert all(run.simulation().speed == 2.0 for run in runs)
    assert runs[0].key != campaign({}).runs[0].key  # the speed is part of the run's key


def test_dry_run_lists_the_runs(tmp_path, capsys):
    config = tmp_path / "campaign.toml"
    config.write_text(CLI_CONFIG)
    assert main(["campaign", str(config), "--dry-run", "--out", str(tmp_path / "out")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and all(line.startswith("todo  tx40_T1_U1_D1_") for line in lines[:2])
    assert "2 runs, 2 to compute" in lines[2]
    assert not (tmp_path / "out").exists()


def test_cli_runs_then_resumes(tmp_path, capsys):
    config = tmp_path / "campaign.toml"
    config.write_text(CLI_CONFIG)
    out = tmp_path / "out"
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 0
    assert "2 runs computed, 0 already done, 0 failed" in capsys.readouterr().out
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 2 * 6 and set(summary["seed"]) == {0, 1}
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 0
    assert "0 runs computed, 2 already done" in capsys.readouterr().out
    main(["campaign", str(config), "--dry-run", "--out", str(out)])
    assert capsys.readouterr().out.count("done  ") == 2


def test_an_external_fmu_swaps_in_for_the_built_in_plant(tmp_path):
    """Reference: the built-in tx40 plant; the same FMU given as an external ``[[campaign.fmu]]``
    file must give the same rows. Tolerance: none (exact, same FMU, same inputs)."""
    from fmus.build import build_plant_fmu
    from identification import load_robot
    from workbench.campaign import run_campaign

    fmu = build_plant_fmu(load_robot("tx40"), output=tmp_path / "arm.fmu")
    table = {"uncertainties": ["U1"], "robots": ["tx40"], "fmu": [{"path": str(fmu)}]}
    built_in, external = campaign(table).runs
    assert external.plant.fmu == str(fmu) and external.plant.tag == "arm"
    result = run_campaign((built_in, external), out=tmp_path / "out")
    rows = result.summary.drop(columns=["run", "fmu"])
    by_plant = [group.reset_index(drop=True) for _, group in rows.groupby(result.summary["fmu"])]
    pd.testing.assert_frame_equal(by_plant[0], by_plant[1], check_exact=True)


def test_cli_reports_a_failed_run_and_exits_with_1(tmp_path, capsys):
    config = tmp_path / "campaign.toml"
    config.write_text(CLI_CONFIG.replace("seeds = [0, 1]", 'robots = ["tx40", "nowhere.toml"]'))
    out = tmp_path / "out"
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 1
    printed = capsys.readouterr().out
    assert "1 runs computed, 0 already done, 1 failed" in printed
    assert "failed: nowhere_T1_U1_D1_" in printed and "nowhere.toml" in printed
