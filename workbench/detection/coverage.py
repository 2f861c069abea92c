"""Monte Carlo coverage of the envelopes: how often the actual errors leave them.

The identified model χ* and its covariance Σ are fixed (they are what a detector has); the truth
varies, χ = χ* − δχ with δχ ~ N(0, Σ), over seeded draws. Each draw gives δτ^p = φ(q, q̇, q̈) δχ
along the co-simulated motion (Coulomb columns left out, as (21)), compared with the fixed
±k σ_p envelope: the fraction of samples outside, beside the nominal P(|Z| > k) (0.27 % for
k = 3), and the fraction of whole trajectories with at least one excursion. Both for the online
envelope (σ_p evaluated at the estimated states q*, q̇*, q̈*, what a detector computes) and for
σ_p at the true states (where δτ^p is Gaussian with exactly that deviation, so the nominal rate
must come out: the check of the computation). The gap between the two is the cost of evaluating
the envelope on filtered, lagging estimates of a closed-loop motion whose true acceleration is
jerky (friction flips and quantization-driven corrections). The differentiation
error does not depend on δχ; its rate outside the worst-case bound is that of the run itself.
A bound that does not hold is a finding to show: the rates are reported as measured.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from identification import DynamicModel
from identification.compiled import evaluation_threads
from workbench.detection import excursion_kernel
from workbench.detection.chunks import kept_whole, sample_chunks
from workbench.detection.elastic import formulation_rows
from workbench.detection.envelopes import parametric_sigma
from workbench.detection.momentum import true_velocities
from workbench.detection.momentum_envelopes import observer_phi_chunks
from workbench.detection.observer import MomentumObserver
from workbench.detection.parallel import ordered_map
from workbench.detection.residuals import coulomb_indices, covariance_without_coulomb
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import ParameterUncertainty, derived_seed
from workbench.simulation.recording import Recording

if TYPE_CHECKING:
    from workbench.detection.runs import DetectorRun

DRAW_CHUNK = 50


def nominal_rate(k: float) -> float:
    """P(|Z| > k) for a standard normal Z (0.27 % for k = 3).

    Parameters
    ----------
    k : float
        Coverage factor.

    Returns
    -------
    float
        The two-sided tail probability erfc(k/√2).
    """
    return math.erfc(k / math.sqrt(2.0))


def true_regressor(
    model: DynamicModel, record: Recording, formulation: str, window: slice, *, shared: bool = False
) -> np.ndarray:
    """φ along the true motion: (5) for the rigid model, the formulation's rows of (6) if elastic.

    The elastic rows are those of :func:`workbench.detection.elastic.formulation_rows`.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.
    record : Recording
        The plant's motion ``q, qd, qdd`` (and ``theta, thetad, thetadd``).
    formulation : {"rigid", "fl1", "fl2"}
        Which regressor rows.
    window : slice
        The samples.
    shared : bool
        The rigid model's shared, read-only φ (``DynamicModel.regressor(shared=True)``).

    Returns
    -------
    numpy.ndarray
        (samples of the window, n, n_b).
    """
    if formulation == "rigid":
        states = (record.q[window], record.qd[window], record.qdd[window])
        return model.regressor(*states, shared=shared)
    names = ("q", "qd", "qdd", "theta", "thetad", "thetadd")
    return formulation_rows(model, [getattr(record, name)[window] for name in names], formulation)


def parametric_excursions(
    model: DynamicModel, record: Recording, run: DetectorRun, *, draws: int, seed: int, skip: int
) -> dict[str, np.ndarray]:
    """Per axis: fraction of samples and of trajectories where |φ δχ| > k σ_p, over ``draws``.

    Both for the online envelope (σ_p at the estimated states) and for σ_p at the true states.

    Parameters
    ----------
    model : identification.DynamicModel
        The run's model.
    record : Recording
        The co-simulated record of the run (the truth).
    run : DetectorRun
        A direct residual's run (its formulation, χ*, Σ_χ* and envelopes).
    draws : int
        Draws of δχ.
    seed : int
        Seed of the draws.
    skip : int
        Samples left out at the start.

    Returns
    -------
    dict
        As :func:`excursion_rates`.
    """
    coulomb = coulomb_indices(model.base_names)
    covariance = run.parameters.covariance
    plain = covariance_without_coulomb(covariance, model.base_names)
    online = run.envelopes.parametric[skip:]
    samples = len(run.envelopes.parametric)

    def chunks():
        if kept_whole(sample_chunks(samples)):  # the record's φ its error terms δτ^p (21) shared
            phi = true_regressor(model, record, run.formulation, slice(0, samples), shared=True)
            yield phi[skip:], online, run.envelopes.k * parametric_sigma(phi[skip:], plain)
            return
        for chunk in sample_chunks(len(online)):
            window = slice(skip + chunk.start, skip + chunk.stop)
            phi = true_regressor(model, record, run.formulation, window)
            yield phi, online[chunk], run.envelopes.k * parametric_sigma(phi, plain)

    return chunked_excursion_rates(chunks(), covariance, draws=draws, seed=seed, left_out=coulomb)


def excursion_rates(
    phi: np.ndarray,
    online: np.ndarray,
    true_states: np.ndarray,
    covariance: np.ndarray,
    *,
    draws: int,
    seed: int,
) -> dict[str, np.ndarray]:
    """Rates at which φ δχ, δχ ~ N(0, Σ) seeded, leaves two envelopes.

    Parameters
    ----------
    phi : numpy.ndarray
        (N, n, n_b) regressor of the error along the true motion (δτ^p = φ δχ).
    online, true_states : numpy.ndarray
        (N, n) envelope half-widths to test (online, and at the true states), N·m.
    covariance : numpy.ndarray
        (n_b, n_b) Σ (positive semi-definite).
    draws : int
        Number of draws of δχ.
    seed : int
        Seed of ``numpy.random.default_rng`` for the draws.

    Returns
    -------
    dict
        ``{"online": (2, n), "true": (2, n)}``: row 0 the fraction of samples outside, row 1 the
        fraction of draws (whole trajectories) with at least one sample outside.
    """
    chunks = ((phi[c], online[c], true_states[c]) for c in sample_chunks(len(phi)))
    return chunked_excursion_rates(chunks, covariance, draws=draws, seed=seed)


def chunked_excursion_rates(
    chunks: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]],
    covariance: np.ndarray,
    *,
    draws: int,
    seed: int,
    left_out: Sequence[int] = (),
) -> dict[str, np.ndarray]:
    """:func:`excursion_rates` over consecutive chunks of samples, the draws shared by all.

    Only a chunk's regressor and its errors for a block of draws per thread are held at a time,
    so the memory does not grow with the length of the run. The blocks of draws share
    :func:`identification.compiled.evaluation_threads` threads; the rates do not depend on how
    many (integer counts, disjoint flags).

    Parameters
    ----------
    chunks : iterable of tuple
        (φ (m, n, n_b), online (m, n), true_states (m, n)) of consecutive samples.
    covariance : numpy.ndarray
        (n_b, n_b) Σ (positive semi-definite).
    draws : int
        Number of draws of δχ.
    seed : int
        Seed of ``numpy.random.default_rng`` for the draws.
    left_out : sequence of int
        Parameters whose errors are left out, as if their columns of φ were zero (the Coulomb
        ones, as (21)): they are drawn all the same, so that the others' draws do not change.

    Returns
    -------
    dict
        As :func:`excursion_rates`.
    """
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    factor = eigenvectors * np.sqrt(np.maximum(eigenvalues, 0.0))  # Σ = F Fᵀ, PSD-safe
    drawn = np.any(factor != 0.0, axis=1)  # the parameters that vary (the others: δχ_k = 0)
    drawn[list(left_out)] = False
    rng = np.random.default_rng(seed)
    blocks = []
    for start in range(0, draws, DRAW_CHUNK):  # the draws in the order of the seeded stream
        count = min(DRAW_CHUNK, draws - start)
        delta = rng.standard_normal((count, len(covariance))) @ factor.T
        blocks.append(np.ascontiguousarray(delta.T, dtype=np.float32))
    starts = np.cumsum([0] + [block.shape[1] for block in blocks[:-1]])
    counts, ever, samples = None, None, 0
    threads = min(evaluation_threads(), len(blocks))
    for phi, online, true_states in chunks:
        m, n = phi.shape[:2]
        if counts is None:  # row 0: the online envelope, row 1: the one at the true states
            counts = np.zeros((2, n), dtype=np.int64)
            ever = np.zeros((2, n, draws), dtype=np.uint8)
        samples += m
        # One product per axis and block of draws, in single precision: its rounding (~1e-7
        # relative) moves a sample across an envelope far less often than once per run.
        rows = axis_rows(phi, drawn)
        envelopes = [np.ascontiguousarray(e, dtype=np.float32) for e in (online, true_states)]
        work = partial(_block_counts, rows, envelopes=envelopes, ever=ever)
        counts += sum(ordered_map(work, list(zip(blocks, starts, strict=True)), threads))
    return {
        name: np.stack([counts[row] / (draws * samples), ever[row].mean(axis=1)])
        for row, name in enumerate(("online", "true"))
    }


def axis_rows(phi: np.ndarray, drawn: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each axis's regressor rows in single precision, on the columns that can move its error.

    Axis j's error φ_j δχ sums only the columns that are non-zero on that axis in this chunk
    and whose parameter is drawn: the others add exact zeros. The regressor's structure leaves
    most columns out (a joint's torque depends only on the links after it and on its own
    friction): 104 of tx40's 6 × 52 remain with U1, once the Coulomb columns (not in ``drawn``:
    left out, as (21)) and the parameters known exactly (not drawn) are left out. The errors
    equal those of the whole product to rounding: bit for bit in the default and the golden
    studies (measured with OpenBLAS's SkylakeX kernel), where the products are large; on small
    ones (a record's short last chunk, a block of a single draw) OpenBLAS takes other kernels,
    whose sums may differ in the last bit.

    Parameters
    ----------
    phi : numpy.ndarray
        (m, n, n_b) regressor of the error on a chunk.
    drawn : numpy.ndarray
        (n_b,) boolean: the parameters whose δχ is not identically zero and whose errors count.

    Returns
    -------
    list of tuple
        Per axis, (columns (k_j,) int, rows (m, k_j) C-contiguous float32).
    """
    used = drawn & np.any(phi != 0.0, axis=0)  # (n, n_b)
    return [
        (columns, np.ascontiguousarray(phi[:, axis, columns], dtype=np.float32))
        for axis, columns in enumerate(np.flatnonzero(row) for row in used)
    ]


def _block_counts(rows, block_and_first, *, envelopes, ever) -> np.ndarray:
    """One block of draws on one of the pool's threads: its errors φ δχ axis by axis (one-thread
    BLAS products, :func:`axis_rows`), its flags in its own draws' place; returns its (2, n)
    counts."""
    block, first = block_and_first
    m, n = envelopes[0].shape
    errors = np.empty((n, m, block.shape[1]), dtype=np.float32)  # axis-major
    for axis, (columns, regressor) in enumerate(rows):  # no column: a product of zeros
        np.matmul(regressor, block[columns], out=errors[axis])
    counts = np.zeros((2, n), dtype=np.int64)
    _count(errors, *envelopes, counts, ever, first)
    return counts


def _count(errors, online, truth, counts, ever, first) -> None:
    """:func:`workbench.detection.excursion_kernel.count_excursions`, in numpy without a C
    compiler (the same comparisons of the same numbers)."""
    if excursion_kernel.available():
        excursion_kernel.count_excursions(errors, online, truth, counts, ever, first)
        return
    np.abs(errors, out=errors)
    for row, envelope in enumerate((online, truth)):
        outside = errors > envelope.T[:, :, None]
        counts[row] += np.count_nonzero(outside, axis=(1, 2))
        ever[row][:, first : first + errors.shape[2]] |= outside.any(axis=1)


def coverage_rows(
    model: DynamicModel, record: Recording, run: DetectorRun, settings: AnalysisSettings
) -> list[dict]:
    """Rows of the coverage table for one direct-residual run, one per axis.

    Parameters
    ----------
    model : identification.DynamicModel
        The run's model.
    record : Recording
        The co-simulated record of the run.
    run : DetectorRun
        The direct residual's run; the draws' seed derives from its label.
    settings : AnalysisSettings
        Draws, k, seed and settle samples.

    Returns
    -------
    list of dict
        One row per axis: the run's labels, the nominal rate and the measured rates.
    """
    skip = settings.settle_samples
    rates = parametric_excursions(
        model,
        record,
        run,
        draws=settings.monte_carlo_draws,
        seed=derived_seed(settings.seed, f"coverage-{run.label}"),
        skip=skip,
    )
    outside_d = (
        np.abs(run.analysis.differentiation_error[skip:]) > run.envelopes.differentiation[skip:]
    )
    return [
        {
            **run.head(),
            "axis": j + 1,
            **_rates_row(settings.monte_carlo_draws, settings.k, rates, outside_d, j),
        }
        for j in range(model.n)
    ]


def observer_coverage_rows(
    model: DynamicModel,
    record: Recording,
    uncertainty: ParameterUncertainty,
    observer: MomentumObserver,
    settings: AnalysisSettings,
    *,
    computed: tuple,
    label: str,
    draws: int | None = None,
) -> list[dict]:
    """Monte Carlo coverage of the observer's envelopes, one row per axis.

    Parametric part: χ = χ* − δχ, δχ ~ N(0, Σ) seeded draws; the fraction of samples (and of
    trajectories) where |Φ_O(true) δχ| leaves the online ±kσ_p (Φ_O at the estimated states)
    and the one at the true states. Differentiation part: the fraction of samples where the
    actual δr^d leaves its envelope, and whether it ever does.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.
    record : Recording
        The co-simulated record (the truth).
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    observer : MomentumObserver
        Gain and form.
    settings : AnalysisSettings
        Draws, k, seed and settle samples.
    computed : tuple
        (ObserverAnalysis with the truth, Envelopes) of this record, uncertainty and observer.
    label : str
        What the draws' seed is derived from (with ``settings.seed``): the run's label, so that
        runs draw independently.
    draws : int, optional
        Default ``settings.monte_carlo_draws``.

    Returns
    -------
    list of dict
        One row per axis: the observer's label, the nominal rate and the measured rates.
    """
    draws = draws or settings.monte_carlo_draws
    skip = settings.settle_samples
    analysis, env = computed
    coulomb, covariance = coulomb_indices(model.base_names), uncertainty.covariance
    plain = covariance_without_coulomb(covariance, model.base_names)
    truth = true_velocities(record, elastic=model.elastic)

    def chunks():
        for window, phi, _ in observer_phi_chunks(model, observer, truth):
            kept = slice(max(skip - window.start, 0), None)  # settled samples only
            if window.stop <= skip:
                continue
            online = env.parametric[max(window.start, skip) : window.stop]
            yield phi[kept], online, settings.k * parametric_sigma(phi[kept], plain)

    seed = derived_seed(settings.seed, f"coverage-{label}")
    rates = chunked_excursion_rates(chunks(), covariance, draws=draws, seed=seed, left_out=coulomb)
    outside_d = np.abs(analysis.differentiation_error[skip:]) > env.differentiation[skip:]
    return [
        {
            "detector": observer.label,
            "axis": j + 1,
            **_rates_row(draws, settings.k, rates, outside_d, j),
        }
        for j in range(model.n)
    ]


def _rates_row(draws: int, k: float, rates: dict, outside_d: np.ndarray, j: int) -> dict:
    """The coverage columns of axis ``j`` (0-based)."""
    return {
        "draws": draws,
        "k": k,
        "nominal_rate": nominal_rate(k),
        "outside_p_rate": rates["online"][0, j],
        "outside_p_trajectories": rates["online"][1, j],
        "outside_p_rate_true_states": rates["true"][0, j],
        "outside_p_trajectories_true_states": rates["true"][1, j],
        "outside_d_rate": float(outside_d[:, j].mean()),
        "outside_d_any": bool(outside_d[:, j].any()),
    }
