"""``workbench bench envelopes``: time of the envelopes and of the whole default campaign.

Measured in one run on tx40: both envelopes (parametric ±kσ_p with its regressor, and the
differentiation worst case with M*, C*) on 10 s at 1 kHz of co-simulated T1 data, median of
several repeats; the residual analysis beside; and the whole default study (its co-simulations,
8 configurations, the collision scenario with the comparison sweeps, the Monte Carlo coverage),
each time beside the time of its own co-simulations, three times after a first study not timed
(a warm-up, as every timing here: the first study of a process loads the momentum library and
grows the heap to its peak): the study with the median of the three ratios is reported (a slow
spell of the machine then falls on both sides of a ratio, and one such spell does not make the
figure). The study makes its co-simulations beside its
analyses (:mod:`workbench.study.cosimulations`); the ratio is taken to the same co-simulations
made again right after it, one after another with nothing beside them (their wall time alone),
and the study's own count of their time is reported beside. Targets: ≤ 50 ms for the
envelopes; the whole study ≤ 3 times its co-simulations (the analyses, the comparison and the
Monte Carlo together no more than twice the plant's time).
"""

from __future__ import annotations

import time

from filters import filter_by_name
from fmus.build import build_plant_fmu
from identification import DynamicModel, load_robot
from workbench.bench.timing import median_seconds
from workbench.detection.bounds import MotionBounds
from workbench.detection.envelopes import envelopes
from workbench.detection.residuals import rigid_residual
from workbench.detection.uncertainty import U1, draw_uncertainty
from workbench.simulation.runs import simulate_trajectory
from workbench.study.config import StudyConfig
from workbench.study.run import cosimulations_alone, run_study

CAMPAIGN_TARGET_RATIO = 3.0
"""The whole default study may take at most this many times its own co-simulations."""


STUDY_REPEATS = 3
"""Times the whole default study is run; the median of its ratios is reported."""


def benchmark_envelopes(
    *, repeats: int = 7, campaign: bool = True, study_repeats: int = STUDY_REPEATS
) -> dict:
    """Measure the envelopes on 10 s at 1 kHz and (optionally) the default campaign.

    Parameters
    ----------
    repeats : int
        Timed repeats of the envelopes and of the residual analysis; the median is reported.
    campaign : bool
        Also time the whole default study.
    study_repeats : int
        Times the study is run; the run with the median ratio is reported.

    Returns
    -------
    dict
        ``robot, samples, envelopes_ms, residual_analysis_ms, envelopes_target_ms`` and, with
        ``campaign``, ``campaign_warm_up_s`` (the first study, not timed in the ratios),
        ``campaign_s`` (the whole study), ``cosimulation_s`` (its co-simulations
        made again alone, the ratio's yardstick), ``cosimulation_in_study_s`` (their time as the
        study counts it, beside its analyses), ``campaign_over_cosimulation`` (of the run with
        the median ratio), ``campaign_ratios``
        (every run's), the numbers of configurations and observer runs,
        ``campaign_target_ratio`` and ``met`` (target by target).
    """
    config = StudyConfig()
    robot = load_robot(config.robot)
    model = DynamicModel(robot)
    record = simulate_trajectory(build_plant_fmu(robot), model, "T1", config.simulation())
    uncertainty = draw_uncertainty(U1, model.base_names, model.base_values, seed=0)
    scheme = filter_by_name("D1", ts=config.ts)
    analysis = rigid_residual(model, record, uncertainty, scheme)
    v_max, a_max = MotionBounds.of(record, analysis.states, None, config.analysis()).joint

    def both_envelopes():
        model.forget_shared()  # each repeat evaluates M*, C* and φ, as a first run does
        return envelopes(
            model,
            analysis.states,
            uncertainty,
            scheme,
            timepts=record.timepts,
            v_max=v_max,
            a_max=a_max,
            kappa=config.kappa,
        )

    def residual_analysis():
        model.forget_shared()
        return rigid_residual(model, record, uncertainty, scheme)

    result = {
        "robot": config.robot,
        "samples": int(record.timepts.size),
        "envelopes_ms": 1e3 * median_seconds(both_envelopes, repeats),
        "residual_analysis_ms": 1e3 * median_seconds(residual_analysis, repeats),
        "envelopes_target_ms": 50.0,
    }
    if campaign:
        # A first study, not timed, as every timing here follows a warm-up (median_seconds):
        # the first of a process loads the momentum library and grows the heap to its peak.
        start = time.perf_counter()
        run_study(config)
        result["campaign_warm_up_s"] = time.perf_counter() - start
        timed = []
        for _ in range(max(1, study_repeats)):
            start = time.perf_counter()
            study = run_study(config)
            seconds = time.perf_counter() - start
            families = [run.detector.family for run in study.runs]
            in_study = study.cosimulation_seconds
            del study  # one study's results in memory at a time
            alone = cosimulations_alone(config)
            timed.append((seconds / alone, seconds, alone, in_study, families))
        ratio, seconds, cosimulation, in_study, families = sorted(timed)[len(timed) // 2]
        result["campaign_configurations"] = families.count("direct")
        result["campaign_observer_runs"] = families.count("observer")
        result["campaign_s"] = seconds
        result["cosimulation_s"] = cosimulation
        result["cosimulation_in_study_s"] = in_study
        result["campaign_over_cosimulation"] = ratio
        result["campaign_ratios"] = [run[0] for run in timed]
        result["campaign_target_ratio"] = CAMPAIGN_TARGET_RATIO
    result["met"] = {"envelopes": result["envelopes_ms"] <= result["envelopes_target_ms"]}
    if campaign:
        result["met"]["campaign"] = result["campaign_over_cosimulation"] <= CAMPAIGN_TARGET_RATIO
    return result


def format_envelopes_benchmark(result: dict) -> str:
    """Plain-text lines of :func:`benchmark_envelopes`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_envelopes` returns.

    Returns
    -------
    str
        The summary lines.
    """
    met = result["met"]
    lines = [
        f"envelopes of {result['robot']} on {result['samples']} samples: "
        f"{result['envelopes_ms']:.1f} ms (target ≤ {result['envelopes_target_ms']:.0f} ms: "
        f"{_verdict(met['envelopes'])}); residual analysis {result['residual_analysis_ms']:.1f} ms",
    ]
    if "campaign_s" in result:
        lines.append(
            f"default study ({result['campaign_configurations']} configurations and "
            f"{result['campaign_observer_runs']} observer runs, collision scenario, comparison "
            f"with its sweeps, Monte Carlo): {result['campaign_s']:.1f} s, "
            f"{result['campaign_over_cosimulation']:.2f} times its co-simulations' "
            f"{result['cosimulation_s']:.1f} s alone ({result['cosimulation_in_study_s']:.1f} s "
            f"beside its analyses), the median of "
            f"{'/'.join(f'{r:.2f}' for r in result['campaign_ratios'])} after a first study of "
            f"{result['campaign_warm_up_s']:.1f} s not timed "
            f"(target ≤ {result['campaign_target_ratio']:g}×: {_verdict(met['campaign'])})"
        )
    return "\n".join(lines)


def _verdict(met: bool) -> str:
    return "met" if met else "not met"
