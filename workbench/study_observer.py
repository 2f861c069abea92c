"""The momentum observer in the paper's study: its campaign rows, coverage and the head-to-head
comparison with the direct residual (issue "beyond the paper"; De Luca et al. 2006).

On the same co-simulated records and the same χ* as the direct residual, for each gain K_O of
the configuration: the observer's residual and envelopes give summary rows (``detector`` =
``observer-K30`` …), the Monte Carlo coverage of its parametric envelope, and, on the collision
scenario, the comparison table of :func:`workbench.comparison.compare_detectors`.
"""

from __future__ import annotations

from dataclasses import replace

from workbench.comparison import (
    DetectorComparison,
    compare_detectors,
    observer_bounds,
    observer_coverage_rows,
)
from workbench.momentum import MomentumObserver, observer_residual
from workbench.momentum_envelopes import observer_envelopes


def observer_runs(model, records, uncertainties, scheme, scheme_name, config, skip, run_type):
    """Summary-ready runs of the observer for every trajectory, uncertainty and gain.

    ``run_type`` is :class:`workbench.study.ConfigurationRun` (passed in, so that this module
    does not import the study).
    """
    runs = []
    for trajectory, record in records.items():
        bounds = observer_bounds(model, record, scheme, config, skip)
        for name, uncertainty in uncertainties.items():
            for gain in config.observer_gains:
                observer = MomentumObserver(float(gain), ts=config.ts)
                run = observer_run(
                    model, record, uncertainty, scheme, observer, config,
                    labels=(trajectory, name, scheme_name), bounds=bounds, run_type=run_type,
                )  # fmt: skip
                runs.append(run)
    return runs


def observer_run(model, record, uncertainty, scheme, observer, config, *, labels, bounds, run_type):
    """One observer run on a record: its analysis (with the truth) and envelopes, as a
    ``run_type`` (:class:`workbench.study.ConfigurationRun`) labelled ``labels`` = (trajectory,
    uncertainty, differentiation), with ``bounds`` from :func:`observer_bounds`."""
    analysis = observer_residual(model, record, uncertainty, scheme, observer)
    env = observer_envelopes(
        model, analysis.states, uncertainty, scheme, observer,
        timepts=record.timepts, kappa=config.kappa, k=config.k, **bounds,
    )  # fmt: skip
    return run_type(
        *labels,
        parameters=uncertainty,
        analysis=analysis,
        envelopes=env,
        detector=observer.label,
        formulation="total-momentum" if model.elastic else "rigid",
    )


def observer_coverage(model, records, runs, scheme, config, skip) -> list[dict]:
    """Coverage rows of the observer's envelopes, one per run and axis."""
    rows = []
    for run in runs:
        observer = run.analysis.observer
        for row in observer_coverage_rows(
            model, records[run.trajectory], run.parameters, scheme, observer, config,
            skip=skip, computed=(run.analysis, run.envelopes), label=run.label,
        ):  # fmt: skip
            rows.append(
                {
                    "trajectory": run.trajectory,
                    "uncertainty": run.uncertainty,
                    "differentiation": run.differentiation,
                    **row,
                }
            )
    return rows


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


__all__ = ["comparison", "observer_coverage", "observer_run", "observer_runs"]


def favourable_verdicts(summary) -> tuple[str, ...]:
    """Where each detector is favourable, by trajectory and parameter accuracy, from the summary:
    per (trajectory, uncertainty), the detector with the lowest median threshold on most axes."""
    verdicts = []
    for (trajectory, uncertainty), group in summary.groupby(["trajectory", "uncertainty"]):
        best = group.loc[group.groupby("axis")["threshold_median"].idxmin()]
        counts = best["detector"].value_counts()
        ranking = ", ".join(f"{name} on {count}" for name, count in counts.items())
        verdicts.append(
            f"[{trajectory}, {uncertainty}]: lowest threshold per axis — {ranking} of "
            f"{group['axis'].nunique()} axes"
        )
    return tuple(verdicts)


SWEEPS = {
    "kappa": ("observer_kappas", "encoder resolution κ = {:.3g} rad"),
    "speed": ("observer_speeds", "trajectory speed ×{:g} (f0 times this)"),
}
"""Setting swept → (config key of its values, how a verdict names the value)."""


def comparison_sweeps(simulate, model, config, uncertainty, collisions, filters, scheme):
    """The comparison repeated at each encoder resolution of ``config.observer_kappas`` and each
    trajectory speed of ``config.observer_speeds``, one setting changed at a time.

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
            swept = replace(config, **{setting: float(value)})
            free, hit = simulate(swept, ()), simulate(swept, collisions)
            table = comparison(
                model, free, hit, uncertainty, swept, collisions, filters, scheme
            ).table.assign(kappa=swept.kappa, speed=swept.speed)
            tables.append(table)
            wins = table.loc[table.groupby("axis")["min_detectable"].idxmin(), "detector"]
            ranking = ", ".join(f"{name} on {n}" for name, n in wins.value_counts().items())
            verdicts.append(
                f"{describe.format(value)}: lowest minimum detectable amplitude — {ranking} of "
                f"{table['axis'].nunique()} axes"
            )
    return tables, tuple(verdicts)
