"""Faults stop a run with a typed error naming the call, the status and the time, and carry
the signals recorded before."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.build import build_plant_fmu
from fmus.errors import FMUFault, FMUNonFiniteError, FMUStatusError
from identification import DynamicModel, load_robot
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_model
from workbench.simulation.recording import ClosedLoopResult
from workbench.simulation.sensors import ExternalTorque
from workbench.simulation.trajectories import SinusoidalTrajectory


@pytest.fixture(scope="session")
def faulty_plant():
    """The tx40 rigid plant with the fault-injection parameters, built once."""
    fmu = build_plant_fmu(load_robot("tx40"), fault_injection=True)
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains_from_model(DynamicModel(load_robot("tx40"), evaluation="mapped")),
        duration=0.5,
    )
    return fmu, config


@pytest.mark.parametrize(("code", "name"), [(2, "Discard"), (3, "Error"), (4, "Fatal")])
def test_injected_status_stops_the_run_with_the_signals_so_far(faulty_plant, code, name):
    fmu, config = faulty_plant
    with pytest.raises(FMUStatusError) as caught:
        simulate_closed_loop(fmu, config, parameters={"fault_time": 0.2, "fault_status": code})
    error = caught.value
    assert (error.call, error.status, error.step) == ("fmi2DoStep", name, 200)
    assert error.time == pytest.approx(0.2, abs=1e-12)
    assert "fmi2DoStep" in str(error) and name in str(error) and "t = 0.2 s" in str(error)
    assert isinstance(error.signals, ClosedLoopResult)
    assert len(error.signals.to_frame()) == 200
    assert np.all(np.isfinite(error.signals.q))


def test_nan_output_stops_the_run_at_the_first_nan_sample(faulty_plant):
    fmu, config = faulty_plant
    with pytest.raises(FMUNonFiniteError) as caught:
        simulate_closed_loop(fmu, config, parameters={"nan_time": 0.05})
    error = caught.value
    assert (error.call, error.status, error.step) == ("fmi2GetReal", "NaN", 50)
    assert "q[1] is NaN" in str(error)
    assert len(error.signals.timepts) == 50
    assert isinstance(error, ArithmeticError) and isinstance(error, FMUFault)


def test_diverging_state_is_discarded_by_the_plant(faulty_plant):
    """A torque of 1e300 N·m overflows the state: the plant's fmi2DoStep returns Discard."""
    fmu, config = faulty_plant
    config = ClosedLoopConfig(
        trajectory=config.trajectory,
        gains=config.gains,
        duration=0.5,
        collisions=(ExternalTorque(axis=2, amplitude=1e300, start=0.1, duration=0.1),),
    )
    with pytest.raises(FMUStatusError) as caught:
        simulate_closed_loop(fmu, config)
    assert (caught.value.call, caught.value.status) == ("fmi2DoStep", "Discard")
    assert 100 <= caught.value.step < 200
