"""The closed loop's C path against its numpy path (the reference, written from the PID's
module docstring as one matrix product per step).

Reference: :meth:`_Loop._run_python` on the same plant FMU, trajectory, gains and seeded torque
noise; ideal encoders, so that no reading can round the other way. Tolerance: 1e-10 relative on
the torques over 5 s (measured ~3e-14: each step agrees to rounding), with the saturation and the
anti-windup engaged by a lowered τ_max.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fmus import build_plant_fmu
from identification import DynamicModel, load_robot
from workbench.simulation import closed_loop
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_robot
from workbench.simulation.native_loop import NativeLoop
from workbench.simulation.sensors import EncoderQuantization, TorqueNoise
from workbench.simulation.trajectories import PAPER_TRAJECTORIES

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = pytest.mark.xdist_group("test_native_loop")


@pytest.fixture(scope="module")
def tx40(compiled_cache):
    robot = load_robot("tx40")
    return DynamicModel(robot, evaluation="mapped"), build_plant_fmu(robot)


def _both_paths(fmu, config, monkeypatch):
    native = simulate_closed_loop(fmu, config)
    with monkeypatch.context() as patch:
        python_loop = lambda self, progress, monitor=None: self._run_python(progress, monitor)  # noqa: E731
        patch.setattr(closed_loop._Loop, "run", python_loop)
        python = simulate_closed_loop(fmu, config)
    return native, python


@pytest.mark.parametrize("noise", [None, TorqueNoise(0.5, seed=3)], ids=["exact", "noisy"])
def test_native_loop_equals_the_numpy_loop_with_saturation(noise, tx40, monkeypatch):
    assert NativeLoop.available()
    model, fmu = tx40
    gains = gains_from_robot(model)
    gains = replace(gains, tau_max=np.full(model.n, 20.0))  # axes 1–2 saturate at start-up
    config = ClosedLoopConfig(
        trajectory=PAPER_TRAJECTORIES["T1"],
        gains=gains,
        duration=5.0,
        quantization=EncoderQuantization(joint=0.0, motor=0.0),
        noise=noise,
    )
    native, python = _both_paths(fmu, config, monkeypatch)
    if noise is None:
        assert (np.abs(python.tau_m) == 20.0).any(), "the lowered τ_max must saturate"
    scale = np.abs(python.tau_m).max()
    np.testing.assert_allclose(native.tau_m, python.tau_m, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(native.q, python.q, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(native.q_meas, native.q)  # κ = 0: readings are positions


def test_native_loop_quantizes_like_the_sensor_model(tx40, monkeypatch):
    """Reference: the numpy path with the default κ over 2 s (no reading rounds the other way
    that early: measured equal to the last bit)."""
    model, fmu = tx40
    config = ClosedLoopConfig(
        trajectory=PAPER_TRAJECTORIES["T2"],
        gains=gains_from_robot(model),
        duration=2.0,
        quantization=EncoderQuantization(),
    )
    native, python = _both_paths(fmu, config, monkeypatch)
    np.testing.assert_array_equal(native.q_meas, python.q_meas)
    np.testing.assert_allclose(native.tau_m, python.tau_m, rtol=1e-12, atol=1e-12)
