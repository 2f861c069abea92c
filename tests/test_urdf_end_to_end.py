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
from workbench.simulation.controller import (
    FASTEST_POLE_FRACTION_OF_NYQUIST,
    POSTURES_CHECKED,
    fastest_closed_loop_pole,
    gains_for_motion,
    gains_from_robot,
)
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


@pytest.mark.slow
def test_study_on_an_fmi3_array_plant_of_a_two_axis_urdf_arm_equals_the_built_in_one(
    tmp_path, compiled_cache
):
    """Reference: the study on the built-in FMI 2.0 plant of the same arm; the FMI 3.0 FMU with
    array variables, built by ``fmu build --tip``, gives the same tables exactly (same C)."""
    fmu = tmp_path / "arm3.fmu"
    command = ["fmu", "build", str(AWKWARD), "--tip", "link2", "--fmi-version", "3.0"]
    assert main([*command, "--array-variables", "-o", str(fmu)]) == 0
    with zipfile.ZipFile(fmu) as archive:
        description = ElementTree.fromstring(archive.read("modelDescription.xml"))
    assert description.get("fmiVersion") == "3.0"
    arrays = {v.get("name"): v.find("Dimension") for v in description.iter("Float64")}
    assert arrays["tau_m"] is not None and arrays["tau_m"].get("start") == "2"
    tables = {}
    for plant in ("built-in", "fmi3"):
        config = tmp_path / f"{plant}.toml"
        head = 'tip = "link2"\n' + (f'fmu = "{fmu.as_posix()}"\n' if plant == "fmi3" else "")
        text = STUDY.format(robot=AWKWARD.as_posix(), duration=2.2)
        config.write_text(text.replace("[study]\n", "[study]\n" + head, 1))
        out = tmp_path / plant
        assert main(["study", str(config), "--out", str(out), "--quiet"]) == 0
        tables[plant] = [pd.read_csv(out / name) for name in ("summary.csv", "collision.csv")]
    for ours, theirs in zip(tables["built-in"], tables["fmi3"], strict=True):
        pd.testing.assert_frame_equal(ours, theirs, check_exact=True)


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


@pytest.mark.parametrize("robot_name", ["tx40", "puma560", "tx40-elastic"])
@pytest.mark.parametrize("trajectory", ["T1", "T2"])
def test_gains_for_the_paper_trajectories_are_the_derived_ones(robot_name, trajectory):
    """Reference: :func:`gains_from_robot` at home, bit for bit (the study's numbers unchanged)."""
    model = DynamicModel(load_robot(robot_name), evaluation="mapped")
    home = home_posture(model.robot)
    reference = robot_trajectory(trajectory, model.robot)
    ours = gains_for_motion(model, reference, duration=12.0, ts=1e-3, q=home)
    derived = gains_from_robot(model, q=home)
    for field in ("kp", "ki", "kd", "tracking_time"):
        np.testing.assert_array_equal(getattr(ours, field), getattr(derived, field))


def test_gains_of_a_strongly_coupled_arm_are_slowed_to_the_sampling_limit():
    """Reference: the coupled loop's poles (companion matrix) at the motion's postures; the
    fastest one on 0.5·π/ts to 1e-9 relative, where the 10 Hz gains put it beyond π/ts (awkward arm,
    2 axes, no rotor inertia, on a wide sinusoid)."""
    from workbench.simulation.trajectories import SinusoidalTrajectory

    model = DynamicModel(load_robot(AWKWARD, tip="link2"), evaluation="mapped")
    motion = SinusoidalTrajectory(amplitude=[1.5, 2.5], frequency=[0.3, 0.5])
    postures = motion.sample(np.linspace(0.0, 10.0, POSTURES_CHECKED)).q
    derived = gains_from_robot(model)
    assert max(fastest_closed_loop_pole(model, derived, q) for q in postures) > np.pi / 1e-3
    slowed = gains_for_motion(model, motion, duration=10.0, ts=1e-3)
    fastest = max(fastest_closed_loop_pole(model, slowed, q) for q in postures)
    np.testing.assert_allclose(fastest, FASTEST_POLE_FRACTION_OF_NYQUIST * np.pi / 1e-3, rtol=1e-9)
    assert np.all(slowed.kp < derived.kp)


@pytest.mark.slow
@pytest.mark.parametrize("tip", ["link2", "link3"])
def test_identification_on_a_small_coupled_arm_recovers_the_base_parameters(
    tip, tmp_path, compiled_cache
):
    """Reference: the true base parameters of the co-simulated plant; at least 90 % within 3σ
    (measured: 15 of 15 for 2 axes, 25 of 25 for 3, largest errors 1.2σ and 1.7σ; with the
    10 Hz gains not slowed, 2 of 15)."""
    out = tmp_path / "identify"
    if tip == "link2":  # the [identify] table's keys
        config = tmp_path / "identify.toml"
        config.write_text(f'[identify]\nrobot = "{AWKWARD.as_posix()}"\ntip = "{tip}"\n')
        command = ["identify", str(config)]
    else:  # the command line's
        command = ["identify", "--robot", str(AWKWARD), "--tip", tip]
    assert main([*command, "--out", str(out), "--quiet"]) == 0
    estimate = pd.read_csv(out / "estimate.csv")
    within = np.abs(estimate["error"]) <= 3.0 * estimate["std"]
    assert within.mean() >= 0.9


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
