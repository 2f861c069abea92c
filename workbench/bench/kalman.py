"""``workbench bench kalman``: time of the Kalman detector's filter and threshold.

On tx40, 10 s at 1 kHz of co-simulated T1 data (the study's default run), [U1, D1]: the Kalman
detector (random walk, q_τ = 100 (N·m)²/s) with the time-varying and with the steady-state gain,
its estimate and threshold (no error split), median of several repeats; beside it, in the same
run and on the same data, the momentum observer (K_O = 30 s⁻¹) with its envelopes. Target: the
filter and threshold at ≥ 100× real time (10 s of data in ≤ 100 ms), as the online detector's
Python path; the ratio to the observer says what the sequential covariance recursion costs.
"""

from __future__ import annotations

from filters import filter_by_name
from fmus.build import build_plant_fmu
from identification import DynamicModel, load_robot
from workbench.bench.timing import median_seconds
from workbench.detection.detectors import MomentumResidual
from workbench.detection.kalman import KalmanDesign
from workbench.detection.kalman_detector import KalmanResidual
from workbench.detection.observer import MomentumObserver
from workbench.detection.uncertainty import U1, draw_uncertainty
from workbench.simulation.runs import simulate_trajectory
from workbench.study.config import StudyConfig

TARGET_REAL_TIME = 100.0
"""Real-time factor the filter and threshold must reach."""


def benchmark_kalman(*, repeats: int = 5, intensity: float = 100.0) -> dict:
    """Measure the Kalman detector and the observer on 10 s at 1 kHz (tx40, T1, U1, D1).

    Parameters
    ----------
    repeats : int
        Timed repeats; the median is reported.
    intensity : float
        q_τ of the random walk ((N·m)²/s).

    Returns
    -------
    dict
        ``robot, samples``, ``kalman_ms`` and ``kalman_real_time`` (time-varying gain),
        ``steady_ms`` and ``steady_real_time`` (steady-state gain), ``observer_ms``, the ratios
        to the observer, ``target_real_time`` and whether each met it.
    """
    config = StudyConfig()
    robot = load_robot(config.robot)
    model = DynamicModel(robot)
    record = simulate_trajectory(build_plant_fmu(robot), model, "T1", config.simulation())
    uncertainty = draw_uncertainty(U1, model.base_names, model.base_values, seed=0)
    scheme = filter_by_name("D1", ts=config.ts)
    settings = config.analysis()
    detectors = {
        "kalman": KalmanResidual(KalmanDesign(intensity, ts=config.ts), scheme, "D1"),
        "steady": KalmanResidual(
            KalmanDesign(intensity, ts=config.ts, gain="steady-state"), scheme, "D1"
        ),
        "observer": MomentumResidual(MomentumObserver(30.0, ts=config.ts), scheme, "D1"),
    }

    def timed(kind):
        detector = detectors[kind]

        def run():
            model.forget_shared()  # each repeat evaluates what a first run does
            return detector.run(model, record, uncertainty, settings, with_truth=False)

        return 1e3 * median_seconds(run, repeats)

    samples = int(record.timepts.size)
    seconds = samples * config.ts
    result = {
        "robot": config.robot,
        "samples": samples,
        "intensity": intensity,
        "kalman_ms": timed("kalman"),
        "steady_ms": timed("steady"),
        "observer_ms": timed("observer"),
        "target_real_time": TARGET_REAL_TIME,
    }
    for kind in ("kalman", "steady"):
        real_time = seconds / (1e-3 * result[f"{kind}_ms"])
        result[f"{kind}_real_time"] = real_time
        result[f"{kind}_to_observer"] = result[f"{kind}_ms"] / result["observer_ms"]
        result[f"{kind}_target_met"] = real_time >= TARGET_REAL_TIME
    return result


def format_kalman_benchmark(result: dict) -> str:
    """Plain-text lines of :func:`benchmark_kalman`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_kalman` returns.

    Returns
    -------
    str
        The summary, three lines.
    """
    mark = {True: "met", False: "not met"}
    lines = [
        f"Kalman detector (q_τ = {result['intensity']:g}) of {result['robot']} on "
        f"{result['samples']} samples:"
    ]
    for kind, what in (("kalman", "time-varying gain"), ("steady", "steady-state gain")):
        lines.append(
            f"  {what}: filter and threshold {result[f'{kind}_ms']:.0f} ms, "
            f"{result[f'{kind}_real_time']:.0f}× real time (target ≥ "
            f"{result['target_real_time']:.0f}×: {mark[result[f'{kind}_target_met']]}), "
            f"{result[f'{kind}_to_observer']:.1f}× the observer's {result['observer_ms']:.0f} ms"
        )
    return "\n".join(lines)
