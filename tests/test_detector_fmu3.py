"""The FMI 3.0 detector FMU: valid for fmpy, accepted by ``fmu check``, equal to Python, and in
the study's loop beside an FMI 3.0 plant.

References: fmpy's own validation (:func:`fmpy.validation.validate_fmu`) for the archive and the
model description; the Python online detector (:class:`workbench.deploy.OnlineDetector`) with
the same k and persistence, and the study's own direct residual on its collision record, for the
outputs. Tolerance: 1e-9 N·m on r and the threshold (CasADi's generated C against the compiled
library and numpy, as for the FMI 2.0 detector FMU), the alarms identical.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from filters.errors import ConfigError
from fmus import build_plant_fmu
from fmus.detector_fmu import build_detector_fmu
from fmus.detector_runner import DetectorFMU
from fmus.errors import FMUStatusError
from tests.helpers import assert_detector_fmu_matches
from workbench.bench.detector import benchmark_detector, format_detector_benchmark
from workbench.cli import main
from workbench.deploy import DetectorConfig, OnlineDetector, detector_parts
from workbench.deploy.codegen import detector_spec
from workbench.simulation.runs import SimulationSettings, simulate_trajectory
from workbench.simulation.sensors import ExternalTorque
from workbench.study.config import StudyConfig
from workbench.study.run import run_study

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = pytest.mark.xdist_group("test_detector_fmu3")

TOLERANCE = 1e-9
LAYOUTS = {"scalars": [], "arrays": ["--array-variables"]}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The FMI 3.0 detector FMUs (scalar and array variables) of one [detector] table."""
    folder = tmp_path_factory.mktemp("detector3")
    config = folder / "detector.toml"
    config.write_text("[detector]\nduration = 1.2\nkappa = 2e-5\npersistence = 2\n")
    fmus = {}
    for layout, flags in LAYOUTS.items():
        fmus[layout] = folder / f"detector_{layout}.fmu"
        command = ["detector", "build", str(config), "-o", str(fmus[layout])]
        assert main([*command, "--fmi-version", "3.0", *flags]) == 0
    return config, fmus


@pytest.fixture(scope="module")
def record(tx40_model):
    """A collision run of the tx40 on T1, co-simulated with its FMI 3.0 plant FMU."""
    settings = SimulationSettings(duration=1.2, ts=1e-3, speed=1.0, kappa=2e-5)
    collision = [ExternalTorque(axis=3, amplitude=10.0, start=0.8, duration=0.2)]
    plant = build_plant_fmu(tx40_model.robot, fmi_version="3.0")
    return simulate_trajectory(plant, tx40_model, "T1", settings, collision)


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_fmi3_detector_is_valid_and_equals_the_python_detector(built, record, capsys, layout):
    config, fmus = built
    fmu = fmus[layout]
    assert validate_fmu(str(fmu)) == []
    description = read_model_description(str(fmu))
    assert description.fmiVersion == "3.0"
    names = {v.name: v for v in description.modelVariables}
    assert names["alarm"].type == "Boolean" and names["persistence"].type == "Int32"
    assert ("r" in names) == (layout == "arrays") and ("r[6]" in names) == (layout == "scalars")
    assert main(["fmu", "check", str(fmu)]) == 0
    assert "FMI 3.0 detector FMU, 6 axes, rigid" in capsys.readouterr().out
    parts = detector_parts(DetectorConfig.from_file(config))
    assert_detector_fmu_matches(fmu, parts, [record.q_meas, record.tau_m], atol=TOLERANCE)


def test_fmi3_plant_and_fmi3_detector_in_the_study_loop(built, tx40_model, tmp_path):
    """``[study] fmu`` (an FMI 3.0 plant) and ``detector_fmu`` (an FMI 3.0 detector): the FMU's
    r and threshold equal the study's own direct residual on the same record."""
    plant = build_plant_fmu(tx40_model.robot, fmi_version="3.0", array_variables=True)
    study = {
        "duration": 1.2, "trajectories": ["T1"], "uncertainties": ["U1"],
        "differentiations": ["D1"], "observer_gains": [], "monte_carlo_draws": 2,
        "bounds_from": "reference", "kappa": 2e-5, "fmu": str(plant),
        "detector_fmu": str(built[1]["arrays"]),
        "collision": {"first": 0.3, "spacing": 0.15, "duration": 0.1},
    }  # fmt: skip
    result = run_study(StudyConfig.from_mapping({"study": study}))
    signals, run = result.detector_fmu, result.collision_run
    r = signals[[f"r{j}" for j in range(1, 7)]].to_numpy()
    threshold = signals[[f"threshold{j}" for j in range(1, 7)]].to_numpy()
    np.testing.assert_allclose(r, run.analysis.residual, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(threshold, run.envelopes.threshold(), rtol=0, atol=TOLERANCE)
    # The report's table: the FMU built with persistence 2, the study's alarms taken so too.
    table = result.detector_fmu_table
    assert list(table["axis"]) == [1, 2, 3, 4, 5, 6]
    assert (table["max_abs_r_diff_Nm"] <= TOLERANCE).all()
    assert (table["alarm_agreement"] == 1.0).all()
    beyond = np.abs(r) > threshold
    runs_of_two = beyond[1:] & beyond[:-1]  # row i: sample i + 1
    runs_of_two[:199] = False  # settle_time 0.2 s: no alarm before sample 200
    np.testing.assert_array_equal(table["fmu_alarm_samples"], runs_of_two.sum(axis=0))
    result.save(tmp_path / "out", tables="tables")
    assert (tmp_path / "out" / "tables" / "detector_fmu.csv").is_file()


def test_bad_fmi_options_are_refused(built, tmp_path, capsys):
    config = str(built[0])
    out = str(tmp_path / "d.fmu")
    assert main(["detector", "build", config, "-o", out, "--array-variables"]) == 2
    assert "--array-variables needs --fmi-version 3.0" in capsys.readouterr().err
    spec = detector_spec(OnlineDetector.from_config(DetectorConfig.from_file(config)))
    with pytest.raises(ConfigError, match=r"fmi_version must be '2\.0' or '3\.0', got '4\.0'"):
        build_detector_fmu(spec, fmi_version="4.0")


def test_workbench_run_reports_the_detector_fmu(built, tmp_path):
    """``workbench run`` with ``[study] detector_fmu``: ``tables/detector_fmu.csv`` and a section
    of report.html, per axis."""
    config = tmp_path / "study.toml"
    config.write_text(
        '[study]\nduration = 1.2\ntrajectories = ["T1"]\nuncertainties = ["U1"]\n'
        'differentiations = ["D1"]\nobserver_gains = []\nmonte_carlo_draws = 2\n'
        f'bounds_from = "reference"\nkappa = 2e-5\ndetector_fmu = "{built[1]["scalars"]}"\n'
        "[study.collision]\nfirst = 0.3\nspacing = 0.15\nduration = 0.1\n"
    )
    out = tmp_path / "report"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0
    table = pd.read_csv(out / "tables" / "detector_fmu.csv")
    assert len(table) == 6 and (table["max_abs_r_diff_Nm"] <= TOLERANCE).all()
    page = (out / "report.html").read_text()
    assert "Detector FMU in the loop" in page and "tables/detector_fmu.csv" in page


@pytest.mark.slow
def test_bench_detector_reports_the_fmi3_step_with_its_target():
    """The benchmark's figures, not timed here: the FMI 3.0 detector's step beside the FMI 3.0
    plant's, its ratio and whether the target (≤ 2× the plant) is met."""
    result = benchmark_detector(n_steps=200, repeats=1, log_seconds=0)
    assert result["detector_fmu3_do_step_us"] > 0 and result["plant_fmu3_do_step_us"] > 0
    ratio = result["detector_fmu3_do_step_us"] / result["plant_fmu3_do_step_us"]
    assert result["fmu3_ratio"] == pytest.approx(ratio, rel=1e-12)
    assert result["fmu3_target_met"] == (ratio <= 2.0)
    assert "fmi3DoStep" in format_detector_benchmark(result)


@pytest.mark.slow
def test_fmi3_elastic_observer_with_array_variables_equals_python(tmp_path):
    """The elastic observer (three input blocks, theta_meas too) as FMI 3.0 array variables,
    on 400 seeded samples (the equality holds for any inputs; a collision is not needed here)."""
    config = tmp_path / "detector.toml"
    config.write_text('[detector]\nrobot = "tx40-elastic"\nmodel = "elastic"\nkind = "observer"\n'
                      "duration = 1.2\nkappa = 2e-5\n")  # fmt: skip
    fmu = tmp_path / "elastic.fmu"
    command = ["detector", "build", str(config), "-o", str(fmu), "--fmi-version", "3.0"]
    assert main([*command, "--array-variables"]) == 0
    assert validate_fmu(str(fmu)) == []
    assert read_model_description(str(fmu)).modelVariables[3].name == "theta_meas"
    rng = np.random.default_rng(7)
    time = np.arange(400)[:, None] * 1e-3
    q = 0.3 * np.sin(2 * np.pi * 0.5 * time + rng.uniform(0, 1, 6))
    inputs = [q, rng.normal(0.0, 2.0, (400, 6)), q + rng.normal(0.0, 1e-4, (400, 6))]
    expected = OnlineDetector.from_config(DetectorConfig.from_file(config)).run(*inputs)
    instance = DetectorFMU(fmu)
    try:
        r, threshold, alarm = instance.run(*inputs)
    finally:
        instance.close()
    np.testing.assert_allclose(r, expected.residual, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(threshold, expected.threshold, rtol=0, atol=TOLERANCE)
    np.testing.assert_array_equal(alarm, expected.alarm)


def test_bad_parameters_and_inputs_surface_as_typed_faults(built):
    """k ≤ 0 is refused at initialization, naming k; a NaN input discards the step it is set
    for, naming the call, the status and the sample."""
    fmu = built[1]["arrays"]
    with pytest.raises(FMUStatusError, match=r"fmi3SetFloat64 returned Error while initializing "
                                             r"with k = -1.0"):  # fmt: skip
        DetectorFMU(fmu, k=-1.0)
    instance = DetectorFMU(fmu)
    q, tau = np.zeros((3, 6)), np.zeros((3, 6))
    q[2, 4] = np.nan
    try:
        with pytest.raises(FMUStatusError) as caught:
            instance.run(q, tau)
    finally:
        instance.close()
    assert (caught.value.call, caught.value.status, caught.value.step) == ("fmi3DoStep",
                                                                          "Discard", 2)  # fmt: skip
