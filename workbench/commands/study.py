"""``workbench study [CONFIG] [--out DIR]``: the paper's study — campaign, collisions, coverage."""

from __future__ import annotations

import argparse
from pathlib import Path

from workbench.progress import ProgressBar


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``study`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "study",
        help="run the paper's study: [T, U, D] campaign, collision scenario, Monte Carlo",
        description="Co-simulate the plant on each trajectory, evaluate the direct residual and "
        "its envelopes for every [T_i, U_j, D_k] and the generalized-momentum observer for each "
        "gain of observer_gains on the same data, run the collision scenario, the head-to-head "
        "comparison (repeated at observer_kappas and observer_speeds) and the Monte Carlo "
        "coverage, and write summary.csv, collision.csv, coverage.csv, comparison.csv, "
        "findings.csv and the signals (every table has a detector column).",
    )
    parser.add_argument("config", nargs="?", help="study configuration (TOML, [study] table)")
    parser.add_argument("--out", default="study-out", help="output folder (default study-out)")
    parser.add_argument("--robot", help="catalog robot or robot file (overrides the config)")
    parser.add_argument("--seed", type=int, help="seed (overrides the config)")
    parser.add_argument(
        "--signals",
        choices=("collision", "all", "none"),
        default="collision",
        help="signals/ to write: the records and the collision run's residual (default), also "
        "every run's residual and envelopes, or none",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the study and print the verdicts.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from reports.folders import staged_output_folder
    from workbench.keys import read_text_file
    from workbench.study.config import StudyConfig
    from workbench.study.findings import findings_text
    from workbench.study.run import run_study

    text = read_text_file(args.config) if args.config else ""
    config = StudyConfig()
    if args.config:
        config = StudyConfig.from_text(text, source=args.config, folder=Path(args.config).parent)
    overrides = {k: getattr(args, k) for k in ("robot", "seed") if getattr(args, k) is not None}
    if overrides:
        config = config.with_overrides(overrides, source="the command line")
        text += f"\n# command line: {overrides}\n"
    bar = ProgressBar(quiet=args.quiet)
    with staged_output_folder(args.out, kind="study", config_text=text) as staging:
        try:
            result = run_study(config, progress=bar)
        finally:
            bar.close()
        result.save(staging, signals=args.signals)
    out = args.out
    print(findings_text(result.finding_groups()))
    print()
    print(result.headline().text())
    written = "summary.csv, collision.csv, coverage.csv, comparison.csv, findings.csv"
    written += ", signals/" * (args.signals != "none")
    if result.comparison is None:
        written = written.replace("comparison.csv, ", "")
    print(f"results in {out}/ ({written})")
    return 0
