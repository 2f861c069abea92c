"""The FMI 3.0 plant FMU: it builds, validates, loads in fmpy's FMU3Slave, steps exactly like the
FMI 2.0 FMU (both run the same generated C), replays states, and its stubs fail cleanly."""

from __future__ import annotations

import ctypes
import logging
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from numpy.testing import assert_array_equal

from filters.errors import ConfigError
from fmus.build import build_plant_fmu, plant_sources, platform_folder
from fmus.check import check_fmu
from fmus.driver import FMUDriver
from fmus.errors import FMUStatusError
from fmus.fmi3_stubs import stub_names
from identification import load_robot

Q0 = np.array([0.1, -0.4, 0.6, 0.2, -0.3, 0.5])
TS = 1e-3


@pytest.fixture(scope="module")
def plants():
    """The tx40 rigid plant as FMI 2.0 and FMI 3.0 FMUs, built once into the test cache."""
    robot = load_robot("tx40")
    return {
        "2.0": build_plant_fmu(robot),
        "3.0": build_plant_fmu(robot, fmi_version="3.0"),
    }


def torque_sequence(n_steps: int, n: int) -> np.ndarray:
    """Seeded torques (N·m) that move every axis."""
    rng = np.random.default_rng(4)
    return 5.0 * np.sin(np.outer(np.arange(n_steps) * TS, rng.uniform(2, 9, n))) + rng.normal(
        0.0, 1.0, (n_steps, n)
    )


def run_open_loop(path, tau, tau_ext=None) -> np.ndarray:
    n_steps, n = tau.shape
    start = {f"q0[{j + 1}]": value for j, value in enumerate(Q0)}
    with FMUDriver(path, n_steps=n_steps, ts=TS, start_values=start) as driver:
        driver.inputs[:, :n] = tau
        if tau_ext is not None:
            driver.inputs[:, n:] = tau_ext
        for k in range(n_steps):
            driver.step(k)
        return driver.outputs.copy()


def test_fmi3_fmu_passes_fmpy_validation(plants):
    assert validate_fmu(str(plants["3.0"])) == []


def test_fmi3_model_description_has_the_structured_float64_variables(plants):
    description = read_model_description(str(plants["3.0"]))
    assert description.fmiVersion == "3.0"
    assert description.coSimulation.canGetAndSetFMUstate
    variables = {v.name: v for v in description.modelVariables}
    assert (variables["tau_m[1]"].type, variables["tau_m[1]"].causality) == ("Float64", "input")
    assert (variables["q[6]"].unit, variables["qdd[3]"].unit) == ("rad", "rad/s2")
    assert variables["time"].causality == "independent"
    assert variables["substeps"].type == "Int32"
    references = [v.valueReference for v in description.modelVariables]
    assert len(set(references)) == len(references)
    with zipfile.ZipFile(plants["3.0"]) as archive:
        assert f"binaries/{platform_folder('3.0')}/tx40_rigid_plant.so" in archive.namelist()


def test_fmi_version_is_part_of_the_cache_key():
    robot = load_robot("tx40")
    digests = {plant_sources(robot, fmi_version=v).digest for v in ("2.0", "3.0")}
    assert len(digests) == 2
    with pytest.raises(ConfigError, match="fmi_version"):
        plant_sources(robot, fmi_version="1.0")


def test_fmi3_open_loop_equals_the_fmi2_open_loop(plants):
    """Reference: the FMI 2.0 FMU, which compiles the same generated plant C and RK4. Tolerance:
    bit-identical (assert_array_equal) over 300 steps: only the FMI layer differs."""
    tau = torque_sequence(300, 6)
    tau_ext = np.zeros_like(tau)
    tau_ext[100:150, 2] = 3.0
    assert_array_equal(
        run_open_loop(plants["3.0"], tau, tau_ext), run_open_loop(plants["2.0"], tau, tau_ext)
    )


def test_fmi3_ctypes_path_steps_exactly_like_the_compiled_stepper(plants, monkeypatch):
    tau = torque_sequence(100, 6)
    native = run_open_loop(plants["3.0"], tau)
    monkeypatch.setattr("fmus.fmi_calls.stepper3_function", lambda: None)
    assert_array_equal(run_open_loop(plants["3.0"], tau), native)


def test_fmi3_state_get_and_set_replays_exactly(plants):
    """fmi3GetFMUState / fmi3SetFMUState; reference: the first pass over the same inputs."""
    tau = torque_sequence(80, 6)
    with FMUDriver(plants["3.0"], n_steps=80) as driver:
        driver.inputs[:, :6] = tau
        for k in range(40):
            driver.step(k)
        state = driver.get_state()
        for k in range(40, 80):
            driver.step(k)
        first = driver.outputs[41:].copy()
        driver.set_state(state)
        for k in range(40, 80):
            driver.step(k)
        driver.free_state(state)
        assert_array_equal(driver.outputs[41:], first)


def test_check_reports_the_fmi3_fmu_as_usable(plants):
    check = check_fmu(plants["3.0"])
    assert check.usable, check.format()
    assert (check.fmi_version, check.n_axes, check.elastic) == ("3.0", 6, False)
    assert check.capabilities["canGetAndSetFMUstate"]
    assert "FMI 3.0 co-simulation" in check.format()


def test_every_stub_is_exported_and_fails_with_error(plants):
    with FMUDriver(plants["3.0"], n_steps=1) as driver:
        dll = driver._fmu.dll
        missing = [name for name in stub_names() if not hasattr(dll, name)]
        assert missing == []
        enter_event_mode = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)(
            ctypes.cast(dll.fmi3EnterEventMode, ctypes.c_void_p).value
        )
        assert enter_event_mode(driver._fmu.component) == 3  # fmi3Error


def test_stub_error_status_surfaces_as_the_typed_fault(plants, caplog):
    """The driver's cached fmi3DoStep pointer is swapped for a stub (fmi3EnterStepMode, which
    reads only its first argument): its fmi3Error stops the step with FMUStatusError, and the
    stub's log message reaches :mod:`logging`."""
    with FMUDriver(plants["3.0"], n_steps=10) as driver:
        for k in range(3):
            driver.step(k)
        stub = ctypes.cast(driver._fmu.dll.fmi3EnterStepMode, ctypes.c_void_p).value
        driver._stepper.do_step = stub
        with (
            caplog.at_level(logging.ERROR, logger="fmus.fmi3_slave"),
            pytest.raises(FMUStatusError) as caught,
        ):
            driver.step(3)
    error = caught.value
    assert (error.call, error.status, error.step) == ("fmi3DoStep", "Error", 3)
    assert error.time == pytest.approx(3e-3, abs=1e-15)
    assert "fmi3EnterStepMode: not provided" in caplog.text


def test_initialization_error_is_typed(plants):
    with pytest.raises(FMUStatusError) as caught:
        FMUDriver(plants["3.0"], n_steps=10, start_values={"substeps": 0})
    assert (caught.value.call, caught.value.status) == ("fmi3SetInt32", "Error")


def test_fmu_build_command_writes_an_fmi3_fmu(tmp_path, capsys):
    """``workbench fmu build tx40 --fmi-version 3.0 -o FILE`` writes an FMU that fmpy reads as
    FMI 3.0 co-simulation."""
    import fmpy

    from workbench.cli import main

    target = tmp_path / "tx40-fmi3.fmu"
    assert main(["fmu", "build", "tx40", "--fmi-version", "3.0", "-o", str(target)]) == 0
    description = fmpy.read_model_description(str(target))
    assert description.fmiVersion == "3.0" and description.coSimulation is not None
    assert target.stat().st_mode & 0o777 == 0o644  # shared like the reports, not private
