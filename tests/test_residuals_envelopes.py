"""Residuals (16)–(21) and envelopes on the paper's T1 trajectory, tracked perfectly.

The plant here is the model itself along T1 (τ_m = τ(q, q̇, q̈) with the true χ, the computed
torque of a perfect tracker), so that the truth is exact; the co-simulated study uses the FMU.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from filters import filter_by_name
from tests.helpers import assert_relative_close
from workbench.detection.bounds import trajectory_bounds
from workbench.detection.envelopes import differentiation_halfwidth, envelopes
from workbench.detection.residuals import EstimatedStates, rigid_residual, without_coulomb
from workbench.detection.uncertainty import U1, ParameterUncertainty, draw_uncertainty
from workbench.detection.verdicts import Collision, count_excursions, detect, static_thresholds

TS = 1e-3
KAPPA = 2 * np.pi / (2**15 * 32)  # 15-bit motor encoder behind a 32:1 gear (paper-notes)
SETTLE = 50  # samples: the filters start at rest while T1 starts moving


@pytest.fixture(scope="module")
def t1_record(tx40_model):
    t = np.arange(0.0, 6.0, TS)
    omega = 2 * np.pi * np.array([0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
    arg = omega * t[:, None]
    q, qd, qdd = 0.2 * np.sin(arg), 0.2 * omega * np.cos(arg), -0.2 * omega**2 * np.sin(arg)
    tau_ext = np.zeros_like(q)
    tau_ext[(t >= 2.0) & (t < 2.5), 3] = 1.0
    tau_m = tx40_model.inverse_dynamics(q, qd, qdd) - tau_ext
    return SimpleNamespace(
        timepts=t,
        q=q,
        qd=qd,
        qdd=qdd,
        q_ref=q,
        q_meas=np.round(q / KAPPA) * KAPPA,
        tau_m=tau_m,
        tau_ext=tau_ext,
    )


def exact(model):
    values = model.base_values
    return ParameterUncertainty(
        "exact", model.base_names, values, np.zeros((len(values),) * 2), values
    )


def test_ideal_residual_is_the_external_torque(tx40_model, t1_record):
    """Exact parameters and derivatives: r = τ_ext (18), to rounding (1e-10 N·m)."""
    rec = t1_record
    true_states = EstimatedStates(rec.q, rec.qd, rec.qdd, "exact")
    analysis = rigid_residual(
        tx40_model, rec, exact(tx40_model), filter_by_name("D1"), states=true_states
    )
    np.testing.assert_allclose(analysis.residual, rec.tau_ext, rtol=0, atol=1e-10)
    np.testing.assert_allclose(analysis.differentiation_error, 0.0, atol=1e-12)


def test_residual_splits_into_external_torque_and_error_terms(tx40_model, t1_record):
    """r = τ_ext + δτ (20) + δτ_Coulomb exactly when the plant is the model (1e-10 N·m); δτ^p
    equals the inverse dynamics difference with χ* and χ at the true states (1e-10)."""
    rec = t1_record
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=3)
    analysis = rigid_residual(tx40_model, rec, uncertainty, filter_by_name("D1"))
    np.testing.assert_allclose(
        analysis.residual,
        rec.tau_ext + analysis.exact_error + analysis.coulomb_error,
        rtol=0,
        atol=1e-10,
    )
    names = tx40_model.base_names
    by_dynamics = tx40_model.inverse_dynamics(
        rec.q, rec.qd, rec.qdd, without_coulomb(uncertainty.estimate, names)
    ) - tx40_model.inverse_dynamics(
        rec.q, rec.qd, rec.qdd, without_coulomb(uncertainty.true_values, names)
    )
    np.testing.assert_allclose(analysis.parametric_error, by_dynamics, rtol=0, atol=1e-10)


def _differentiation_reference(model, record, states, chi_star):
    """δτ^d = M*(q*) δq̈ + (C*(q*, q̇*) + F_v*) δq̇ (21) from the inverse dynamics alone (the
    function the Pinocchio comparison checks), not from the model's M, C and friction: with
    h(v) = τ*(q*, v, 0) − τ*(q*, 0, 0) = C*(q*, v) v + F_v* v (Coulomb out), M* δq̈ is
    τ*(q*, 0, δq̈) − τ*(q*, 0, 0); F_v* δq̇ the odd part of h at δq̇; and C*(q*, q̇*) δq̇, with C
    from Christoffel symbols (symmetric in its two velocity arguments), the polarization
    ¼ [c(q̇* + δq̇) − c(q̇* − δq̇)] of the even part c(v) = C*(q*, v) v of h."""
    star = without_coulomb(chi_star, model.base_names)
    zero = np.zeros_like(states.q)
    dqd, dqdd = states.qd - record.qd, states.qdd - record.qdd

    def torque(qd, qdd):
        return model.inverse_dynamics(states.q, qd, qdd, star)

    rest = torque(zero, zero)

    def h(v):
        return torque(v, zero) - rest

    def even(v):
        return 0.5 * (h(v) + h(-v))

    inertial = torque(zero, dqdd) - rest
    coriolis = 0.25 * (even(states.qd + dqd) - even(states.qd - dqd))
    viscous = 0.5 * (h(dqd) - h(-dqd))
    return inertial + coriolis + viscous


@pytest.mark.parametrize("scheme", ["D1", "D2"])
def test_differentiation_error_is_equation_21(tx40_model, t1_record, scheme):
    """δτ^d of the analysis against :func:`_differentiation_reference` at every sample: the
    same quantity by another route, so to rounding (1e-10 of each axis's largest |δτ^d|,
    measured ~1e-15). A missing Coriolis term (7e-3 N·m on axis 1 here), M* or C* taken at the
    true states, or the viscous term left out all fail it."""
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=4)
    analysis = rigid_residual(tx40_model, t1_record, uncertainty, filter_by_name(scheme))
    expected = _differentiation_reference(
        tx40_model, t1_record, analysis.states, uncertainty.estimate
    )
    assert_relative_close(analysis.differentiation_error, expected, rtol=1e-10, scale_axis=0)
    coriolis = np.einsum(
        "kij,kj->ki",
        tx40_model.coriolis_matrix(analysis.states.q, analysis.states.qd),
        analysis.states.qd - t1_record.qd,
    )
    # The Coriolis term alone is over 100 tolerances on every axis: leaving it out is seen.
    assert np.all(np.abs(coriolis).max(axis=0) > 100 * 1e-10 * np.abs(expected).max(axis=0))


EPS_MEASURED = {
    "D1": 1e-3 * np.array([1.42, 0.947, 0.261, 0.0601, 0.0180, 0.000930]),
    "D2": 1e-3 * np.array([1.24, 0.829, 0.224, 0.0549, 0.0159, 0.000973]),
}
"""max ε per axis after the filters settle on [T1, U1 seed 4–7], measured (the largest of the
four seeds); the spread over seeds is below 3 %."""


@pytest.mark.parametrize("scheme", ["D1", "D2"])
def test_approximation_gap_is_its_measured_size(tx40_model, t1_record, scheme):
    """ε = |(20) − (21)| per axis on [T1, U1, D] within a factor 1.5 of the measured maxima
    (:data:`EPS_MEASURED`; the spread over seeds is 3 %) and above a third of them: ε is of
    second order in (δχ, δq̇, δq̈), so an error of first order in either — δτ^p at the estimated
    states, a term of (21) dropped — moves it out of the band. The paper's maxima
    1e-2·[2.16, 1.66, 1.03, 0.87, 0.57, 0.34] N·m (Section IV) are 15–370× larger."""
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=4)
    analysis = rigid_residual(tx40_model, t1_record, uncertainty, filter_by_name(scheme))
    measured = analysis.gap[SETTLE:].max(axis=0)
    np.testing.assert_array_less(measured, 1.5 * EPS_MEASURED[scheme])
    np.testing.assert_array_less(EPS_MEASURED[scheme] / 3.0, measured)


def _envelopes(model, record, uncertainty, scheme):
    analysis = rigid_residual(model, record, uncertainty, scheme)
    v_max, a_max = trajectory_bounds(record.q_ref, TS)
    env = envelopes(
        model,
        analysis.states,
        uncertainty,
        scheme,
        timepts=record.timepts,
        v_max=v_max,
        a_max=a_max,
        kappa=KAPPA,
    )
    return analysis, env


@pytest.mark.parametrize("scheme", ["D1", "D2"])
def test_differentiation_and_coulomb_errors_stay_inside_their_bounds(tx40_model, t1_record, scheme):
    """|δτ^d| ≤ envelope and |δτ_Coulomb| ≤ its bound at every sample after the filters settle
    (worst-case bounds: no sample may leave them)."""
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=5)
    analysis, env = _envelopes(tx40_model, t1_record, uncertainty, filter_by_name(scheme))
    inside = slice(SETTLE, None)
    assert np.all(np.abs(analysis.differentiation_error[inside]) <= env.differentiation[inside])
    assert np.all(np.abs(analysis.coulomb_error[inside]) <= env.coulomb[inside] + 1e-12)


def test_parametric_envelope_holds_at_the_gaussian_rate(tx40_model, t1_record):
    """With σ_p evaluated where δτ^p is (the true states), δτ^p = φ δχ is exactly N(0, σ_p²) at
    each sample. Over 1000 seeded draws of δχ (U1), two two-sided checks: the mean of
    (δτ^p/σ_p)² within 1 ± 0.1 (measured 0.975–1.015 over draw seeds 6–15), and the rate of
    |δτ^p| > 3σ_p within 0.16 %–0.45 % around the nominal 0.27 % (measured 0.23 %–0.32 %). A σ_p
    10 % too large gives a mean square of 0.83 and a rate of 0.07 %–0.13 %, one 10 % too small
    1.23 and 0.61 %–0.78 % (measured with the same draws): both fail. (Evaluated online at the
    estimated states, the envelope lags the filters' delay; the study reports that coverage.)"""
    rec = t1_record
    every = slice(SETTLE, None, 20)
    base = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=6)
    analysis = rigid_residual(tx40_model, rec, base, filter_by_name("D1"))
    v_max, a_max = trajectory_bounds(rec.q_ref, TS)
    env = envelopes(
        tx40_model,
        analysis.states,
        base,
        filter_by_name("D1"),
        timepts=rec.timepts,
        v_max=v_max,
        a_max=a_max,
        kappa=KAPPA,
        parametric_states=(rec.q, rec.qd, rec.qdd),
    )
    phi = tx40_model.regressor(rec.q, rec.qd, rec.qdd)[every]
    coulomb = [i for i, name in enumerate(tx40_model.base_names) if name.startswith("Fs")]
    phi[:, :, coulomb] = 0.0
    errors = np.random.default_rng(6).normal(size=(1000, base.std.size)) * base.std
    parametric = np.einsum("kib,db->dki", phi, errors)
    sigma = env.parametric[every] / 3.0
    mean_square = np.mean((parametric / sigma) ** 2)
    rate = np.mean(np.abs(parametric) > env.parametric[every])
    assert 0.9 <= mean_square <= 1.1, f"mean (δτ^p/σ_p)² = {mean_square:.3f}"
    assert 0.0016 <= rate <= 0.0045, f"rate outside ±3σ_p = {rate:.4%}"


def test_count_excursions():
    assert count_excursions(np.array([0, 1, 1, 0, 1, 0, 0, 1], dtype=bool)) == 3
    assert count_excursions(np.array([1, 1], dtype=bool)) == 1
    assert count_excursions(np.zeros(4, dtype=bool)) == 0


def test_detection_verdicts_on_a_known_residual():
    """A 1 N·m collision against a 0.4 N·m threshold is detected at its first sample; against
    a 1.5 N·m threshold it is not; an excursion elsewhere is one false alarm."""
    t = np.arange(0.0, 3.0, TS)
    residual = np.zeros((t.size, 2))
    collisions = [
        Collision(axis=1, amplitude=1.0, start=1.0, duration=0.5),
        Collision(axis=2, amplitude=1.0, start=2.0, duration=0.5),
    ]
    for collision in collisions:
        residual[collision.window(t), collision.axis - 1] = 1.0
    residual[(t > 0.2) & (t < 0.3), 0] = 0.6
    threshold = np.array([0.4, 1.5])
    static = static_thresholds(residual[t < 0.9])
    table = detect(t, residual, threshold, collisions, static=static).to_frame()
    assert table["detected"].tolist() == [True, False]
    np.testing.assert_allclose(table.loc[0, "delay_s"], 0.0, atol=1e-12)
    assert table["false_alarms"].tolist() == [1, 0]
    np.testing.assert_allclose(table["static_min_detectable"], [0.6, 0.0])


def test_differentiation_halfwidth_is_its_sum_with_or_without_the_acceleration_bound(
    tx40_model, t1_record
):
    """Reference: Σ_j |M*_ij| b_dd,j + |C*_ij + F_v*,ij| b_d,j written here from DynamicModel's
    M and C (Coriolis) and the viscous friction at unit velocities; with b_dd = 0 (the Kalman
    filter's bound, where M* is not evaluated) the C* part alone. Tolerance 1e-12 N·m."""
    m, r = tx40_model, t1_record
    states = EstimatedStates(r.q, r.qd, r.qdd, "exact")
    plain = without_coulomb(m.base_values, m.base_names)
    bound_d, bound_dd = np.linspace(0.01, 0.06, m.n), np.linspace(0.5, 3.0, m.n)
    damping = m.coriolis_matrix(r.q, r.qd, plain) + m.friction(np.eye(m.n), plain).T[None]
    velocity_part = np.einsum("kij,j->ki", np.abs(damping), bound_d)
    mass_part = np.einsum("kij,j->ki", np.abs(m.mass_matrix(r.q, plain)), bound_dd)
    for dd, expected in ((bound_dd, mass_part + velocity_part), (0 * bound_dd, velocity_part)):
        actual = differentiation_halfwidth(m, states, m.base_values, bound_d, dd)
        np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-12)
