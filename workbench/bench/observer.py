"""``workbench bench observer``: time of the momentum observer and its envelopes.

On tx40, 10 s at 1 kHz of co-simulated T1 data (the study's default run), [U1, D1], K_O = 30 s⁻¹
in the exact form: the observer residual and both envelopes (parametric ±kσ_p through the
observer's regressor Φ_O, and the differentiation worst case through M̂ and the observer),
median of several repeats. Target (issue 8): ≤ 50 ms, as for the direct residual, whose residual
and envelopes are timed in the same run on the same data. Beside, the observer regressor Φ_O
alone: by the compiled one-pass kernel from Y_p's and Y_u's structural non-zeros (as the
envelopes make it), by the same kernel from the whole regressors, and by its numpy reference
(a drive array through ``scipy.signal.lfilter``), with the first one's ratio to the last.
"""

from __future__ import annotations

import numpy as np

from filters import filter_by_name
from fmus.build import build_plant_fmu
from identification import DynamicModel, load_robot
from workbench.bench.timing import median_seconds
from workbench.detection.detectors import MomentumResidual, RigidResidual
from workbench.detection.momentum import momentum_model, observer_residual
from workbench.detection.observer import MomentumObserver
from workbench.detection.uncertainty import U1, draw_uncertainty
from workbench.simulation.runs import simulate_trajectory
from workbench.study.config import StudyConfig


def benchmark_observer(*, repeats: int = 7, gain: float = 30.0) -> dict:
    """Measure the observer residual and both envelopes on 10 s at 1 kHz (tx40, T1, U1, D1).

    Parameters
    ----------
    repeats : int
        Timed repeats; the median is reported.
    gain : float
        Observer gain K_O (s⁻¹).

    Returns
    -------
    dict
        ``robot, samples, gain, observer_ms`` (residual and envelopes), ``residual_ms``
        (residual alone), ``direct_ms`` (the direct residual and its envelopes),
        ``phi_compiled_ms`` (from the non-zeros), ``phi_compiled_whole_ms`` (from the whole
        regressors), ``phi_numpy_ms``, the ratio ``phi_speedup`` of the numpy reference to the
        first, ``target_ms``.
    """
    config = StudyConfig()
    robot = load_robot(config.robot)
    model = DynamicModel(robot)
    record = simulate_trajectory(build_plant_fmu(robot), model, "T1", config.simulation())
    uncertainty = draw_uncertainty(U1, model.base_names, model.base_values, seed=0)
    scheme = filter_by_name("D1", ts=config.ts)
    observer = MomentumObserver(gain, ts=config.ts)
    settings = config.analysis()
    detectors = {
        "observer": MomentumResidual(observer, scheme, "D1"),
        "direct": RigidResidual(scheme, "D1"),
    }

    def residual():
        model.forget_shared()  # each repeat evaluates what a first run does
        return observer_residual(model, record, uncertainty, scheme, observer, with_truth=False)

    def residual_and_envelopes(kind):  # the bounds as the study takes them (from the record)
        detector = detectors[kind]

        def run():
            model.forget_shared()
            return detector.run(model, record, uncertainty, settings, with_truth=False)

        return run

    states = residual().states
    terms = momentum_model(model).nonzero_terms(states.q, states.qd)
    momentum_reg, input_reg = terms.regressors()
    columns = np.arange(model.n_b)

    def compiled_phi():
        return observer.filter_terms(terms, columns)

    def compiled_whole_phi():
        return observer.filter_regressor(momentum_reg, input_reg, columns)

    def numpy_phi():
        return observer.recursion(observer.drive(momentum_reg, input_reg, None))

    result = {
        "robot": config.robot,
        "samples": int(record.timepts.size),
        "gain": gain,
        "observer_ms": 1e3 * median_seconds(residual_and_envelopes("observer"), repeats),
        "residual_ms": 1e3 * median_seconds(residual, repeats),
        "direct_ms": 1e3 * median_seconds(residual_and_envelopes("direct"), repeats),
        "phi_compiled_ms": 1e3 * median_seconds(compiled_phi, repeats),
        "phi_compiled_whole_ms": 1e3 * median_seconds(compiled_whole_phi, repeats),
        "phi_numpy_ms": 1e3 * median_seconds(numpy_phi, repeats),
        "target_ms": 50.0,
    }
    result["phi_speedup"] = result["phi_numpy_ms"] / result["phi_compiled_ms"]
    return result


def format_observer_benchmark(result: dict) -> str:
    """Plain-text lines of :func:`benchmark_observer`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_observer` returns.

    Returns
    -------
    str
        The summary, two lines.
    """
    return (
        f"momentum observer (K_O = {result['gain']:g} s⁻¹) of {result['robot']} on "
        f"{result['samples']} samples: residual and envelopes {result['observer_ms']:.1f} ms "
        f"(target ≤ {result['target_ms']:.0f} ms: "
        f"{'met' if result['observer_ms'] <= result['target_ms'] else 'not met'}); "
        f"residual alone {result['residual_ms']:.1f} ms; "
        f"direct residual and envelopes {result['direct_ms']:.1f} ms\n"
        f"  observer regressor Φ_O (all {result['samples']}×n×n_b): compiled pass from Y_p's "
        f"and Y_u's non-zeros {result['phi_compiled_ms']:.1f} ms (from the whole regressors "
        f"{result['phi_compiled_whole_ms']:.1f} ms), numpy with scipy.signal.lfilter "
        f"{result['phi_numpy_ms']:.1f} ms ({result['phi_speedup']:.1f}× faster)"
    )
