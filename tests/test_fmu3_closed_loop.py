"""The closed loop and its faults on the FMI 3.0 plant FMU, against the FMI 2.0 one."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from fmus.build import build_plant_fmu
from fmus.errors import FMUNonFiniteError, FMUStatusError
from identification import DynamicModel, load_robot
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_model
from workbench.simulation.recording import ClosedLoopResult
from workbench.simulation.sensors import ExternalTorque, TorqueNoise
from workbench.simulation.trajectories import SinusoidalTrajectory


@pytest.fixture(scope="module")
def plants():
    """tx40 rigid plants, FMI 2.0 and 3.0, with the fault-injection parameters, and PID gains."""
    robot = load_robot("tx40")
    fmus = {
        version: build_plant_fmu(robot, fault_injection=True, fmi_version=version)
        for version in ("2.0", "3.0")
    }
    return fmus, gains_from_model(DynamicModel(robot, evaluation="mapped"))


def config(gains, duration: float = 1.0) -> ClosedLoopConfig:
    return ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains,
        duration=duration,
        noise=TorqueNoise(std=0.05, seed=3),
        collisions=(ExternalTorque(axis=2, amplitude=5.0, start=0.4, duration=0.2),),
    )


def test_closed_loop_on_fmi3_gives_the_fmi2_signals(plants):
    """Reference: the same closed loop on the FMI 2.0 FMU (same generated C, same controller,
    same seeded noise). Tolerance: exact (assert_frame_equal with check_exact=True)."""
    fmus, gains = plants
    frames = {v: simulate_closed_loop(fmus[v], config(gains)).to_frame() for v in fmus}
    assert len(frames["3.0"]) == 1000
    assert np.all(np.isfinite(frames["3.0"]["q1"]))
    pd.testing.assert_frame_equal(frames["3.0"], frames["2.0"], check_exact=True)


@pytest.mark.parametrize(("code", "name"), [(2, "Discard"), (3, "Error"), (4, "Fatal")])
def test_fmi3_injected_status_stops_the_run_with_the_signals_so_far(plants, code, name):
    fmus, gains = plants
    with pytest.raises(FMUStatusError) as caught:
        simulate_closed_loop(
            fmus["3.0"], config(gains, 0.3), parameters={"fault_time": 0.2, "fault_status": code}
        )
    error = caught.value
    assert (error.call, error.status, error.step) == ("fmi3DoStep", name, 200)
    assert error.time == pytest.approx(0.2, abs=1e-12)
    assert isinstance(error.signals, ClosedLoopResult)
    assert len(error.signals.to_frame()) == 200


def test_fmi3_nan_output_stops_the_run_at_the_first_nan_sample(plants):
    fmus, gains = plants
    with pytest.raises(FMUNonFiniteError) as caught:
        simulate_closed_loop(fmus["3.0"], config(gains, 0.3), parameters={"nan_time": 0.05})
    assert (caught.value.call, caught.value.status, caught.value.step) == (
        "fmi3GetFloat64",
        "NaN",
        50,
    )
    assert "q[1] is NaN" in str(caught.value)
