"""The main job, ``workbench run``: the paper's study on a robot, and the report a person reads.

With no configuration it runs the embedded default — the paper's Section IV on ``tx40``:
T1/T2 × U1/U2 × D1/D2, the collision scenario and Table I — builds the plant FMU if needed, and
writes the report folder. :func:`workbench.study.config.default_config_text` is that
configuration, commented; ``workbench run --print-config`` prints it so that a user can start
from it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from filters import DEFAULT_OMEGA_C
from identification.estimate import Estimate
from reports.folders import staged_output_folder
from reports.provenance import git_commit, utc_now
from reports.study_report import CollisionSeries, EnvelopeSeries, build_study_report
from workbench import __version__
from workbench.detection.runs import DetectorRun
from workbench.keys import values_table
from workbench.study.config import StudyConfig, default_config_text
from workbench.study.headline import LEGEND
from workbench.study.result import SignalChoice, StudyResult
from workbench.study.run import run_study

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class MainJobResult:
    """What the main job produced.

    Parameters
    ----------
    study : StudyResult
        The study's tables and runs.
    report : pathlib.Path
        ``report.html``.
    out_dir : pathlib.Path
        The folder of the report, its figures, tables and signals.
    """

    study: StudyResult
    report: Path
    out_dir: Path


def _settled(result: StudyResult) -> slice:
    """The samples after the settle time (the start-up transient would hide everything else)."""
    return result.config.analysis().window


def _plotted(run: DetectorRun, config: StudyConfig) -> bool:
    """Every direct run is plotted; the observer's only on the collision scenario's trajectory
    and uncertainty (one figure pair per gain, not per configuration)."""
    scenario = config.collision
    if run.detector.family == "direct":
        return True
    return (run.trajectory, run.uncertainty) == (scenario.trajectory, scenario.uncertainty)


def _envelope_series(result: StudyResult) -> list[EnvelopeSeries]:
    chosen = result.config.collision.differentiation
    keep = _settled(result)
    return [
        EnvelopeSeries(
            label=run.label,
            error_symbol=run.detector.error_symbol,
            timepts=run.analysis.timepts[keep],
            parametric_error=run.analysis.parametric_error[keep],
            parametric_envelope=run.envelopes.parametric[keep],
            differentiation_error=run.analysis.differentiation_error[keep],
            differentiation_envelope=run.envelopes.differentiation[keep],
            coulomb_envelope=run.envelopes.coulomb[keep],
            threshold=run.envelopes.threshold()[keep],
        )
        for run in result.runs
        if run.differentiation == chosen and _plotted(run, result.config)
    ]


def _collision_series(result: StudyResult) -> CollisionSeries:
    run = result.collision_run
    scenario = result.config.collision
    keep = _settled(result)
    windows = [
        (
            int(row.axis),
            scenario.first + i * scenario.spacing,
            scenario.first + i * scenario.spacing + scenario.duration,
        )
        for i, row in enumerate(result.scenario_collision.itertuples())
    ]
    rows = result.scenario_collision.sort_values("axis")
    return CollisionSeries(
        label=run.label,
        timepts=run.analysis.timepts[keep],
        residual=run.analysis.residual[keep],
        threshold=run.envelopes.threshold()[keep],
        static_threshold=rows["static_min_detectable"].to_numpy(),
        collisions=windows,
        amplitudes=rows["amplitude"].to_numpy(dtype=float),
    )


def run_main_job(
    config_text: str | None = None,
    *,
    source: str = "<default>",
    folder: Path | None = None,
    out_dir: str | Path = "workbench-report",
    progress: Progress | None = None,
    signals: SignalChoice = "collision",
    figure_workers: int = 1,
) -> MainJobResult:
    """Run the study of a configuration and write the report.

    The folder gets ``report.html``, ``figures/``, ``tables/`` (the study's ``summary.csv``,
    ``collision.csv``, ``coverage.csv``, ``comparison.csv``, ``findings.csv``, each once, and the
    report's own), ``signals/`` and ``manifest.json``. It is written in a staging folder and
    moved into place when complete (:func:`reports.folders.staged_output_folder`): a failed run
    leaves ``OUT.failed/``, never a folder that mixes two runs.

    Parameters
    ----------
    config_text : str, optional
        A TOML configuration; default :func:`workbench.study.config.default_config_text`.
    source : str
        Where the text comes from, for messages.
    folder : pathlib.Path, optional
        The folder of the configuration file: the files it names are taken from there
        (None: from the working directory).
    out_dir : str or pathlib.Path
        The report folder.
    progress : callable, optional
        ``progress(stage, done, total)`` after each step of the study, and for the report.
    signals : {"collision", "all", "none"}, optional
        Which signals go to ``signals/`` (:meth:`~workbench.study.run.StudyResult.save`).
    figure_workers : int, optional
        Processes drawing the report's figures, this one included
        (:func:`reports.study_report.build_study_report`); ``workbench run`` draws on every
        core the study computes on.

    Returns
    -------
    MainJobResult

    Raises
    ------
    OutputError
        ``out_dir`` is a file or a folder of the user's, or cannot be written.
    """
    text = default_config_text() if config_text is None else config_text
    config = StudyConfig.from_text(text, source=source, folder=folder)
    with staged_output_folder(out_dir, kind="study report", config_text=text) as staging:
        study = run_study(config, progress=progress)
        if progress is not None:
            progress("writing the tables and signals", 0, 1)
        study.save(staging, tables="tables", signals=signals)
        _write_report(study, staging, config_text=text, progress=progress, workers=figure_workers)
    out = Path(out_dir)
    return MainJobResult(study=study, report=out / "report.html", out_dir=out)


def input_files(study: StudyResult) -> dict[str, Path]:
    """The files a study read, by what they are: robot file, its URDF, plant FMU, estimate.

    Parameters
    ----------
    study : StudyResult
        The study.

    Returns
    -------
    dict of str to pathlib.Path
    """
    robot = study.robot
    candidates = {
        "robot file": None if robot is None else robot.source,
        "robot URDF": None if robot is None else robot.urdf,
        "plant FMU": study.plant,
        "estimate": study.config.estimate or None,
        "filters file": study.config.filters_file or None,
    }
    return {what: Path(path) for what, path in candidates.items() if path}


def effective_config_text(config: StudyConfig) -> str:
    """The configuration as the study ran it: every key with its value, the defaults merged in.

    Parameters
    ----------
    config : StudyConfig
        The study's configuration.

    Returns
    -------
    str
        TOML text that :meth:`StudyConfig.from_text` reads back to the same configuration.
    """
    extra = "".join(
        f"\n\n[study.uncertainty.{u.name}]\nmax_percent = {u.max_percent!r}"
        for u in config.extra_uncertainties
    )
    return values_table(config, "study") + extra + "\n"


def _write_report(
    study: StudyResult,
    folder: Path,
    *,
    config_text: str,
    progress: Progress | None,
    workers: int,
) -> Path:
    """Write ``report.html`` of a study, its figures and tables into ``folder``."""
    config = study.config
    verdicts = study.headline()
    estimate = None
    if "estimate" in config.uncertainties:
        estimate = Estimate.load(config.estimate).to_frame()
    return build_study_report(
        folder,
        summary=study.summary,
        collision=study.collision,
        coverage=study.coverage,
        findings=study.finding_groups(),
        envelope_series=_envelope_series(study),
        collision_series=_collision_series(study),
        filters=list(config.filters().values()),
        omega_c=DEFAULT_OMEGA_C,
        estimate=estimate,
        comparison=study.comparison,
        detector_fmu=study.detector_fmu_table,
        detector_fmu_name=Path(config.detector_fmu).name,
        config_text=config_text,
        seed=config.seed,
        settings={
            "date (UTC)": utc_now(),
            "project version": __version__,
            "git commit": git_commit(Path(__file__).parent),
            "robot": config.robot,
            "ts (s)": config.ts,
            "kappa (rad)": config.kappa,
            "k": config.k,
        },
        files=input_files(study),
        effective_config=effective_config_text(config),
        verdicts=verdicts.table,
        verdict_context=verdicts.context,
        verdict_note=verdicts.note,
        verdict_legend=LEGEND,
        progress=progress,
        figure_workers=workers,
    )
