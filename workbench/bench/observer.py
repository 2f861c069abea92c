"""``workbench bench observer``: time of the momentum observer and its envelopes.

On tx40, 10 s at 1 kHz of co-simulated T1 data (the study's default run), [U1, D1], K_O = 30 s⁻¹
in the exact form: the observer residual and both envelopes (parametric ±kσ_p through the
observer's regressor Φ_O, and the differentiation worst case through M̂ and the observer),
median of several repeats. Target (issue 8): ≤ 50 ms, as for the direct residual.
"""

from __future__ import annotations

import numpy as np

from filters import filter_by_name
from fmus.build import build_plant_fmu
from identification import DynamicModel, load_robot
from workbench.bench.timing import median_seconds
from workbench.momentum import MomentumObserver, observer_residual
from workbench.momentum_envelopes import observer_envelopes
from workbench.study import simulate_trajectory
from workbench.study_config import StudyConfig
from workbench.uncertainty import U1, draw_uncertainty


def benchmark_observer(*, repeats: int = 7, gain: float = 30.0) -> dict:
    """Measure the observer residual and both envelopes on 10 s at 1 kHz (tx40, T1, U1, D1).

    Returns
    -------
    dict
        ``robot, samples, gain, observer_ms`` (residual and envelopes), ``residual_ms``
        (residual alone) and ``target_ms``.
    """
    config = StudyConfig()
    robot = load_robot(config.robot)
    model = DynamicModel(robot)
    record = simulate_trajectory(build_plant_fmu(robot), model, config, "T1")
    uncertainty = draw_uncertainty(U1, model.base_names, model.base_values, seed=0)
    scheme = filter_by_name("D1", ts=config.ts)
    observer = MomentumObserver(gain, ts=config.ts)
    skip = round(config.settle_time / config.ts)

    def residual():
        return observer_residual(model, record, uncertainty, scheme, observer, with_truth=False)

    def residual_and_envelopes():
        analysis = residual()
        qd = analysis.states.qd[skip:]
        return observer_envelopes(
            model,
            analysis.states,
            uncertainty,
            scheme,
            observer,
            timepts=record.timepts,
            v_max=np.abs(qd).max(axis=0),
            a_max=np.abs(record.qdd[skip:]).max(axis=0),
            kappa=config.kappa,
            k=config.k,
        )

    return {
        "robot": config.robot,
        "samples": int(record.timepts.size),
        "gain": gain,
        "observer_ms": 1e3 * median_seconds(residual_and_envelopes, repeats),
        "residual_ms": 1e3 * median_seconds(residual, repeats),
        "target_ms": 50.0,
    }


def format_observer_benchmark(result: dict) -> str:
    """Plain-text line of :func:`benchmark_observer`'s result."""
    return (
        f"momentum observer (K_O = {result['gain']:g} s⁻¹) of {result['robot']} on "
        f"{result['samples']} samples: residual and envelopes {result['observer_ms']:.1f} ms "
        f"(target ≤ {result['target_ms']:.0f} ms); residual alone {result['residual_ms']:.1f} ms"
    )
