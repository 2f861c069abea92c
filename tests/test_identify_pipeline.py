"""The identification pipeline end to end on tx40: optimized trajectory, co-simulated plant FMU
with encoder quantization and torque noise, conditioning, least squares, cross-validation."""

from __future__ import annotations

import numpy as np
import pytest

from identification.observation import IdentificationError
from workbench.identify.data import read_recording
from workbench.identify.pipeline import IdentifyOptions, identify

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = pytest.mark.xdist_group("test_identify_pipeline")

SMALL = {"harmonics": 3, "duration": 10.0, "max_iterations": 20}
"""Small but real: 3 harmonics at 0.1 Hz, 10 s of co-simulation, 20 IPOPT iterations."""


@pytest.fixture(scope="module")
def small_run(compiled_cache):
    stages = []
    result = identify(
        IdentifyOptions(**SMALL, torque_noise=0.5),
        progress=lambda stage, done, total: stages.append((stage, done, total)),
    )
    return result, stages


def assert_chi2_consistent(estimates, probability=0.999):
    """Σ δχᵀ Σ⁻¹ δχ over the estimates inside χ²(Σ n_b)'s two-sided ``probability`` band: for
    Gaussian errors with the reported covariance each quadratic form is χ²(n_b). Too small a
    sum says Σ is too large, too large a sum says it is too small (or the errors are biased)."""
    from scipy import stats

    total = sum(e.errors @ np.linalg.solve(e.covariance, e.errors) for e in estimates)
    dof = sum(e.errors.size for e in estimates)
    low, high = stats.chi2.ppf([(1 - probability) / 2, (1 + probability) / 2], dof)
    assert low <= total <= high, (
        f"Σ δχᵀΣ⁻¹δχ = {total:.1f} outside χ²({dof}): [{low:.0f}, {high:.0f}]"
    )


def test_errors_are_consistent_with_the_reported_covariance(small_run):
    """Reference: the true base parameters of the plant. With quantization (κ = 6e-6 rad) and
    0.5 N·m torque noise, δχᵀ Σ⁻¹ δχ inside χ²(52)'s two-sided 99.9 % band [25, 92] (measured
    54.1; the largest |δχ_i|/σ_i 3.8). A σ 45 % too small (the issue's example) gives 179, and
    a σ 2× too large 13.5: both fail, where "≥ 90 % within 3σ" passed any inflated Σ. The
    systematic part of the residual that least squares' σ² cannot see (sign(q̇) friction near
    the stiction rows kept, the derivative error of the 20 Hz conditioning) is not large enough
    here to leave the band; the repeated test below resolves a 10 % error in σ."""
    result, _ = small_run
    assert_chi2_consistent([result.estimate])


def test_well_identified_parameters_are_close_to_the_truth(small_run):
    """Parameters with %σ < 5 (8): relative error below 25 %, i.e. 5σ at the largest %σ allowed
    (3σ would be 15 %; the margin is the systematic part above). Measured: at most 1.1 %."""
    estimate = small_run[0].estimate
    good = estimate.percent_std < 5.0
    assert good.sum() >= 15  # the 12 friction parameters and the large inertias (measured 18)
    relative = np.abs(estimate.errors[good] / estimate.true_values[good])
    np.testing.assert_array_less(relative, 0.25)


def test_result_carries_provenance_and_cross_validation(small_run):
    """Cross-validation on the seed + 1 trajectory: relative RMS torque error below 10 % per
    joint (the 0.5 N·m noise against torques of 5–50 N·m RMS; measured below 5 %)."""
    result, stages = small_run
    metadata = result.estimate.metadata
    assert metadata["source"] == "co-simulation" and metadata["seed"] == 0
    assert len(metadata["trajectory"]["sine"][0]) == SMALL["harmonics"]
    assert metadata["conditioning"]["decimation"] == 10
    assert result.excitation.after < result.excitation.before
    np.testing.assert_array_less(result.validation.relative, 0.10)
    assert {"excitation", "co-simulation", "validation co-simulation"} <= {s[0] for s in stages}
    assert stages[-1][1] == stages[-1][2]
    assert 0.5 < result.kept_fraction < 1.0


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_data_file_gives_the_in_memory_result(small_run, tmp_path, suffix):
    """Reference: the in-memory estimate of the same recording. CSV is written with 17
    significant digits, so the parameters agree to 1e-9 relative (measured: bit-equal)."""
    result, _ = small_run
    path = tmp_path / f"record{suffix}"
    (result.data.to_parquet if suffix == ".parquet" else result.data.to_csv)(path, index=False)
    if suffix == ".csv":
        result.data.to_csv(path, index=False, float_format="%.17g")
    options = IdentifyOptions(**SMALL, data=path)
    from_file = identify(options)
    np.testing.assert_allclose(from_file.estimate.values, result.estimate.values, rtol=1e-9)
    np.testing.assert_allclose(
        from_file.estimate.covariance, result.estimate.covariance, rtol=1e-7, atol=0
    )
    assert from_file.estimate.true_values is None  # measured data: the truth is unknown
    assert from_file.excitation is None and from_file.validation is None


def test_missing_columns_are_all_listed(tmp_path, small_run):
    path = tmp_path / "partial.csv"
    small_run[0].data.drop(columns=["q_meas2", "q2", "tau_m5", "t"]).to_csv(path, index=False)
    with pytest.raises(IdentificationError, match=r"partial\.csv: missing columns") as error:
        read_recording(path, n=6, elastic=True)
    message = str(error.value)
    for column in ("t", "q_meas2 (or q2)", "tau_m5", "theta_meas1 (or theta1)", "theta_meas6"):
        assert column in message


@pytest.mark.slow
def test_covariance_consistency_over_seeded_repetitions(compiled_cache):
    """Four seeds of the default pipeline (5 harmonics, 20 s, 30 IPOPT iterations, 0.5 N·m):
    Σ δχᵀ Σ⁻¹ δχ inside χ²(4 × 52)'s two-sided 99.9 % band [147, 282]
    (:func:`assert_chi2_consistent`). An unbiased estimate whose σ is 20 % too large or too
    small on every parameter gives 144 or 300 and fails; the synthetic test of
    test_identification_estimation (20 runs) resolves 10 %. The cross-validation, which does
    not enter the estimate, is skipped."""
    runs = [identify(IdentifyOptions(seed=seed, cross_validation=False)) for seed in range(4)]
    assert all(run.validation is None for run in runs)
    assert_chi2_consistent([run.estimate for run in runs])


@pytest.mark.slow
def test_elastic_plant_identifies_the_stiffness(compiled_cache):
    """tx40-elastic co-simulated (8 RK4 substeps, PID at 5 Hz on θ_meas, 0.5 N·m noise), the
    elastic model (6) from q_meas and θ_meas by WLS. Reference: the catalog K1…K6.

    Honest bounds, from what limits each axis: the proximal axes, whose deflections θ − q reach
    1e-4–4e-4 rad (17–70 κ), give K to 2 % (measured 0.5 %, 0.02 %, 0.1 %); the wrist axes 4–5,
    with deflections of a few κ after the 20 Hz low-pass, to 30 % (measured −15 %, −17 %); K6
    (6000 N·m/rad against the smallest wrist torques) is not identifiable from these
    quantized positions, and the estimate says so with %σ > 50 (measured 91 %). 32 substeps
    give the same picture, so quantization of θ and q, not the integration, is the limit. With
    the default 10 Hz PID this elastic loop goes unstable (hence the 5 Hz elastic default)."""
    estimate = identify(IdentifyOptions(robot="tx40-elastic", elastic=True)).estimate
    index = [estimate.names.index(f"K{j}") for j in range(1, 7)]
    ratio = estimate.values[index] / estimate.true_values[index]
    np.testing.assert_allclose(ratio[:3], 1.0, rtol=0.02)
    np.testing.assert_allclose(ratio[3:5], 1.0, rtol=0.30)
    assert estimate.percent_std[index[5]] > 50.0
