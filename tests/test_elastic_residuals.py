"""Elastic-joint residuals fl1 (22) and fl2 (23) on the co-simulated tx40-elastic plant."""

from __future__ import annotations

from types import SimpleNamespace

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


TS = 1e-3
OMEGA = 2 * np.pi * np.array([0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
SETTLE = 50  # samples: the filters start at rest while the motion starts


@pytest.fixture(scope="module")
def sinusoidal_record(elastic_model):
    """Link and motor each one sinusoid per axis, tracked perfectly, quantized encoders:
    q = 0.2 sin ωt, θ = 0.2002 sin ωt (a deflection in phase), τ_m the motor equation (3) and
    τ_ext the link equation (2) they need (analytic derivatives). The motion the worst-case
    bounds of Section III-C-b are made for (a sinusoid of known v_max, a_max per encoder)."""
    t = np.arange(0.0, 4.0, TS)
    arg = OMEGA * t[:, None]
    motion = {}
    for name, amplitude in (("q", 0.2), ("theta", 0.2002)):
        motion[name] = amplitude * np.sin(arg)
        motion[f"{name}d"] = amplitude * OMEGA * np.cos(arg)
        motion[f"{name}dd"] = -amplitude * OMEGA**2 * np.sin(arg)
    m = elastic_model
    return SimpleNamespace(
        timepts=t, **motion,
        q_meas=np.round(motion["q"] / DEFAULT_RESOLUTION) * DEFAULT_RESOLUTION,
        theta_meas=np.round(motion["theta"] / DEFAULT_RESOLUTION) * DEFAULT_RESOLUTION,
        tau_ext=m.link_torque(motion["q"], motion["qd"], motion["qdd"], motion["theta"]),
        tau_m=m.motor_torque(motion["q"], motion["theta"], motion["thetad"], motion["thetadd"]),
        bounds={"q": (0.2 * OMEGA, 0.2 * OMEGA**2), "theta": (0.2002 * OMEGA, 0.2002 * OMEGA**2)},
    )  # fmt: skip


def assert_inside_noise_envelope(error, envelope):
    """At most P(|Z| > 3) = 0.27 % of the samples of each axis outside, by at most 20 %."""
    outside = np.mean(error > envelope, axis=0)
    np.testing.assert_array_less(outside, 0.0027)
    np.testing.assert_array_less(error, 1.2 * envelope)


def _envelopes(model, record, uncertainty, scheme, formulation):
    analysis, states, position = elastic_residual(model, record, uncertainty, scheme, formulation)
    env = elastic_envelopes(
        model, states, uncertainty, scheme, formulation, timepts=record.timepts,
        joint_bounds=record.bounds["q"], motor_bounds=record.bounds["theta"],
        kappa_joint=DEFAULT_RESOLUTION, kappa_motor=DEFAULT_RESOLUTION,
    )  # fmt: skip
    return analysis, position, env


@pytest.mark.parametrize("formulation", ["fl1", "fl2"])
def test_error_terms_stay_inside_their_envelopes(elastic_model, sinusoidal_record, formulation):
    """On :func:`sinusoidal_record` with χ* drawn from U1: |δτ^d| ≤ its worst-case envelope
    and |δτ_Coulomb| ≤ its bound at every sample after the filters settle; for fl1
    |K*(δq − δθ)| ≤ K*(κ_q + κ_θ)/2 (two roundings of at most κ/2). The differentiation envelope
    is the worst case of the motion plus 3σ of the quantization noise, which here makes 91–99.8 %
    of it: a sample may leave it at the Gaussian rate, so at most 0.27 % of the samples per axis,
    and by at most 20 % (measured: none for fl1; fl2 0.06 % on axis 6, by 5 %)."""
    m = elastic_model
    uncertainty = draw_uncertainty(U1, m.base_names, m.base_values, seed=3)
    analysis, position, env = _envelopes(
        m, sinusoidal_record, uncertainty, filter_by_name("D1"), formulation
    )
    w = slice(SETTLE, None)
    assert_inside_noise_envelope(np.abs(analysis.differentiation_error[w]), env.differentiation[w])
    assert np.all(np.abs(analysis.coulomb_error[w]) <= env.coulomb[w] + 1e-12)
    if formulation == "fl1":
        assert np.all(np.abs(position) <= env.position * (1 + 1e-9))
        assert np.abs(position).max() > 0.2 * env.position.max()  # the term is there


@pytest.mark.parametrize("formulation", ["fl1", "fl2"])
def test_threshold_covers_the_residual_with_exact_parameters(
    elastic_model, sinusoidal_record, formulation
):
    """With χ* = χ (Σ = 0: no parametric envelope), r − τ_ext is the differentiation, position
    and Coulomb errors plus ε: |r − τ_ext| ≤ the threshold at every settled sample, and the
    threshold is not loose by more than a factor 50 on any axis (its differentiation part is a
    worst case over phases; measured ratio of the largest |r − τ_ext| to the largest threshold
    0.05–0.5). A threshold that leaves out a part, or an envelope of the wrong state, fails.
    Samples may leave it as they leave the differentiation envelope (at most 0.27 %, by at most
    20 %, :func:`assert_inside_noise_envelope`)."""
    m = elastic_model
    values = m.base_values
    exact = ParameterUncertainty(
        "exact", m.base_names, values, np.zeros((values.size,) * 2), values
    )
    analysis, _, env = _envelopes(m, sinusoidal_record, exact, filter_by_name("D1"), formulation)
    w = slice(SETTLE, None)
    error = np.abs(analysis.residual - sinusoidal_record.tau_ext)[w]
    threshold = env.threshold()[w]
    np.testing.assert_array_equal(env.parametric, 0.0)
    assert_inside_noise_envelope(error, threshold)
    assert np.all(error.max(axis=0) > threshold.max(axis=0) / 50.0)


def test_rigid_model_is_refused_for_elastic_formulations(tx40_model, elastic_run):
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=4)
    with pytest.raises(ModelKindError, match="elastic model"):
        elastic_residual(tx40_model, elastic_run, uncertainty, filter_by_name("D1"), "fl1")


def test_elastic_model_of_a_rigid_file_is_refused():
    with pytest.raises(ConfigError, match="no elastic data"):
        DynamicModel(load_robot("tx40"), elastic=True)
