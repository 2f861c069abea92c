"""The generalized-momentum observer on the paper's T1 trajectory, tracked perfectly.

As in test_residuals_envelopes: the plant is the model itself along T1 (τ_m = τ(q, q̇, q̈) − τ_ext
with the true χ), so the truth is exact and τ_m varies smoothly (``torque_hold="linear"``).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from filters import filter_by_name
from filters.errors import ConfigError, DimensionError
from identification.momentum import MomentumTerms, RegressorPattern
from workbench.detection.momentum import momentum_model, observer_residual, true_velocities
from workbench.detection.momentum_envelopes import observer_envelopes, observer_phi, velocity_lag
from workbench.detection.observer import MomentumObserver, ObserverGainError
from workbench.detection.uncertainty import U1, ParameterUncertainty, draw_uncertainty
from workbench.detection.verdicts import Collision, detect

TS = 1e-3
KAPPA = 2 * np.pi / (2**15 * 32)
OMEGA = 2 * np.pi * np.array([0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
STEP = Collision(axis=4, amplitude=1.0, start=2.0, duration=0.5)


@pytest.fixture(scope="module")
def t1_record(tx40_model):
    t = np.arange(0.0, 4.0, TS)
    arg = OMEGA * t[:, None]
    q, qd, qdd = 0.2 * np.sin(arg), 0.2 * OMEGA * np.cos(arg), -0.2 * OMEGA**2 * np.sin(arg)
    tau_ext = np.zeros_like(q)
    tau_ext[STEP.window(t), STEP.axis - 1] = STEP.amplitude
    return SimpleNamespace(
        timepts=t,
        q=q,
        qd=qd,
        qdd=qdd,
        q_meas=np.round(q / KAPPA) * KAPPA,
        tau_m=tx40_model.inverse_dynamics(q, qd, qdd) - tau_ext,
        tau_ext=tau_ext,
    )


def exact(model):
    values = model.base_values
    return ParameterUncertainty(
        "exact", model.base_names, values, np.zeros((values.size,) * 2), values
    )


def test_momentum_terms_match_the_dynamic_model(tx40_model):
    """p = M q̇ and β = Cᵀq̇ − G − τ_f against DynamicModel's M, C (Christoffel), G, τ_f, and
    p = Y_p χ, β = Y_u χ: two independent computations, agreement to rounding (1e-10)."""
    rng = np.random.default_rng(1)
    q, qd = rng.uniform(-1, 1, (50, 6)), rng.uniform(-2, 2, (50, 6))
    m = tx40_model
    p, beta = momentum_model(m).values(q, qd)
    expected_beta = (
        np.einsum("kji,kj->ki", m.coriolis_matrix(q, qd), qd) - m.gravity(q) - m.friction(qd)
    )
    np.testing.assert_allclose(p, np.einsum("kij,kj->ki", m.mass_matrix(q), qd), atol=1e-10)
    np.testing.assert_allclose(beta, expected_beta, atol=1e-10)
    y_p, y_u = momentum_model(m).regressors(q, qd)
    np.testing.assert_allclose(y_p @ m.base_values, p, atol=1e-10)
    np.testing.assert_allclose(y_u @ m.base_values, beta, atol=1e-10)


def discretization_tolerance(p: np.ndarray, form: str) -> np.ndarray:
    """Bound on |r − L[τ_ext]| of the ideal observer, per axis, from the samples of p.

    In the ideal case u_k = ṗ_k − τ_ext,k, so the drive differs from the lag of τ_ext by
    g Δp_k − c0 ṗ_k − c1 ṗ_{k−1}: the trapezoidal rule's error (≤ T³/12·max|p⃛|) times g for the
    exact and trapezoidal forms, the rectangle rule's (≤ T²/2·max|p̈|) times K_O for Euler; the
    pole sums the per-step errors with the gain 1/(1 − a) = 1/(gT), so T²/12·max|p⃛| and
    T/2·max|p̈|. Derivatives estimated by finite differences, times 2 for their error."""
    derivatives = [p]
    for _ in range(3):
        derivatives.append(np.gradient(derivatives[-1], TS, axis=0))
    if form == "euler":
        return 2 * TS / 2 * np.abs(derivatives[2]).max(axis=0)
    return 2 * TS**2 / 12 * np.abs(derivatives[3]).max(axis=0)


@pytest.mark.parametrize("form", ["exact", "trapezoidal", "euler"])
def test_ideal_observer_is_the_lagged_external_torque(tx40_model, t1_record, form):
    """Exact χ and true velocities: r = L[τ_ext] (L the same form's lag) up to the form's
    quadrature error on u (:func:`discretization_tolerance`)."""
    rec = t1_record
    observer = MomentumObserver(30.0, ts=TS, torque_hold="linear", form=form)
    analysis = observer_residual(
        tx40_model, rec, exact(tx40_model), filter_by_name("D1"), observer,
        states=true_velocities(rec, elastic=False),
    )  # fmt: skip
    tolerance = discretization_tolerance(analysis.momentum, form)
    assert np.all(np.abs(analysis.residual - analysis.lagged_external).max(axis=0) <= tolerance)
    assert np.abs(analysis.lagged_external).max() > 0.9 * STEP.amplitude


def test_ideal_elastic_observer_is_the_lagged_external_torque(elastic_model):
    """Elastic joints, prescribed link and motor motions q(t), θ(t) (analytic derivatives), with
    τ_ext the link equation (2) and τ_m the motor equation (3) they need: the total-momentum
    observer with exact χ and true velocities gives r = L[τ_ext] up to the exact form's
    quadrature error (:func:`discretization_tolerance`). Wrong motor momentum J_mot θ̇ or a
    missing motor friction would leave errors of their own size (N·m)."""
    t = np.arange(0.0, 3.0, TS)
    arg, arg2 = OMEGA * t[:, None], 2 * OMEGA * t[:, None] + 0.3
    q, qd, qdd = 0.2 * np.sin(arg), 0.2 * OMEGA * np.cos(arg), -0.2 * OMEGA**2 * np.sin(arg)
    theta = q + 1e-3 * np.sin(arg2)
    thetad = qd + 2e-3 * OMEGA * np.cos(arg2)
    thetadd = qdd - 4e-3 * OMEGA**2 * np.sin(arg2)
    tau_ext = elastic_model.link_torque(q, qd, qdd, theta)
    record = SimpleNamespace(
        timepts=t, q=q, qd=qd, thetad=thetad, q_meas=q, theta_meas=theta, tau_ext=tau_ext,
        tau_m=elastic_model.motor_torque(q, theta, thetad, thetadd),
    )  # fmt: skip
    observer = MomentumObserver(30.0, ts=TS, torque_hold="linear")
    analysis = observer_residual(
        elastic_model, record, exact(elastic_model), filter_by_name("D1"), observer,
        states=true_velocities(record, elastic=True),
    )  # fmt: skip
    tolerance = discretization_tolerance(analysis.momentum, "exact")
    assert np.all(np.abs(analysis.residual - analysis.lagged_external).max(axis=0) <= tolerance)
    assert np.all(np.abs(analysis.lagged_external).max(axis=0) > 1e-2)


def test_parametric_part_is_the_observer_regressor_prediction(tx40_model, t1_record):
    """r(χ + δχ) − r(χ) = Φ_O δχ exactly (r is linear in χ): to rounding, 1e-9 N·m on residuals
    of tens of N·m."""
    rec = t1_record
    observer = MomentumObserver(30.0, ts=TS)
    scheme = filter_by_name("D1")
    u = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=3)
    run = observer_residual(tx40_model, rec, u, scheme, observer, with_truth=False)
    base = observer_residual(tx40_model, rec, exact(tx40_model), scheme, observer, with_truth=False)
    phi = observer_phi(tx40_model, observer, run.states)
    np.testing.assert_allclose(run.residual - base.residual, phi @ u.error, rtol=0, atol=1e-9)


def test_online_parametric_sigma_is_the_spread_of_perturbed_observer_runs(tx40_model, t1_record):
    """σ_p of the observer's envelope (Φ_O from the compiled regressors, Coulomb columns out)
    against runs of the observer itself (its momentum values, not the regressors) with χ* moved
    by one standard deviation per uncertain non-Coulomb parameter, on the same estimated states:
    U1 has a diagonal Σ, so σ_p² = Σ_c (r(χ* + σ_c e_c) − r(χ*))². Rounding tolerance 1e-9 N·m."""
    u = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=6)
    observer, scheme = MomentumObserver(30.0, ts=TS), filter_by_name("D1")
    base = observer_residual(tx40_model, t1_record, u, scheme, observer, with_truth=False)
    env = observer_envelopes(
        tx40_model, base.states, u, scheme, observer, timepts=t1_record.timepts,
        v_max=0.2 * OMEGA, a_max=0.2 * OMEGA**2, kappa=KAPPA,
    )  # fmt: skip
    coulomb = {i for i, name in enumerate(tx40_model.base_names) if name.startswith("Fs")}
    variance = np.zeros_like(base.residual)
    for c in range(tx40_model.n_b):
        sigma = np.sqrt(u.covariance[c, c])
        if c in coulomb or sigma == 0.0:
            continue
        moved = ParameterUncertainty(
            "moved", u.names, u.estimate + sigma * np.eye(tx40_model.n_b)[c], u.covariance, None
        )
        run = observer_residual(
            tx40_model, t1_record, moved, scheme, observer, with_truth=False, states=base.states
        )
        variance += (run.residual - base.residual) ** 2
    np.testing.assert_allclose(env.sigma_p, np.sqrt(variance), rtol=0, atol=1e-9)
    np.testing.assert_allclose(env.parametric, 3.0 * env.sigma_p, rtol=1e-15)
    assert env.sigma_p.max() > 1e-3


def test_error_terms_split_the_residual(tx40_model, t1_record):
    """r = L[τ_ext] + δr + δr_Coulomb + δr_T (1e-10 N·m), with each term computed here by
    another route: δr_T as the run of the observer itself with exact χ on the true velocities
    minus L[τ_ext], inside its quadrature bound (:func:`discretization_tolerance`, the bound of
    the ideal-observer test); δr^p = Φ_O(true states) δχ (Coulomb columns out, as (21)). A
    wrong δr, δr^d or δr^p no longer hides in a δr_T taken as what is left over. And δr^d stays
    inside its worst-case envelope after the observer settles (5/K_O plus the filter start)."""
    u = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=5)
    observer = MomentumObserver(30.0, ts=TS, torque_hold="linear")
    scheme = filter_by_name("D1")
    a = observer_residual(tx40_model, t1_record, u, scheme, observer)
    truth = true_velocities(t1_record, elastic=False)
    ideal = observer_residual(
        tx40_model, t1_record, exact(tx40_model), scheme, observer, states=truth, with_truth=False
    )
    lagged = observer.lag(t1_record.tau_ext)
    discretization = ideal.residual - lagged
    np.testing.assert_allclose(a.discretization_error, discretization, rtol=0, atol=1e-10)
    bound = discretization_tolerance(ideal.momentum, "exact")
    assert np.all(np.abs(discretization).max(axis=0) <= bound)
    coulomb = [i for i, name in enumerate(tx40_model.base_names) if name.startswith("Fs")]
    phi = observer_phi(tx40_model, observer, truth)
    phi[:, :, coulomb] = 0.0
    np.testing.assert_allclose(a.parametric_error, phi @ u.error, rtol=0, atol=1e-9)
    total = lagged + a.exact_error + a.coulomb_error + discretization
    np.testing.assert_allclose(a.residual, total, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        a.exact_error, a.parametric_error + a.differentiation_error, rtol=0, atol=1e-10
    )
    env = observer_envelopes(
        tx40_model, a.states, u, scheme, observer, timepts=t1_record.timepts,
        v_max=0.2 * OMEGA, a_max=0.2 * OMEGA**2, kappa=KAPPA,
    )  # fmt: skip
    settled = slice(round(5 / 30.0 / TS) + 50, None)
    assert np.all(np.abs(a.differentiation_error[settled]) <= env.differentiation[settled])
    assert np.all(np.abs(a.coulomb_error[settled]) <= env.coulomb[settled] + 1e-12)
    assert set(a.to_frame().columns) >= {"t", "r1", "dtau_p6", "dtau_d3", "eps2", "dtau_c1"}


@pytest.mark.parametrize("gain", [0.5, 5.0])
def test_euler_and_exact_pole_agree_for_small_gain_times_step(gain):
    """Poles 1 − K_O T and e^{−K_O T} differ by ≤ (K_O T)²/2; their step responses
    1 − (1 − x)^k and 1 − e^{−kx} (x = K_O T) by at most x/(2e) (first order in x, reached at
    kx = 1), and the trapezoidal pole by O(x³) (x³/12 bound)."""
    x = gain * TS
    step = np.ones((int(6 / x), 1))
    euler = MomentumObserver(gain, ts=TS, form="euler").lag(step)
    pole = MomentumObserver(gain, ts=TS, form="exact")
    trapezoid = MomentumObserver(gain, ts=TS, form="trapezoidal")
    assert (
        abs(
            MomentumObserver(gain, ts=TS, form="euler").coefficients(1).a[0]
            - pole.coefficients(1).a[0]
        )
        <= x**2 / 2
    )
    assert abs(trapezoid.coefficients(1).a[0] - pole.coefficients(1).a[0]) <= x**3 / 12
    np.testing.assert_allclose(euler, pole.lag(step), rtol=0, atol=x / (2 * np.e) * 1.01)


@pytest.mark.parametrize("gain", [30.0, 100.0])
def test_measured_delay_of_a_step_collision_matches_the_lag(tx40_model, t1_record, gain):
    """Step of F = 1 N·m, threshold h = 0.5 N·m: t_d = −ln(1 − h/F)/K_O. Measured with D1
    velocities of quantized positions and exact χ; tolerance one sample plus the velocity
    filter's lag τ_g (2 ms for D1)."""
    observer = MomentumObserver(gain, ts=TS)
    scheme = filter_by_name("D1")
    a = observer_residual(
        tx40_model, t1_record, exact(tx40_model), scheme, observer, with_truth=False
    )
    verdict = detect(t1_record.timepts, a.residual, np.full(6, 0.5), [STEP], skip=300)
    measured = verdict.table["delay_s"].iloc[0]
    predicted = float(observer.step_delay(STEP.amplitude, 0.5)[0])
    np.testing.assert_allclose(predicted, np.log(2) / gain, rtol=1e-12)
    assert abs(measured - predicted) <= TS + velocity_lag(scheme)


def test_elastic_total_momentum_cancels_the_stiffness(elastic_model):
    """Same data, χ* differing only in the stiffnesses K (×3): identical observer output (the K
    columns of Y_p and Y_u are exactly zero), compared with no tolerance."""
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 1.0, TS)
    q = 0.2 * np.sin(OMEGA * t[:, None])
    theta = q + 1e-4 * rng.standard_normal(q.shape)
    record = SimpleNamespace(
        timepts=t, q_meas=q, theta_meas=theta, tau_m=rng.standard_normal(q.shape)
    )
    names = elastic_model.base_names
    stiff = np.array([name.startswith("K") for name in names])
    values = elastic_model.base_values
    changed = np.where(stiff, 3.0 * values, values)
    scheme, observer = filter_by_name("D1"), MomentumObserver(30.0, ts=TS)
    runs = [
        observer_residual(
            elastic_model, record,
            ParameterUncertainty("x", names, chi, np.zeros((chi.size,) * 2), None),
            scheme, observer, with_truth=False,
        ).residual
        for chi in (values, changed)
    ]  # fmt: skip
    np.testing.assert_array_equal(runs[0], runs[1])
    y_p, y_u = momentum_model(elastic_model).regressors(q, q, q)
    assert np.all(y_p[:, :, stiff] == 0.0) and np.all(y_u[:, :, stiff] == 0.0)


@pytest.mark.parametrize(
    ("gain", "form", "text"),
    [(0.0, "exact", "0.0"), (-5.0, "exact", "-5.0"), (np.nan, "exact", "nan"),
     (2000.0, "euler", "2000"), (1500.0, "euler", "pole at -0.5"),
     (2500.0, "trapezoidal", "2500"), ("30", "exact", "'30': must be a number"),
     (np.float64(-1.0), "exact", "= -1.0 s"), ((), "exact", "none given"),
     ([30.0, "x"], "exact", r"axis 2\] = 'x'")],
)  # fmt: skip
def test_bad_gains_are_refused_with_the_value(gain, form, text):
    """K_O ≤ 0, NaN, and K_O·T ≥ 2 in the Euler/trapezoidal forms raise ObserverGainError
    (also a ValueError) naming the value; the exact form takes any positive K_O."""
    with pytest.raises(ObserverGainError, match=text):
        MomentumObserver(gain, ts=TS, form=form)
    assert isinstance(ObserverGainError("x"), ValueError)
    MomentumObserver(5000.0, ts=TS, form="exact")


@pytest.mark.parametrize("form", ["exact", "euler", "trapezoidal"])
def test_compiled_regressor_pass_equals_the_numpy_recursion(form):
    """Φ_O from the compiled one-pass kernel against the numpy reference (drive array through
    scipy.signal.lfilter) on random regressors, per-axis gains and a column subset: the same
    operations in the same order, so compared with no tolerance."""
    rng = np.random.default_rng(3)
    y_p, y_u = rng.standard_normal((2, 500, 6, 20))
    columns = np.array([0, 3, 4, 11, 19])
    observer = MomentumObserver((30.0, 10.0, 20.0, 5.0, 100.0, 300.0), ts=TS, form=form)
    reference = observer.recursion(observer.drive(y_p[..., columns], y_u[..., columns], None))
    np.testing.assert_array_equal(observer.filter_regressor(y_p, y_u, columns), reference)
    np.testing.assert_array_equal(
        observer.filter_regressor(y_p, y_u), observer.recursion(observer.drive(y_p, y_u, None))
    )


@pytest.mark.parametrize("form", ["exact", "trapezoidal"])
def test_regressor_pass_from_the_non_zeros_equals_the_whole_regressors(form, monkeypatch):
    """Φ_O from Y_p's and Y_u's non-zeros (filter_terms) against filter_regressor of the whole
    regressors, zeros written: a random pattern with entries in both, in one, and in neither
    regressor, per-axis gains, a column subset and two chunks joined through ``initial``;
    compared with no tolerance (the same expressions, 0.0 read for a structural zero), with
    and without a C compiler."""
    rng = np.random.default_rng(6)
    samples, axes, width = 400, 6, 20
    flat = [np.flatnonzero(rng.random(axes * width) < share) for share in (0.3, 0.5)]
    pattern = RegressorPattern(*flat, axes, width)
    values = [rng.standard_normal((samples, f.size)) for f in flat]
    jacobians = rng.standard_normal((2, samples, axes, axes))
    terms = MomentumTerms(*values, *jacobians, pattern)
    y_p, y_u = terms.regressors()
    dense = [np.zeros(axes * width), np.zeros(axes * width)]
    dense[0][flat[0]], dense[1][flat[1]] = 1.0, 1.0
    kinds = dense[0].reshape(axes, width) + 2 * dense[1].reshape(axes, width)
    assert set(np.unique(kinds)) == {0.0, 1.0, 2.0, 3.0}  # every kind of entry is there
    columns = np.array([0, 2, 3, 7, 11, 19])
    observer = MomentumObserver((30.0, 10.0, 20.0, 5.0, 100.0, 300.0), ts=TS, form=form)
    whole = observer.filter_regressor(y_p, y_u, columns)
    np.testing.assert_array_equal(observer.filter_terms(terms, columns), whole)
    head = observer.filter_terms(terms.window(slice(0, 150)), columns)
    tail = observer.filter_terms(terms.window(slice(149, None)), columns, initial=head[-1])
    np.testing.assert_array_equal(np.concatenate([head, tail[1:]]), whole)
    monkeypatch.setattr("workbench.detection.observer_regressor.available", lambda: False)
    np.testing.assert_array_equal(observer.filter_terms(terms, columns), whole)


def test_non_zero_terms_are_the_whole_terms(tx40_model, elastic_model):
    """MomentumModel.nonzero_terms against terms (the whole regressors, read-only): the same
    values where the pattern is, zeros elsewhere, the same Jacobians, and a subset of columns
    picked from the non-zeros equal to the whole regressors' columns; tolerance none."""
    rng = np.random.default_rng(7)
    q, qd, thetad = rng.standard_normal((3, 50, 6))
    for model in (tx40_model, elastic_model):
        momentum = momentum_model(model)
        motor = thetad if model.elastic else None
        terms = momentum.nonzero_terms(q, qd, motor)
        whole = momentum.terms(q, qd, motor)
        for values, dense, flat in zip(
            (terms.momentum_values, terms.input_values), whole[:2],
            (terms.pattern.momentum, terms.pattern.input), strict=True,
        ):  # fmt: skip
            np.testing.assert_array_equal(dense.reshape(len(q), -1)[:, flat], values)
            assert not np.delete(dense.reshape(len(q), -1), flat, axis=1).any()
            assert not dense.flags.writeable
        np.testing.assert_array_equal(terms.momentum_jacobian, whole[2])
        np.testing.assert_array_equal(terms.position_jacobian, whole[3])
        columns = np.array([7, 0, 3, model.n_b - 1])  # a subset, out of order
        for picked, dense in zip(terms.regressors(columns), whole[:2], strict=True):
            np.testing.assert_array_equal(picked, dense[:, :, columns])


def test_compiled_regressor_pass_refuses_bad_columns_and_shapes():
    """A column outside 0 … n_b − 1 and mismatched regressors raise DimensionError naming them."""
    y = np.zeros((10, 6, 4))
    observer = MomentumObserver(30.0, ts=TS)
    with pytest.raises(DimensionError, match=r"outside 0 … 3"):
        observer.filter_regressor(y, y, np.array([1, 4]))
    with pytest.raises(DimensionError, match=r"\(10, 6, 3\)"):
        observer.filter_regressor(y, y[..., :3])


def test_structural_regressor_columns_are_the_numerically_used_ones(tx40_model, elastic_model):
    """MomentumModel.regressor_columns (from the symbolic sparsity) against the columns of Y_p,
    Y_u that are non-zero at random states: equal sets; the elastic stiffnesses K are not in
    it (they cancel from the total momentum)."""
    rng = np.random.default_rng(4)
    q, qd, thetad = rng.standard_normal((3, 200, 6))
    for model in (tx40_model, elastic_model):
        momentum = momentum_model(model)
        y_p, y_u = momentum.regressors(q, qd, thetad if model.elastic else None)
        numeric = np.flatnonzero(np.any(y_p != 0.0, axis=(0, 1)) | np.any(y_u != 0.0, axis=(0, 1)))
        np.testing.assert_array_equal(momentum.regressor_columns, numeric)
    stiff = [i for i, name in enumerate(elastic_model.base_names) if name.startswith("K")]
    assert stiff and not set(stiff) & set(momentum_model(elastic_model).regressor_columns)


def test_regressor_pass_without_a_compiler_is_the_numpy_recursion(monkeypatch):
    """Where no C compiler is found, filter_regressor falls back to the numpy recursion: the same
    Φ_O as the compiled pass, compared with no tolerance."""
    rng = np.random.default_rng(5)
    y_p, y_u = rng.standard_normal((2, 300, 6, 8))
    observer, columns = MomentumObserver(30.0, ts=TS), np.array([1, 2, 7])
    compiled = observer.filter_regressor(y_p, y_u, columns)
    monkeypatch.setattr("workbench.detection.observer_regressor.available", lambda: False)
    np.testing.assert_array_equal(observer.filter_regressor(y_p, y_u, columns), compiled)


def test_records_the_observer_cannot_run_on_are_refused(tx40_model, elastic_model, t1_record):
    """A τ_m of the wrong shape, a filter or record at another sampling time, and an elastic
    record without motor positions raise typed errors naming the signal and the values."""
    u, scheme, observer = exact(tx40_model), filter_by_name("D1"), MomentumObserver(30.0, ts=TS)
    short = SimpleNamespace(**{**vars(t1_record), "tau_m": t1_record.tau_m[:, :5]})
    with pytest.raises(DimensionError, match=r"tau_m has shape \(4000, 5\), expected \(4000, 6\)"):
        observer_residual(tx40_model, short, u, scheme, observer)
    with pytest.raises(ConfigError, match=r"filter D1's ts is 0\.002 s but the observer's ts is"):
        observer_residual(tx40_model, t1_record, u, filter_by_name("D1", ts=2e-3), observer)
    with pytest.raises(ConfigError, match=r"the record's time step is 0\.001 s"):
        observer_residual(
            tx40_model, t1_record, u, filter_by_name("D1", ts=2e-3), MomentumObserver(30.0, ts=2e-3)
        )
    with pytest.raises(DimensionError, match="no theta_meas"):
        observer_residual(elastic_model, t1_record, exact(elastic_model), scheme, observer)


def test_every_gain_shares_the_bounds_before_its_filters(tx40_model, t1_record, monkeypatch):
    """The envelopes' bounds before the gain's filters (|∂p/∂v| b, |∂β/∂v| b and the Coulomb
    bounds) depend on the states, χ* and the filter alone: K_O = 100 after K_O = 10 on the same
    states derives them once, and its envelopes equal those of a model that kept nothing, bit
    for bit; another χ*, or another velocity bound, derives them again."""
    from workbench.detection import momentum_envelopes

    made = []
    derive = momentum_envelopes._gain_free_bounds
    monkeypatch.setattr(
        momentum_envelopes, "_gain_free_bounds", lambda *a: made.append(1) or derive(*a)
    )
    scheme = filter_by_name("D1")
    u = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=8)
    states = observer_residual(
        tx40_model, t1_record, u, scheme, MomentumObserver(10.0, ts=TS), with_truth=False
    ).states

    def envelopes(gain, uncertainty=u):
        return observer_envelopes(
            tx40_model, states, uncertainty, scheme, MomentumObserver(gain, ts=TS),
            timepts=t1_record.timepts, v_max=0.2 * OMEGA, a_max=0.2 * OMEGA**2, kappa=KAPPA,
        )  # fmt: skip

    tx40_model.forget_shared()
    envelopes(10.0)
    kept = envelopes(100.0)
    assert len(made) == 1
    tx40_model.forget_shared()
    fresh = envelopes(100.0)
    assert len(made) == 2
    for part in ("differentiation", "coulomb", "sigma_p"):
        np.testing.assert_array_equal(getattr(kept, part), getattr(fresh, part))
    envelopes(100.0, draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=9))
    assert len(made) == 3
    observer_envelopes(  # the same states and χ*, another velocity bound: derived again
        tx40_model, states, u, scheme, MomentumObserver(100.0, ts=TS), timepts=t1_record.timepts,
        v_max=0.3 * OMEGA, a_max=0.2 * OMEGA**2, kappa=KAPPA,
    )  # fmt: skip
    assert len(made) == 4
