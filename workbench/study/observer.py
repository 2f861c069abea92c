"""The momentum observer in the paper's study: its campaign rows, coverage and the head-to-head
comparison with the direct residual (issue "beyond the paper"; De Luca et al. 2006).

On the same co-simulated records and the same χ* as the direct residual, for each gain K_O of
the configuration: the observer's residual and envelopes give summary rows (``detector`` =
``observer-K30`` …), the Monte Carlo coverage of its parametric envelope, and, on the collision
scenario, the comparison table of :func:`workbench.study.comparison.compare_detectors`.
"""

from __future__ import annotations

from dataclasses import replace

from filters import DiscreteFilter
from workbench.detection.momentum import MomentumObserver
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.study.comparison import (
    DetectorComparison,
    compare_detectors,
    observe,
    observer_bounds,
    observer_coverage_rows,
)
from workbench.study.configuration import ConfigurationRun
from workbench.study.verdicts import setting_verdict


def observer_runs(model, records, uncertainties, scheme, scheme_name, config, skip):
    """Summary-ready runs of the observer for every trajectory, uncertainty and gain."""
    runs = []
    for trajectory, record in records.items():
        bounds = observer_bounds(model, record, scheme, config, skip)
        for name, uncertainty in uncertainties.items():
            for gain in config.observer_gains:
                observer = config.observer(gain)
                run = observer_run(
                    model, record, uncertainty, scheme, observer, config,
                    labels=(trajectory, name, scheme_name), bounds=bounds,
                )  # fmt: skip
                runs.append(run)
    return runs


def observer_run(
    model,
    record,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    observer: MomentumObserver,
    config,
    *,
    labels: tuple[str, str, str],
    bounds: dict,
) -> ConfigurationRun:
    """One observer run on a record, with the truth, as a summary-ready configuration run.

    Parameters
    ----------
    model : identification.DynamicModel
    record
        Co-simulated signals.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The velocity filter.
    observer : MomentumObserver
    config
        A :class:`workbench.study.config.StudyConfig`.
    labels : tuple of str
        (trajectory, uncertainty, differentiation) of the run.
    bounds : dict
        Motion bounds from :func:`workbench.study.comparison.observer_bounds`.
    """
    analysis, env = observe(model, record, uncertainty, scheme, observer, config, bounds)
    return ConfigurationRun(
        *labels,
        parameters=uncertainty,
        analysis=analysis,
        envelopes=env,
        detector=observer.label,
        formulation="total-momentum" if model.elastic else "rigid",
    )


def observer_coverage_of(model, record, run, scheme: DiscreteFilter, config, skip: int):
    """Coverage rows of one observer run (an :func:`observer_run`), one per axis, headed by the
    run's trajectory, uncertainty, differentiation and formulation; its draws' seed derives from
    the run's label."""
    head = {
        "trajectory": run.trajectory,
        "uncertainty": run.uncertainty,
        "differentiation": run.differentiation,
        "formulation": run.formulation,
    }
    rows = observer_coverage_rows(
        model, record, run.parameters, scheme, run.analysis.observer, config,
        skip=skip, computed=(run.analysis, run.envelopes), label=run.label,
    )  # fmt: skip
    return [head | row for row in rows]


def observer_coverage(model, records, runs, scheme, config, skip) -> list[dict]:
    """Coverage rows of the observer's envelopes, one per run and axis."""
    return [
        row
        for run in runs
        for row in observer_coverage_of(model, records[run.trajectory], run, scheme, config, skip)
    ]


def comparison(
    model, free_record, collision_record, uncertainty, config, collisions, filters, scheme
) -> DetectorComparison:
    """The head-to-head table on the collision scenario (direct with each filter, observer with
    each gain)."""
    return compare_detectors(
        model,
        free_record,
        collision_record,
        uncertainty,
        config,
        collisions,
        schemes=filters,
        observer_scheme=scheme,
        gains=tuple(config.observer_gains),
    )


SWEEPS = {
    "kappa": ("observer_kappas", "encoder resolution κ = {:.3g} rad"),
    "speed": ("observer_speeds", "trajectory speed ×{:g} (f0 times this)"),
}
"""Setting swept → (config key of its values, how a verdict names the value)."""


def comparison_sweeps(simulate, model, config, uncertainty, collisions, filters, scheme):
    """The comparison repeated at each encoder resolution of ``config.observer_kappas`` and each
    trajectory speed of ``config.observer_speeds``, one setting changed at a time (a value equal
    to the study's own is skipped).

    ``simulate(config, collisions)`` co-simulates the collision trajectory with that config
    (the closed loop feeds back the quantized encoder, so κ changes the motion too).

    Returns
    -------
    tables : list of pandas.DataFrame
        One comparison table per swept value, with ``kappa`` and ``speed`` columns.
    verdicts : tuple of str
        Per swept value, which detector has the lowest minimum detectable amplitude on how many
        axes.
    """
    tables, verdicts = [], []
    for setting, (key, describe) in SWEEPS.items():
        for value in getattr(config, key):
            if float(value) == getattr(config, setting):
                continue  # the study's own setting: its comparison is there already
            swept = replace(config, **{setting: float(value)})
            free, hit = simulate(swept, ()), simulate(swept, collisions)
            table = comparison(
                model, free, hit, uncertainty, swept, collisions, filters, scheme
            ).table.assign(kappa=swept.kappa, speed=swept.speed)
            tables.append(table.assign(sweep=setting))
            verdicts.append(setting_verdict(describe.format(value), table))
    return tables, tuple(verdicts)
