"""Elastic-joint residuals fl1 (22) and fl2 (23) on the co-simulated tx40-elastic plant."""

from __future__ import annotations

import numpy as np
import pytest

from filters import filter_by_name
from filters.errors import ConfigError, ModelKindError
from fmus.build import build_plant_fmu
from identification import DynamicModel, load_robot
from workbench.detection.elastic import elastic_residual
from workbench.detection.elastic_envelopes import elastic_envelopes
from workbench.detection.uncertainty import U1, ParameterUncertainty, draw_uncertainty
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_robot
from workbench.simulation.sensors import DEFAULT_RESOLUTION, EncoderQuantization, ExternalTorque
from workbench.simulation.trajectories import SinusoidalTrajectory

SKIP = 200


@pytest.fixture(scope="module")
def elastic_run(elastic_model):
    robot = elastic_model.robot
    collision = ExternalTorque(axis=4, amplitude=1.0, start=1.0, duration=0.3)
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains_from_robot(elastic_model),
        duration=2.0,
        quantization=EncoderQuantization(joint=DEFAULT_RESOLUTION, motor=DEFAULT_RESOLUTION),
        collisions=(collision,),
    )
    return simulate_closed_loop(build_plant_fmu(robot, elastic=True), config)


@pytest.mark.parametrize("formulation", ["fl1", "fl2"])
def test_residual_is_external_torque_plus_error_terms(elastic_model, elastic_run, formulation):
    """r = τ_ext + δτ + δτ_Coulomb exactly (the plant is the model; 1e-9 N·m) on the rows where
    every joint and motor slides, and with exact parameters the parametric part vanishes
    (1e-12). The plant's Coulomb friction sticks (:mod:`fmus.wrapper_source`): on a row with
    an axis at rest it is the holding torque within ±F_s, not the model's F_s sign(0) = 0, so
    those rows (a few percent here) are left out of the identity."""
    uncertainty = draw_uncertainty(U1, elastic_model.base_names, elastic_model.base_values, seed=2)
    analysis, _, _ = elastic_residual(
        elastic_model, elastic_run, uncertainty, filter_by_name("D1"), formulation
    )
    sliding = np.all(elastic_run.qd != 0.0, axis=1) & np.all(elastic_run.thetad != 0.0, axis=1)
    assert sliding.mean() > 0.5
    np.testing.assert_allclose(
        analysis.residual[sliding],
        (elastic_run.tau_ext + analysis.exact_error + analysis.coulomb_error)[sliding],
        rtol=0,
        atol=1e-9,
    )
    values = elastic_model.base_values
    exact = ParameterUncertainty(
        "exact", elastic_model.base_names, values, np.zeros((values.size, values.size)), values
    )
    ideal, _, _ = elastic_residual(
        elastic_model, elastic_run, exact, filter_by_name("D1"), formulation
    )
    np.testing.assert_allclose(ideal.parametric_error, 0.0, atol=1e-12)


def test_fl1_position_term_is_within_its_quantization_bound(elastic_model, elastic_run):
    """|K*(δq − δθ)| ≤ K*(κ_q + κ_θ)/2 at every sample (two roundings of at most κ/2)."""
    uncertainty = draw_uncertainty(U1, elastic_model.base_names, elastic_model.base_values, seed=3)
    scheme = filter_by_name("D1")
    _, states, position = elastic_residual(elastic_model, elastic_run, uncertainty, scheme, "fl1")
    bounds = (np.abs(states.joint.qd[SKIP:]).max(0), np.abs(states.joint.qdd[SKIP:]).max(0))
    motor = (np.abs(states.motor.qd[SKIP:]).max(0), np.abs(states.motor.qdd[SKIP:]).max(0))
    env = elastic_envelopes(
        elastic_model,
        states,
        uncertainty,
        scheme,
        "fl1",
        timepts=elastic_run.timepts,
        joint_bounds=bounds,
        motor_bounds=motor,
        kappa_joint=DEFAULT_RESOLUTION,
        kappa_motor=DEFAULT_RESOLUTION,
    )
    assert np.all(np.abs(position) <= env.position * (1 + 1e-9))
    assert np.all(env.threshold() >= env.parametric + env.differentiation + env.position)


def test_rigid_model_is_refused_for_elastic_formulations(tx40_model, elastic_run):
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=4)
    with pytest.raises(ModelKindError, match="elastic model"):
        elastic_residual(tx40_model, elastic_run, uncertainty, filter_by_name("D1"), "fl1")


def test_elastic_model_of_a_rigid_file_is_refused():
    with pytest.raises(ConfigError, match="no elastic data"):
        DynamicModel(load_robot("tx40"), elastic=True)
