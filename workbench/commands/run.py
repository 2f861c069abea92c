"""``workbench run [CONFIG] [--out DIR]``: the main job — the paper's study and its report."""

from __future__ import annotations

import argparse
from pathlib import Path

from workbench.progress import ProgressBar


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "run",
        help="run the paper's study (default: tx40, T1/T2 × U1/U2 × D1/D2) and write the report",
        description="Build the plant FMU if needed, co-simulate, bound the residual's errors, "
        "test the collisions, and write report.html with its figures and tables.",
    )
    parser.add_argument("config", nargs="?", help="configuration (TOML); default: embedded")
    parser.add_argument("--out", default="workbench-report", help="report folder")
    parser.add_argument(
        "--print-config",
        action="store_true",
        help="print the embedded default configuration, commented, and stop",
    )
    parser.add_argument(
        "--signals",
        choices=("collision", "all", "none"),
        default="collision",
        help="signals/ to write: the records and the collision run's residual (default), also "
        "every run's residual and envelopes (about 40 MB more on the default study), or none",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the main job and print where the report is and a verdict per axis.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.

    Raises
    ------
    ConfigError
        When the configuration cannot be read or is invalid.
    """
    from identification.compiled import evaluation_threads
    from workbench.keys import read_text_file
    from workbench.study.config import default_config_text
    from workbench.study.findings import findings_text
    from workbench.study.main_job import run_main_job

    if args.print_config:
        print(default_config_text(), end="")
        return 0
    text, source, folder = None, "<default>", None
    if args.config:
        text = read_text_file(args.config)
        source, folder = str(args.config), Path(args.config).parent
    bar = ProgressBar(quiet=args.quiet)
    try:
        result = run_main_job(
            text, source=source, folder=folder, out_dir=args.out, progress=bar,
            signals=args.signals, figure_workers=evaluation_threads(),
        )  # fmt: skip
    finally:
        bar.close()
    print(findings_text(result.study.finding_groups()))
    print()
    print(result.study.headline().text())
    print(f"report: {result.report}")
    return 0
