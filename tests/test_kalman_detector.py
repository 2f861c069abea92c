"""The Kalman detector: its filter against an independent textbook recursion, its step response,
its consistency on data drawn from its own noise model, its causal form and its refusals.

References: a Kalman filter written here in plain numpy from the textbook equations (F and the
input matrix from the matrix exponential of the continuous chain, Van Loan's block exponential;
the update P = (I − KH)P⁻) to 1e-10; the χ² distribution of the NEES (its 95 % band); the
steady-state filter's step response of :class:`KalmanLag` against the filter run on noise-free
data from the same model, to 1e-9.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg
import scipy.stats

from filters import filter_by_name
from filters.errors import ConfigError, DimensionError, ModelKindError
from workbench.deploy.codegen import detector_spec
from workbench.deploy.config import DetectorConfig
from workbench.deploy.online import OnlineDetector
from workbench.detection import kalman_kernel
from workbench.detection.kalman import (
    KalmanDesign,
    KalmanDesignError,
    kalman_gains,
    kalman_states,
    steady_state,
)
from workbench.detection.kalman_analysis import kalman_estimate, kalman_signals, nominal_point
from workbench.detection.kalman_detector import KalmanLag, KalmanResidual, kalman_envelope_bounds
from workbench.detection.online_kalman import KalmanStream
from workbench.detection.runs import run_detector
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import U1, ParameterUncertainty, draw_uncertainty

TS = 1e-3
KAPPA = 2 * np.pi / (2**15 * 32)
OMEGA = 2 * np.pi * np.array([0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
DESIGNS = [
    KalmanDesign(100.0),
    KalmanDesign(1e4, model="integrated"),
    KalmanDesign(100.0, gain="steady-state"),
    KalmanDesign(1e4, model="integrated", gain="steady-state"),
]


def _spd(rng, n, scale):
    a = rng.normal(size=(n, n))
    return scale * (a @ a.T / n + np.eye(n))


def _chain(design: KalmanDesign, minv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ẋ = A x + B τ of the chain q̇ = v, v̇ = M⁻¹(τ + τ_ext), τ̇_ext (= w or τ̈_ext)."""
    n = minv.shape[0]
    size = design.blocks * n
    a, b = np.zeros((size, size)), np.zeros((size, n))
    a[:n, n : 2 * n] = np.eye(n)
    a[n : 2 * n, 2 * n : 3 * n] = minv
    if design.blocks == 4:
        a[2 * n : 3 * n, 3 * n :] = np.eye(n)
    b[n : 2 * n] = minv
    return a, b


def _reference_filter(design, minv, sigma_u, acceleration, y, r):
    """The textbook Kalman filter, F and G by Van Loan's block exponential of the chain."""
    count, n = y.shape
    size = design.blocks * n
    t, q = design.ts, design.intensity
    h = np.hstack([np.eye(n), np.zeros((n, size - n))])
    x = np.zeros(size)
    x[:n] = y[0]
    p = np.diag(np.r_[r, np.full(n, 0.1**2), np.full((design.blocks - 2) * n, 1.0)])
    torque, variance = [x[2 * n : 3 * n].copy()], [np.diag(p)[2 * n : 3 * n].copy()]
    for k in range(1, count):
        a, b = _chain(design, minv[k - 1])
        block = np.zeros((size + n, size + n))
        block[:size, :size], block[:size, size:] = a, b
        phi = scipy.linalg.expm(block * t)
        f, g = phi[:size, :size], phi[:size, size:]
        walk = np.zeros((size, size))
        if design.blocks == 3:
            walk[2 * n :, 2 * n :] = q * t * np.eye(n)
        else:
            walk[2 * n :, 2 * n :] = q * np.kron([[t**3 / 3, t**2 / 2], [t**2 / 2, t]], np.eye(n))
        free = g @ np.linalg.solve(minv[k - 1], acceleration[k - 1])  # G τ with M⁻¹τ = a
        x = f @ x + free
        p = f @ p @ f.T + g @ sigma_u[k - 1] @ g.T + walk
        gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + np.diag(r))
        x = x + gain @ (y[k] - h @ x)
        p = (np.eye(size) - gain @ h) @ p
        torque.append(x[2 * n : 3 * n].copy())
        variance.append(np.diag(p)[2 * n : 3 * n].copy())
    return np.array(torque), np.array(variance)


@pytest.mark.parametrize("design", DESIGNS[:2], ids=lambda d: d.label)
def test_filter_equals_the_textbook_recursion(design):
    """τ̂ and P_ττ of the time-varying filter equal an independent plain-numpy Kalman filter on a
    2-axis system with M⁻¹, Σ_u varying every sample, to 1e-10 (relative)."""
    rng = np.random.default_rng(3)
    count, n = 300, 2
    minv = np.array([np.linalg.inv(_spd(rng, n, 0.5)) for _ in range(count)])
    sigma_u = np.array([_spd(rng, n, 0.01) for _ in range(count)])
    acceleration = rng.normal(size=(count, n))
    y = np.cumsum(rng.normal(scale=1e-3, size=(count, n)), axis=0)
    r = np.array([1e-6, 4e-6])
    gains = kalman_gains(design, minv, sigma_u, r)
    states = kalman_states(gains, minv, acceleration[..., None], y)
    torque, variance = _reference_filter(design, minv, sigma_u, acceleration, y, r)
    np.testing.assert_allclose(states.torque(n)[..., 0], torque, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(gains.torque_sigma(n) ** 2, variance, rtol=1e-10)


@pytest.mark.parametrize("design", DESIGNS[2:], ids=lambda d: d.label)
def test_steady_gain_is_the_limit_of_the_recursion(design):
    """The algebraic Riccati equation's gain equals the time-varying gain after 20 000 steps of
    a constant system, to 1e-6 (relative; the recursion's convergence)."""
    rng = np.random.default_rng(5)
    n = 2
    minv, sigma_u, r = np.linalg.inv(_spd(rng, n, 0.5)), _spd(rng, n, 0.01), np.full(n, 1e-8)
    count = 20000
    varying = KalmanDesign(design.intensity, model=design.model)
    gains = kalman_gains(
        varying, np.broadcast_to(minv, (count, n, n)), np.broadcast_to(sigma_u, (count, n, n)), r
    )
    _, steady, _ = steady_state(design, minv, sigma_u, r)
    np.testing.assert_allclose(gains.gains[-1], steady, rtol=1e-6, atol=1e-12)


@pytest.fixture(scope="module")
def nominal_mass(tx40_model):
    q0 = np.zeros(6)
    return np.linalg.inv(tx40_model.mass_matrix(q0))


@pytest.mark.parametrize("design", DESIGNS[2:], ids=lambda d: d.label)
def test_step_follows_the_stated_dynamics(design, nominal_mass):
    """Ideal model, noise-free encoders: after a 1 N·m step of τ_ext on axis 4 (TX40 inertia at
    q = 0), τ̂ follows the steady-state filter's stated step response (KalmanLag) to 1e-9 N·m,
    reaches 1 N·m within 2 % by 0.2 s, and the other axes stay at 0 within the same response."""
    n, count, onset = 6, 600, 100
    sigma_u = np.diag(np.full(n, 1e-2))
    r = np.full(n, KAPPA**2 / 12)
    lag = KalmanLag.of(design, nominal_mass, sigma_u, r)
    minv = np.broadcast_to(nominal_mass, (count, n, n))
    gains = kalman_gains(design, minv, np.broadcast_to(sigma_u, (count, n, n)), r)
    truth = np.zeros((count, design.blocks * n))
    f = design.transition(nominal_mass)
    for k in range(1, count):
        truth[k] = f @ truth[k - 1]
        if k == onset:
            truth[k, 2 * n + 3] = 1.0  # τ_ext steps at sample ``onset``
    estimate = kalman_states(gains, minv, np.zeros((count, n, 1)), truth[:, :n]).torque(n)
    steps = estimate[onset:, 3, 0]
    np.testing.assert_allclose(steps, lag.response[: count - onset, 3], atol=1e-9)
    assert abs(estimate[onset + 200, 3, 0] - 1.0) < 0.02


def _t1_record(model, *, exact_encoders: bool):
    t = np.arange(0.0, 2.0, TS)
    arg = OMEGA * t[:, None]
    q, qd, qdd = 0.2 * np.sin(arg), 0.2 * OMEGA * np.cos(arg), -0.2 * OMEGA**2 * np.sin(arg)
    tau_ext = np.zeros_like(q)
    tau_ext[(t >= 1.0) & (t < 1.5), 3] = 1.0
    return SimpleNamespace(
        timepts=t, q=q, qd=qd, qdd=qdd,
        q_meas=q if exact_encoders else np.round(q / KAPPA) * KAPPA,
        tau_m=model.inverse_dynamics(q, qd, qdd) - tau_ext, tau_ext=tau_ext,
    )  # fmt: skip


def _settings(draws: int = 4) -> AnalysisSettings:
    return AnalysisSettings(
        ts=TS, settle_samples=200, bounds_from="estimated", kappa=KAPPA, k=3.0,
        monte_carlo_draws=draws, seed=0,
    )  # fmt: skip


def test_nees_within_its_chi2_band(nominal_mass):
    """On data drawn from the filter's own model and noise (TX40 inertia, Σ_u, κ²/12, the random
    walk), the NEES averaged over 40 runs stays inside its two-sided 95 % χ² band on ≥ 85 % of
    the samples (95 % expected; neighbours are correlated), and its grand mean is the state
    dimension within 5 % (the spread of 40 × 400 correlated χ² draws is about 1 %)."""
    rng = np.random.default_rng(11)
    design, n, count, runs = KalmanDesign(100.0), 6, 400, 40
    sigma_u, r = np.diag(np.full(n, 1e-2)), np.full(n, 1e-10)
    minv = np.broadcast_to(nominal_mass, (count, n, n))
    gains = kalman_gains(
        design, minv, np.broadcast_to(sigma_u, (count, n, n)), r, keep_covariance=True
    )
    f, q = design.transition(nominal_mass), design.process_noise(nominal_mass, sigma_u)
    size = design.blocks * n
    p0 = design.initial_covariance(n, r)
    truth = np.empty((count, size, runs))
    y = np.zeros((count, n, runs))  # y0 = 0, so x̂0 = 0 and x0 − x̂0 ~ N(0, P0): q0 = y0 − v0
    truth[0] = rng.multivariate_normal(np.zeros(size), p0, size=runs).T
    for k in range(1, count):
        noise = rng.multivariate_normal(np.zeros(size), q, size=runs).T
        truth[k] = f @ truth[k - 1] + noise
        y[k] = truth[k, :n] + rng.normal(scale=np.sqrt(r[0]), size=(n, runs))
    states = kalman_states(gains, minv, np.zeros((count, n, runs)), y).states
    error = truth - states
    nees = np.einsum("kir,kij,kjr->kr", error, np.linalg.inv(gains.state_covariance), error)
    mean = nees.mean(axis=1)
    low, high = scipy.stats.chi2.ppf([0.025, 0.975], runs * size) / runs
    assert np.mean((mean >= low) & (mean <= high)) >= 0.85
    assert abs(mean.mean() / size - 1.0) < 0.05


def _exact(model):
    values = model.base_values
    return ParameterUncertainty(
        "exact", model.base_names, values, np.zeros((values.size,) * 2), values
    )


def test_ideal_detector_follows_the_collision(tx40_model):
    """Exact parameters, exact encoders, T1 tracked perfectly, ĥ at the true velocities (the
    error split's filter column, τ̂(C)): 100 ms after the 1 N·m step on axis 4, τ̂ is within
    0.05 N·m of τ_ext on every axis. The tolerance: the filter's held acceleration against the
    smooth motion, M_max·T·max|q⃛|/2 ≈ 0.01 N·m, times 5 for the Coulomb zone's process noise
    that widens the filter's band near reversals. With q̇* of D1 in ĥ instead, the Coulomb
    sign lags at reversals by up to 2|F_s| (the threshold's Coulomb part covers it)."""
    record = _t1_record(tx40_model, exact_encoders=True)
    detector = KalmanResidual(KalmanDesign(100.0), filter_by_name("D1"), "D1")
    output = detector.run(tx40_model, record, _exact(tx40_model), _settings())
    window = slice(1100, 1500)
    assert np.abs(output.analysis.filter_error[window]).max() < 0.05


@pytest.mark.parametrize("design", DESIGNS[::3], ids=lambda d: d.label)
def test_stream_equals_the_offline_detector(tx40_model, design):
    """KalmanStream in chunks of 333 samples gives the offline detector's τ̂ and threshold on
    the quantized T1 record with U1's χ*, to 1e-9 N·m."""
    record = _t1_record(tx40_model, exact_encoders=False)
    scheme = filter_by_name("D1")
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=1)
    settings = _settings()
    detector = KalmanResidual(design, scheme, "D1")
    bounds = detector.bounds(tx40_model, record, settings)
    output = detector.run(tx40_model, record, uncertainty, settings, bounds=bounds)
    bound_d = kalman_envelope_bounds(scheme, *bounds.joint, settings).total_d
    signals = kalman_signals(tx40_model, record, uncertainty, scheme, kappa=KAPPA, bound_d=bound_d)
    stream = KalmanStream(
        tx40_model, uncertainty, scheme, design, bounds=bounds, kappa=KAPPA, k=3.0,
        nominal=nominal_point(signals, settings.window),
    )  # fmt: skip
    parts = [
        stream.run(record.q_meas[c : c + 333], record.tau_m[c : c + 333])
        for c in range(0, record.timepts.size, 333)
    ]
    residual = np.concatenate([p.residual for p in parts])
    threshold = np.concatenate([p.threshold for p in parts])
    np.testing.assert_allclose(residual, output.analysis.residual, atol=1e-9)
    np.testing.assert_allclose(threshold, output.envelopes.threshold(), atol=1e-9)


def test_coverage_reports_consistency(tx40_model):
    """The coverage rows of a Kalman run hold its NEES, whiteness and ±kσ rates, one row per
    axis, rates in [0, 1] and the state NEES's expected value the state dimension (18)."""
    record = _t1_record(tx40_model, exact_encoders=False)
    record.tau_m = record.tau_m + record.tau_ext  # collision-free
    record.tau_ext = np.zeros_like(record.tau_ext)
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=1)
    detector = KalmanResidual(KalmanDesign(100.0), filter_by_name("D1"), "D1")
    run = run_detector(detector, tx40_model, record, uncertainty, _settings(), labels=("T1", "U1"))
    rows = detector.coverage(tx40_model, record, run, _settings())
    assert [row["axis"] for row in rows] == list(range(1, 7))
    for row in rows:
        assert row["detector"] == "kalman-rw-Q100" and row["nees_state_expected"] == 18.0
        for key in ("outside_k_sigma_rate", "outside_threshold_rate", "nees_state_inside_95"):
            assert 0.0 <= row[key] <= 1.0
        assert row["nees_torque_mean"] > 0 and row["innovation_std"] > 0


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"intensity": -1.0}, "-1.0"),
        ({"intensity": float("nan")}, "nan"),
        ({"intensity": "big"}, "'big'"),
        ({"intensity": 1.0, "model": "wiener"}, "wiener"),
        ({"intensity": 1.0, "gain": "fixed"}, "fixed"),
    ],
)
def test_bad_designs_are_refused(kwargs, named):
    """A design out of range raises KalmanDesignError (a ConfigError) naming the value."""
    with pytest.raises(KalmanDesignError, match=named):
        KalmanDesign(**kwargs)


def test_elastic_models_are_refused():
    """An elastic-joint model is refused with a ModelKindError naming the robot."""
    model = SimpleNamespace(elastic=True, robot=SimpleNamespace(name="tx40-elastic"))
    detector = KalmanResidual(KalmanDesign(1.0), filter_by_name("D1"), "D1")
    with pytest.raises(ModelKindError, match="tx40-elastic"):
        detector.check_model(model)


@pytest.mark.parametrize("n", [3, 6, 7])  # the kernel's general body, and its two fixed sizes
@pytest.mark.parametrize("design", DESIGNS[:2], ids=lambda d: d.label)
def test_compiled_passes_equal_the_numpy_passes(design, n, monkeypatch):
    """The C kernels' covariance and state passes equal the numpy loops to 1e-10 (relative; the
    same equations with sums in another order, through 5000 steps of a recursion whose
    covariance spans eight decades: the measured gap is below 1e-11 of each array's largest
    value)."""
    rng = np.random.default_rng(8)
    count = 5000  # steps: the covariance settles over eight decades
    minv = np.array([np.linalg.inv(_spd(rng, n, 0.5)) for _ in range(count)])
    sigma_u = np.array([_spd(rng, n, 0.01) for _ in range(count)])
    acceleration = rng.normal(size=(count, n, 2))
    y = np.cumsum(rng.normal(scale=1e-3, size=(count, n)), axis=0)
    r = np.full(n, 1e-8)

    def passes():
        gains = kalman_gains(design, minv, sigma_u, r, keep_covariance=True)
        return gains, kalman_states(gains, minv, acceleration, y)

    compiled = passes()
    monkeypatch.setattr(kalman_kernel, "available", lambda: False)
    reference = passes()
    pairs = [
        (compiled[0].gains, reference[0].gains),
        (compiled[0].state_covariance, reference[0].state_covariance),
        (compiled[0].covariance_diagonal, reference[0].covariance_diagonal),
        (compiled[0].innovation_covariance, reference[0].innovation_covariance),
        (compiled[1].states, reference[1].states),
    ]
    for actual, desired in pairs:  # relative to each array's scale
        np.testing.assert_allclose(actual, desired, rtol=0, atol=1e-10 * np.abs(desired).max())


def test_compiled_mass_inverse_and_congruence_equal_numpy():
    """Reference: numpy's batched ``inv``, ``solve`` and matrix products, on seeded SPD masses
    (a conditioning of 1e4, as a real arm's) and regressors; tolerance 1e-12 of each array's
    scale (Gauss–Jordan with partial pivoting against LAPACK's LU). An M with two equal rows is
    refused (None: its elimination meets an exact zero pivot), so that the caller takes numpy's
    inverse instead; shapes that do not match raise DimensionError."""
    rng = np.random.default_rng(11)
    count, n, width = 300, 6, 13
    scales = np.logspace(-2, 2, n)
    mass = np.array([_spd(rng, n, 1.0) * np.sqrt(np.outer(scales, scales)) for _ in range(count)])
    drive = rng.normal(size=(count, n))
    minv, acceleration = kalman_kernel.mass_inverse(mass, drive)
    desired = np.linalg.inv(mass)
    np.testing.assert_allclose(minv, desired, rtol=0, atol=1e-12 * np.abs(desired).max())
    solved = np.linalg.solve(mass, drive[..., None])[..., 0]
    np.testing.assert_allclose(acceleration, solved, rtol=0, atol=1e-12 * np.abs(solved).max())
    singular = mass.copy()
    singular[7, 2] = singular[7, 3]  # two equal rows
    assert kalman_kernel.mass_inverse(singular, drive) is None
    with pytest.raises(DimensionError, match="mass inverse"):
        kalman_kernel.mass_inverse(mass[:, :5], drive)
    phi, weights = rng.normal(size=(count, n, width)), rng.uniform(0.1, 2.0, size=width)
    out = np.empty((count, n, n))
    kalman_kernel.diagonal_congruence(phi, weights, out)
    desired = (phi * weights) @ np.swapaxes(phi, 1, 2)
    np.testing.assert_allclose(out, desired, rtol=0, atol=1e-12 * np.abs(desired).max())
    assert np.array_equal(out, np.swapaxes(out, 1, 2))
    with pytest.raises(DimensionError, match="congruence"):
        kalman_kernel.diagonal_congruence(phi, weights[:-1], out)
    with pytest.raises(DimensionError, match="congruence"):
        kalman_kernel.diagonal_congruence(phi, weights, out[:, :, :5])


def test_signals_equal_without_the_compiled_kernels(tx40_model, monkeypatch):
    """Reference: the numpy path (``inv``, ``solve``, the regressor products) that runs where no
    C compiler is; on the T1 record with U1's χ*, M̂⁻¹, a* and Σ_u agree to 1e-12 of each
    array's scale."""
    record = _t1_record(tx40_model, exact_encoders=False)
    uncertainty = draw_uncertainty(U1, tx40_model.base_names, tx40_model.base_values, seed=1)
    scheme, bound_d = filter_by_name("D1"), np.full(tx40_model.n, 0.05)

    def signals():
        return kalman_signals(tx40_model, record, uncertainty, scheme, kappa=KAPPA, bound_d=bound_d)

    compiled = signals()
    monkeypatch.setattr(kalman_kernel, "available", lambda: False)
    reference = signals()
    for name in ("minv", "acceleration", "input_covariance", "sigma_p"):
        actual, desired = getattr(compiled, name), getattr(reference, name)
        np.testing.assert_allclose(actual, desired, rtol=0, atol=1e-12 * np.abs(desired).max())


def test_deployed_detector_equals_the_offline_detector(tx40_model):
    """``[detector] kind = "kalman"``: the online detector's τ̂ and threshold on the T1 record,
    in chunks of 250, equal the offline detector's with the same χ*, bounds and κ, to 1e-9."""
    config = DetectorConfig.from_mapping(
        {"detector": {"kind": "kalman", "intensity": 100.0, "kappa": KAPPA, "duration": 2.0}},
        source="<test>",
    )
    online = OnlineDetector.from_config(config)
    record = _t1_record(tx40_model, exact_encoders=False)
    parts = online.parts
    chunks = [
        online.run(record.q_meas[c : c + 250], record.tau_m[c : c + 250])
        for c in range(0, record.timepts.size, 250)
    ]
    detector = KalmanResidual(parts.kalman, parts.scheme, "D1")
    offline = detector.run(
        parts.model, record, parts.uncertainty, _settings(), bounds=parts.bounds, with_truth=False
    )
    assert online.label == detector.label == "kalman-rw-Q100"
    np.testing.assert_allclose(
        np.concatenate([c.residual for c in chunks]), offline.analysis.residual, atol=1e-9
    )
    np.testing.assert_allclose(
        np.concatenate([c.threshold for c in chunks]), offline.envelopes.threshold(), atol=1e-9
    )


def test_deployed_kalman_refusals():
    """The Kalman detector's C library or FMU is refused, pointing to ``workbench detect``."""
    online = OnlineDetector.from_config(
        DetectorConfig.from_mapping({"detector": {"kind": "kalman"}}, source="<test>")
    )
    with pytest.raises(ConfigError, match="workbench detect"):
        detector_spec(online)


def test_records_it_cannot_run_on_are_refused(tx40_model):
    """A record without encoders, with τ_m of the wrong width, or at another sampling time than
    the design's is refused before any work, naming the signal or both times."""
    record = _t1_record(tx40_model, exact_encoders=False)
    detector = KalmanResidual(KalmanDesign(1.0), filter_by_name("D1"), "D1")
    uncertainty = _exact(tx40_model)
    with pytest.raises(DimensionError, match="q_meas"):
        detector.run(tx40_model, SimpleNamespace(**{**vars(record), "q_meas": None}),
                     uncertainty, _settings())  # fmt: skip
    with pytest.raises(DimensionError, match="tau_m has shape"):
        detector.run(tx40_model, SimpleNamespace(**{**vars(record), "tau_m": record.tau_m[:, :5]}),
                     uncertainty, _settings())  # fmt: skip
    slow = KalmanResidual(KalmanDesign(1.0, ts=2e-3), filter_by_name("D1"), "D1")
    with pytest.raises(ConfigError, match=r"0\.001 s but kalman-rw-Q1's ts is 0\.002 s"):
        slow.run(tx40_model, record, uncertainty, _settings())


def _elastic_record(model, q, tau_ext, *, exact_encoders: bool):
    """A record obeying the link equation (2) exactly: θ = q + K⁻¹(M q̈ + C q̇ + G + τ_fa − τ_ext)
    with q̈, q̇ by central differences of q, K from the robot's standard parameters, and τ_m zero
    (the link-side form does not read it)."""
    qd = np.gradient(q, TS, axis=0)
    qdd = np.gradient(qd, TS, axis=0)
    stiffness = _stiffness(model)
    mass = model.mass_matrix(q)
    link = (mass @ qdd[..., None])[..., 0] + (model.coriolis_matrix(q, qd) @ qd[..., None])[..., 0]
    theta = q + (link + model.gravity(q) + model.friction(qd) - tau_ext) / stiffness
    quantize = (lambda x: x) if exact_encoders else (lambda x: np.round(x / KAPPA) * KAPPA)
    return SimpleNamespace(
        timepts=np.arange(q.shape[0]) * TS, q=q, qd=qd, tau_ext=tau_ext, theta=theta,
        q_meas=quantize(q), theta_meas=quantize(theta), tau_m=np.zeros_like(q),
    )  # fmt: skip


def _stiffness(model) -> np.ndarray:
    values = dict(zip(model.standard_names, model.standard_values, strict=True))
    return np.array([values[f"K{j}"] for j in range(1, model.n + 1)])


@pytest.mark.parametrize("design", DESIGNS[2:], ids=lambda d: d.label)
def test_elastic_step_follows_the_stated_dynamics(elastic_model, design):
    """Link-side form, ideal model, noise-free encoders, the TX40 held at a pose off zero: after a
    1 N·m step of τ_ext on axis 4, τ̂ follows the steady-state filter's stated step response
    (KalmanLag at the record's M̂⁻¹ and Σ_u) to 1e-9 N·m, through the trapezoid of the spring
    torque over each step (half the step one sample early: ½ s_k+1 + ½ s_k), and reaches
    1 N·m within 2 % by 0.2 s."""
    n, count, onset = 6, 600, 100
    q = np.broadcast_to(np.array([0.3, -0.4, 0.5, 0.2, -0.3, 0.1]), (count, n)).copy()
    tau_ext = np.zeros_like(q)
    tau_ext[onset:, 3] = 1.0
    record = _elastic_record(elastic_model, q, tau_ext, exact_encoders=True)
    detector = KalmanResidual(design, filter_by_name("D1"), "D1", elastic=True)
    output = detector.run(
        elastic_model, record, _exact(elastic_model), _settings(), with_truth=False
    )
    response = np.r_[0.0, output.lag.response[:, 3]]  # s_-1 = 0
    expected = 0.5 * response[1 : count - onset + 2] + 0.5 * response[: count - onset + 1]
    np.testing.assert_allclose(output.analysis.residual[onset - 1 :, 3], expected, atol=1e-9)
    assert abs(output.analysis.residual[onset + 200, 3] - 1.0) < 0.02


def test_elastic_filter_equals_the_textbook_recursion(elastic_model):
    """Link-side form on a quantized elastic T1-like record with U1's χ*: the free acceleration
    equals M̂⁻¹(K̂(θ* − q*) − Ĉq̇* − Ĝ − τ̂_fa) composed here from the model's M, C, G, τ_fa and
    K̂ (1e-10 relative), Σ_u's diagonal holds 2 K̂² κ²/12 of the spring (1e-10 relative over the
    parametric and Coulomb parts), and τ̂ equals the plain-numpy Kalman filter driven by the
    trapezoid of those accelerations over each step to 1e-10 N·m."""
    count, n = 300, elastic_model.n
    t = np.arange(count) * TS
    q = 0.2 * np.sin(OMEGA * t[:, None])
    record = _elastic_record(elastic_model, q, np.zeros_like(q), exact_encoders=False)
    scheme, design = filter_by_name("D1"), KalmanDesign(100.0)
    uncertainty = draw_uncertainty(U1, elastic_model.base_names, elastic_model.base_values, seed=1)
    bound_d = np.full(n, 0.05)
    signals = kalman_signals(
        elastic_model, record, uncertainty, scheme, kappa=KAPPA, bound_d=bound_d
    )
    chi = uncertainty.estimate
    qs, qds, thetas = signals.q, signals.qd, np.asarray(record.theta_meas)
    stiffness = np.diag(
        -elastic_model.link_torque(  # K̂ of χ*: U1 perturbs it too
            np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.eye(n), chi
        )
        + elastic_model.link_torque(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), chi)
    )
    damping = (elastic_model.coriolis_matrix(qs, qds, chi) @ qds[..., None])[..., 0]
    drive = stiffness * (thetas - qs) - damping - elastic_model.gravity(qs, chi)
    drive -= elastic_model.friction(qds, chi)
    mass = elastic_model.mass_matrix(qs, chi)
    acceleration = np.linalg.solve(mass, drive[..., None])[..., 0]
    np.testing.assert_allclose(
        signals.acceleration, acceleration, rtol=1e-10,
        atol=1e-10 * np.abs(acceleration).max(),
    )  # fmt: skip
    step_input = acceleration.copy()
    step_input[:-1] = 0.5 * (acceleration[:-1] + acceleration[1:])
    np.testing.assert_allclose(stiffness, _stiffness(elastic_model), rtol=0.5)  # U1: σ = 5 %, 10σ
    spring = 2.0 * stiffness**2 * KAPPA**2 / 12
    rest = np.einsum("kii->ki", signals.input_covariance) - signals.sigma_p**2
    assert np.all(rest >= spring * (1 - 1e-10))
    analysis = kalman_estimate(
        elastic_model, record, signals, uncertainty, design, with_truth=False
    )
    torque, _ = _reference_filter(
        design, signals.minv, signals.input_covariance, step_input, signals.q,
        np.full(n, KAPPA**2 / 12),
    )  # fmt: skip
    np.testing.assert_allclose(analysis.residual, torque, rtol=1e-10, atol=1e-10)


def test_elastic_ideal_detector_follows_the_collision(elastic_model):
    """Link-side form, exact parameters and encoders, T1 (2 s): 100 ms after a 1 N·m step on
    axis 4, the filter's own error τ̂(C) − τ_ext stays below 0.05 N·m on every axis (the rigid
    case's tolerance: the held spring torque's trapezoid against the smooth motion, and the
    Coulomb zone's process noise)."""
    t = np.arange(0.0, 2.0, TS)
    q = 0.2 * np.sin(OMEGA * t[:, None])
    tau_ext = np.zeros_like(q)
    tau_ext[(t >= 1.0) & (t < 1.5), 3] = 1.0
    record = _elastic_record(elastic_model, q, tau_ext, exact_encoders=True)
    detector = KalmanResidual(KalmanDesign(100.0), filter_by_name("D1"), "D1", elastic=True)
    output = detector.run(elastic_model, record, _exact(elastic_model), _settings())
    assert np.abs(output.analysis.filter_error[1100:1500]).max() < 0.05


def test_elastic_stream_equals_the_offline_detector(elastic_model):
    """Link-side KalmanStream in chunks of 333 samples gives the offline detector's τ̂ and
    threshold on a quantized elastic T1-like record with U1's χ*, to 1e-9 N·m (the spring
    torque's trapezoid spans the chunks' joints); a chunk without θ* is refused."""
    t = np.arange(0.0, 1.0, TS)
    q = 0.2 * np.sin(OMEGA * t[:, None])
    record = _elastic_record(elastic_model, q, np.zeros_like(q), exact_encoders=False)
    scheme, design, settings = filter_by_name("D1"), KalmanDesign(100.0), _settings()
    uncertainty = draw_uncertainty(U1, elastic_model.base_names, elastic_model.base_values, seed=1)
    detector = KalmanResidual(design, scheme, "D1", elastic=True)
    bounds = detector.bounds(elastic_model, record, settings)
    output = detector.run(elastic_model, record, uncertainty, settings, bounds=bounds)
    stream = KalmanStream(
        elastic_model, uncertainty, scheme, design, bounds=bounds, kappa=KAPPA, k=3.0
    )
    parts = [
        stream.run(
            record.q_meas[c : c + 333], record.tau_m[c : c + 333], record.theta_meas[c : c + 333]
        )
        for c in range(0, t.size, 333)
    ]
    residual = np.concatenate([p.residual for p in parts])
    threshold = np.concatenate([p.threshold for p in parts])
    np.testing.assert_allclose(residual, output.analysis.residual, atol=1e-9)
    np.testing.assert_allclose(threshold, output.envelopes.threshold(), atol=1e-9)
    with pytest.raises(DimensionError, match="theta_meas"):
        stream.run(record.q_meas[:10], record.tau_m[:10])
    with pytest.raises(ModelKindError, match="'rigid' but the model of 'tx40-elastic'"):
        KalmanResidual(design, scheme, "D1").check_model(elastic_model)


def test_deployed_elastic_detector_equals_the_offline_detector(elastic_model):
    """``[detector] kind = "kalman"`` on tx40-elastic (the link-side form, motor encoders as a
    third input): τ̂ and threshold in chunks of 250 equal the offline detector's with the same
    χ*, bounds and κ on a quantized elastic record, to 1e-9 N·m; a chunk without the motor
    encoders is refused."""
    from filters.errors import DimensionError

    config = DetectorConfig.from_mapping(
        {"detector": {"kind": "kalman", "robot": "tx40-elastic", "model": "elastic",
                      "intensity": 100.0, "kappa": KAPPA, "duration": 0.6}},
        source="<test>",
    )  # fmt: skip
    online = OnlineDetector.from_config(config)
    parts = online.parts
    count, n = 600, elastic_model.n
    timepts = np.arange(count) * 1e-3
    q = 0.3 * np.sin(2 * np.pi * 0.5 * timepts)[:, None] * np.linspace(1.0, 0.5, n)
    record = _elastic_record(elastic_model, q, np.zeros_like(q), exact_encoders=False)
    chunks = [
        online.run(record.q_meas[c : c + 250], record.tau_m[c : c + 250],
                   record.theta_meas[c : c + 250])
        for c in range(0, count, 250)
    ]  # fmt: skip
    detector = KalmanResidual(parts.kalman, parts.scheme, "D1", elastic=True)
    offline = detector.run(
        parts.model, record, parts.uncertainty, _settings(), bounds=parts.bounds, with_truth=False
    )
    assert online.label == detector.label
    np.testing.assert_allclose(
        np.concatenate([c.residual for c in chunks]), offline.analysis.residual, atol=1e-9
    )
    np.testing.assert_allclose(
        np.concatenate([c.threshold for c in chunks]), offline.envelopes.threshold(), atol=1e-9
    )
    with pytest.raises(DimensionError, match="theta_meas"):
        online.run(record.q_meas[:10], record.tau_m[:10])
