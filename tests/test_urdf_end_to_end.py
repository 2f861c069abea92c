"""URDF robots of any n through the plant FMU and the study; the TX40's defaults unchanged.

References: the TX40's T1/T2 and PID gains before the robot-derived defaults (the paper's
trajectories, gains on M at q = 0) compared bit for bit; the FMU's variables against the naming
convention of design.md (``tau_m[1..n]`` …); the study's tables against the robot's n.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fmus import build_plant_fmu
from identification import DynamicModel, load_robot
from identification.defaults import home_posture, study_amplitudes, study_frequencies
from workbench.cli import main
from workbench.commands.robots import fastest_closed_loop_pole
from workbench.simulation.controller import gains_from_robot
from workbench.simulation.runs import robot_trajectory
from workbench.simulation.trajectories import PAPER_TRAJECTORIES

AWKWARD = Path(__file__).parent / "robots" / "awkward_arm.urdf"


def _needs_robot_data():
    pytest.importorskip("pinocchio")  # the test extra brings both
    try:
        load_robot("panda")
    except Exception as error:
        pytest.skip(f"example-robot-data is not installed ({error})")


@pytest.mark.parametrize("robot_name", ["tx40", "puma560", "tx40-elastic"])
def test_catalog_dh_robots_keep_the_paper_trajectories(robot_name):
    robot = load_robot(robot_name)
    timepts = np.arange(0.0, 3.0, 1e-3)
    for name, paper in PAPER_TRAJECTORIES.items():
        ours, theirs = robot_trajectory(name, robot).sample(timepts), paper.sample(timepts)
        for field in ("q", "qd", "qdd"):
            np.testing.assert_array_equal(getattr(ours, field), getattr(theirs, field))


def test_tx40_gains_at_home_are_those_at_zero(tx40_model):
    at_home = gains_from_robot(tx40_model, q=home_posture(tx40_model.robot))
    at_zero = gains_from_robot(tx40_model)
    np.testing.assert_array_equal(at_home.kp, at_zero.kp)
    np.testing.assert_array_equal(at_home.kd, at_zero.kd)


def test_defaults_keep_a_panda_trajectory_inside_its_limits():
    """Reference: the URDF's limits; T1 over a full period of its slowest axis."""
    _needs_robot_data()
    robot = load_robot("panda")
    assert study_frequencies(7)[-1] == 0.65
    sample = robot_trajectory("T1", robot).sample(np.arange(0.0, 5.0, 1e-3))
    limits = robot.q_limits
    assert np.all(sample.q >= limits[:, 0]) and np.all(sample.q <= limits[:, 1])
    assert np.all(np.abs(sample.qd).max(axis=0) <= 0.5 * robot.qd_max + 1e-12)
    np.testing.assert_array_equal(study_amplitudes(robot), np.full(7, 0.2))


def _fmu_variables(path: Path) -> set[str]:
    with zipfile.ZipFile(path) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    return {variable.get("name") for variable in root.iter("ScalarVariable")}


@pytest.mark.slow
@pytest.mark.parametrize(("tip", "n"), [("link2", 2), ("link3", 3)])
def test_plant_fmu_of_a_small_urdf_arm_has_n_of_each_variable(tip, n, compiled_cache):
    robot = load_robot(AWKWARD, tip=tip)
    names = _fmu_variables(build_plant_fmu(robot))
    for block in ("tau_m", "tau_ext", "q", "qd", "qdd", "q0"):
        assert {f"{block}[{j}]" for j in range(1, n + 1)} <= names
        assert f"{block}[{n + 1}]" not in names


STUDY = """[study]
robot = "{robot}"
duration = {duration}
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
monte_carlo_draws = 5
observer_gains = [30.0]
observer_kappas = []
observer_speeds = []
[study.collision]
first = 0.5
spacing = 0.6
duration = 0.3
"""


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "ur5", "awkward-n2"])
def test_study_runs_end_to_end_on_urdf_robots(robot, tmp_path, compiled_cache):
    if robot == "awkward-n2":
        (tmp_path / "arm.toml").write_text(f'urdf = "{AWKWARD.as_posix()}"\ntip = "link2"\n')
        name, n = str(tmp_path / "arm.toml"), 2
    else:
        _needs_robot_data()
        name, n = robot, load_robot(robot).n
    config = tmp_path / "study.toml"
    config.write_text(STUDY.format(robot=name, duration=1.0 + 0.6 * n))
    assert main(["study", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert sorted(summary["axis"].unique()) == list(range(1, n + 1))
    collision = pd.read_csv(tmp_path / "out" / "collision.csv")
    assert sorted(collision["axis"].unique()) == list(range(1, n + 1))
    assert np.isfinite(summary["threshold_max"]).all()


def test_dynamic_model_of_a_two_axis_urdf_arm():
    """n = 2: the model, its base parameters and M positive definite at random states."""
    model = DynamicModel(load_robot(AWKWARD, tip="link2"), evaluation="mapped")
    q = np.random.default_rng(3).uniform(-1.5, 1.5, size=(20, 2))
    assert np.all(np.linalg.eigvalsh(model.mass_matrix(q)) > 0.0)
    assert model.n == 2 and model.regressor(q, q, q).shape == (20, 2, model.n_b)


@pytest.mark.parametrize("robot_name", ["panda", "ur5"])
def test_catalog_urdf_robots_default_loop_is_as_fast_as_the_tx40s(robot_name, tx40_model):
    """Reference: the TX40's coupled closed loop at home (263 rad/s); within 1.5 times it."""
    _needs_robot_data()
    model = DynamicModel(load_robot(robot_name), evaluation="mapped")
    home = home_posture(model.robot)
    fastest = fastest_closed_loop_pole(model, gains_from_robot(model, q=home), home)
    tx40 = fastest_closed_loop_pole(tx40_model, gains_from_robot(tx40_model), np.zeros(6))
    np.testing.assert_allclose(tx40, 263.26, rtol=1e-3)
    assert fastest < 1.5 * tx40


@pytest.mark.slow
def test_identification_on_panda_recovers_the_base_parameters(tmp_path, compiled_cache):
    """Reference: the true base parameters of the co-simulated plant (seeded noise, κ, excitation):
    δχᵀ Σ⁻¹ δχ inside χ²(n_b)'s two-sided 99.9 % band (n_b = 62: [32, 105]), so that neither a Σ
    too small nor one too large passes (the one-sided "≥ 90 % within 3σ" it replaces measured 62
    of 62)."""
    _needs_robot_data()
    from identification.estimate import Estimate
    from tests.test_identify_pipeline import assert_chi2_consistent

    out = tmp_path / "identify"
    assert main(["identify", "--robot", "panda", "--out", str(out), "--quiet"]) == 0
    estimate = Estimate.load(out / "estimate.json")
    assert len(estimate.values) == DynamicModel(load_robot("panda"), evaluation="mapped").n_b
    assert_chi2_consistent([estimate])


@pytest.mark.slow
def test_campaign_runs_panda_and_ur5_side_by_side(tmp_path, compiled_cache):
    _needs_robot_data()
    config = tmp_path / "campaign.toml"
    config.write_text(
        "[study]\nduration = 2.0\nmonte_carlo_draws = 5\n[campaign]\n"
        'robots = ["panda", "ur5"]\ntrajectories = ["T1"]\nuncertainties = ["U1"]\n'
        'differentiations = ["D1"]\nseeds = [0]\nobserver_gains = [30.0]\n'
    )
    out = tmp_path / "out"
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 0
    axes = pd.read_csv(out / "summary.csv").groupby("robot")["axis"].max().to_dict()
    assert axes == {"panda": 7, "ur5": 6}
