"""The detector FMU: valid FMI 2.0 co-simulation, accepted by ``fmu check``, equal to Python.

References: fmpy's own validation (:func:`fmpy.validation.validate_fmu`) for the archive and
the model description; the Python online detector (:class:`workbench.deploy.OnlineDetector`)
with the same k and persistence for the outputs. Tolerance: 1e-9 N·m on r and the threshold
(CasADi's generated C against the compiled library and numpy: measured ≤ 1e-13 N·m), the
alarms identical.
"""

from __future__ import annotations

import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmus import build_plant_fmu
from tests.helpers import assert_detector_fmu_matches, zero_text
from workbench.cli import main
from workbench.deploy import DetectorConfig, OnlineDetector, detector_parts
from workbench.deploy.cosim import cosimulate_with_detector
from workbench.simulation.runs import SimulationSettings, simulate_trajectory
from workbench.simulation.sensors import ExternalTorque

TOLERANCE = 1e-9
CASES = [
    ("rigid direct", 'kind = "direct"\npersistence = 2\nk = 2.5\n', False),
    ("elastic observer", 'robot = "tx40-elastic"\nmodel = "elastic"\nkind = "observer"\n', True),
]


@pytest.fixture(scope="module")
def records(tx40_model, elastic_model):
    settings = SimulationSettings(duration=1.2, ts=1e-3, speed=1.0, kappa=2e-5)
    collision = [ExternalTorque(axis=3, amplitude=10.0, start=0.8, duration=0.2)]
    return {
        model.elastic: simulate_trajectory(
            build_plant_fmu(model.robot, elastic=model.elastic), model, "T1", settings, collision
        )
        for model in (tx40_model, elastic_model)
    }


def rewritten(fmu: Path, target: Path, member: str, edit: Callable[[bytes], bytes]) -> Path:
    """A copy of ``fmu`` whose members starting with ``member`` went through ``edit``."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for item in source.infolist():
            data = source.read(item.filename)
            copy.writestr(item, edit(data) if item.filename.startswith(member) else data)
    return target


@pytest.mark.parametrize(("name", "text", "elastic"), CASES, ids=[c[0] for c in CASES])
def test_detector_fmu_is_valid_and_equals_the_python_detector(records, tmp_path, capsys, name,
                                                               text, elastic):  # fmt: skip
    config = tmp_path / "detector.toml"
    config.write_text(f"[detector]\nduration = 1.2\nkappa = 2e-5\n{text}")
    fmu = tmp_path / "detector.fmu"
    assert main(["detector", "build", str(config), "-o", str(fmu)]) == 0
    assert validate_fmu(str(fmu)) == []
    assert main(["fmu", "check", str(fmu)]) == 0
    assert "usable as the detector" in capsys.readouterr().out
    record = records[elastic]
    inputs = [record.q_meas, record.tau_m] + ([record.theta_meas] if elastic else [])
    parts = detector_parts(DetectorConfig.from_file(config))
    assert_detector_fmu_matches(fmu, parts, inputs, atol=TOLERANCE)


def test_fmu_check_refuses_a_detector_fmu_that_lacks_a_variable(tmp_path, capsys):
    """A detector FMU whose model description lacks a variable is refused, naming it."""
    config = tmp_path / "detector.toml"
    config.write_text("[detector]\nduration = 1.2\n")
    fmu = tmp_path / "detector.fmu"
    assert main(["detector", "build", str(config), "-o", str(fmu)]) == 0

    def renamed(data: bytes) -> bytes:
        return data.replace(b'name="threshold[2]"', b'name="limit[2]"')

    damaged = rewritten(fmu, tmp_path / "damaged.fmu", "modelDescription.xml", renamed)
    assert main(["fmu", "check", str(damaged)]) == 2
    assert "not usable as a detector: no Real output 'threshold[2]'" in capsys.readouterr().err


def test_fmu_check_of_a_detector_that_crashes_its_child_leaves_no_files(tmp_path, capsys,
                                                                          monkeypatch):  # fmt: skip
    """A detector FMU whose library's code is zeroed kills the child that steps it: ``fmu
    check`` refuses it with the child's exit status, and the child's extracted files, in a
    temporary folder of the command's own (:func:`fmus.extraction.run_with_own_scratch`), are
    gone."""
    config = tmp_path / "detector.toml"
    config.write_text("[detector]\nduration = 1.2\n")
    fmu = tmp_path / "detector.fmu"
    assert main(["detector", "build", str(config), "-o", str(fmu)]) == 0
    broken = rewritten(fmu, tmp_path / "broken.fmu", "binaries/", zero_text)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # this process's and, by
    monkeypatch.setenv("TMPDIR", str(scratch))  # default, its children's temporary folder
    assert main(["fmu", "check", str(broken)]) == 2
    assert "loading and stepping it failed: exit status -" in capsys.readouterr().err
    assert list(scratch.iterdir()) == [], "the crashed child's extracted files were left"


def test_plant_and_detector_fmus_cosimulated_in_one_loop(tx40_model, tmp_path):
    """The detector FMU stepped inside the closed loop gives the Python detector's outputs on
    the loop's own record (tolerance 1e-9 N·m, alarms identical)."""
    config = tmp_path / "detector.toml"
    config.write_text("[detector]\nduration = 1.2\nkappa = 2e-5\n")
    fmu = tmp_path / "detector.fmu"
    assert main(["detector", "build", str(config), "-o", str(fmu)]) == 0
    settings = SimulationSettings(duration=1.2, ts=1e-3, speed=1.0, kappa=2e-5)
    collision = [ExternalTorque(axis=3, amplitude=10.0, start=0.8, duration=0.2)]
    plant = build_plant_fmu(tx40_model.robot)
    out = cosimulate_with_detector(fmu, plant, tx40_model, "T1", settings, collision)
    python = OnlineDetector.from_config(DetectorConfig.from_file(config))
    expected = python.run(out.record.q_meas, out.record.tau_m)
    np.testing.assert_allclose(out.detection.residual, expected.residual, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(out.detection.threshold, expected.threshold, rtol=0,
                               atol=TOLERANCE)  # fmt: skip
    np.testing.assert_array_equal(out.detection.alarm, expected.alarm)
    assert out.detection.alarm[800:1000, 2].any(), "the collision on axis 3 is flagged"
