"""``workbench bench identification``: least squares on 60 000 rows and the excitation optimization.

Measured in one run on the rigid tx40 model (each estimation figure the median of several repeats
after a warm-up; compilation is cached and not timed):

- ordinary least squares and per-joint weighted least squares with covariance
  (:mod:`identification.least_squares`, (5)–(8)) on 10 s of 1 kHz data: 10 000 samples × 6 joints
  = 60 000 rows of the base regressor along a seeded Fourier trajectory, exact states and torques
  with white noise, no decimation; the time includes the checks (rank, NaN) of the problem;
- building that observation matrix (the compiled base regressor);
- the IPOPT excitation optimization (:func:`identification.excitation.optimize_excitation`) with
  the pipeline's defaults, once, with its gradient evaluations.

Target (issue 5): under 1 s for each estimation. The figures are reported, not asserted.
"""

from __future__ import annotations

import time

import numpy as np

from identification import DynamicModel, load_robot
from identification.excitation import JointLimits, optimize_excitation, random_fourier_trajectory
from identification.least_squares import OrdinaryLeastSquares, WeightedLeastSquares, estimate
from identification.observation import observation_problem
from workbench.bench.timing import median_seconds


def benchmark_identification(
    robot_name: str = "tx40",
    *,
    duration: float = 10.0,
    ts: float = 1e-3,
    repeats: int = 3,
    harmonics: int = 5,
    max_iterations: int = 30,
    seed: int = 0,
) -> dict:
    """Measure OLS, WLS and the excitation optimization (module docstring).

    Parameters
    ----------
    robot_name : str
        A catalog robot (its rigid model).
    duration : float
        Length of the data (s).
    ts : float
        Sampling time of the data (s).
    repeats : int
        Timed repeats of each estimation; the median is reported.
    harmonics : int
        Harmonics of the optimized Fourier trajectory.
    max_iterations : int
        IPOPT iterations of the optimization.
    seed : int
        Seed of the trajectory, the noise and the optimization's start.

    Returns
    -------
    dict
        Seconds per estimation, rows, the optimization's seconds and evaluations, the target.
    """
    model = DynamicModel(load_robot(robot_name))
    model.compile()
    limits = JointLimits.from_robot(model.robot)
    trajectory = random_fourier_trajectory(model.n, limits=limits, seed=seed)
    q, qd, qdd = trajectory.evaluate(np.arange(round(duration / ts)) * ts)
    tau = model.inverse_dynamics(q, qd, qdd)
    tau += np.random.default_rng(seed).normal(0.0, 0.1, tau.shape)
    start = time.perf_counter()
    problem = observation_problem(model, (q, qd, qdd), tau)
    build = time.perf_counter() - start
    ols = median_seconds(lambda: estimate(problem, method=OrdinaryLeastSquares()), repeats)
    wls = median_seconds(lambda: estimate(problem, method=WeightedLeastSquares()), repeats)
    start = time.perf_counter()
    excitation = optimize_excitation(
        model, harmonics=harmonics, max_iterations=max_iterations, seed=seed
    )
    optimization = time.perf_counter() - start
    return {
        "robot": robot_name,
        "rows": problem.n_rows,
        "base_parameters": model.n_b,
        "repeats": repeats,
        "observation_matrix_s": build,
        "ols_s": ols,
        "wls_s": wls,
        "optimization_s": optimization,
        "optimization_evaluations": excitation.iterations,
        "optimization_status": excitation.status,
        "condition_before": excitation.before,
        "condition_after": excitation.after,
        "targets": {"estimation_under_1_s": bool(max(ols, wls) < 1.0)},
    }


def format_identification_benchmark(result: dict) -> str:
    """A plain-text summary of :func:`benchmark_identification`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_identification` returns.

    Returns
    -------
    str
        The summary lines.
    """
    met = "met" if result["targets"]["estimation_under_1_s"] else "not met"
    return "\n".join(
        [
            f"identification of {result['robot']}: {result['rows']} rows x "
            f"{result['base_parameters']} base parameters, median of {result['repeats']}",
            f"observation matrix  {result['observation_matrix_s']:8.3f} s",
            f"OLS with covariance {result['ols_s']:8.3f} s",
            f"WLS with covariance {result['wls_s']:8.3f} s",
            f"excitation (IPOPT)  {result['optimization_s']:8.3f} s, "
            f"{result['optimization_evaluations']} gradient evaluations "
            f"({result['optimization_status']}), cond {result['condition_before']:.3g} -> "
            f"{result['condition_after']:.3g}",
            f"target: estimation under 1 s {met}",
        ]
    )


__all__ = ["benchmark_identification", "format_identification_benchmark"]
