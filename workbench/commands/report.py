"""``workbench report``: write a report folder (``report filters``: the Bode/noise-variance part).

Each sub-command renders one part of the main job's report on its own, into ``--out DIR``
(``DIR/report.html``, ``DIR/figures/*.png|svg``, ``DIR/tables/*.csv``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from workbench import __version__
from workbench.commands.filters import add_filter_arguments, selected_filters
from workbench.keys import read_text_file

DEFAULT_OUT = Path("workbench-report")
"""Default report folder, relative to the working directory."""

PROJECT_DISTRIBUTION = "impact-workbench"


def register(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Add the ``report`` command and its sub-commands to ``subparsers``; return its parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.

    Returns
    -------
    argparse.ArgumentParser
        The ``report`` parser, with ``handler`` set to :func:`run`, which dispatches on
        ``args.report`` through :data:`PARTS`.
    """
    parser = subparsers.add_parser(
        "report",
        help="write one part of the report (filters: Bode and noise-variance report)",
        description="Write one part of the workbench report as a self-contained HTML page "
        "with its figures (PNG, SVG) and tables (CSV).",
    )
    parts = parser.add_subparsers(dest="report", required=True, metavar="PART")
    register_filters(parts)
    register_identification(parts)
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the chosen part (``args.report``) and return its exit status.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The part's exit status.
    """
    return PARTS[args.report](args)


def register_filters(
    parts: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Add ``report filters`` to the sub-commands of ``report`` and return its parser.

    Parameters
    ----------
    parts : argparse._SubParsersAction
        The sub-commands of ``report``.

    Returns
    -------
    argparse.ArgumentParser
        The ``report filters`` parser.
    """
    parser = parts.add_parser(
        "filters",
        help="Bode plots (Fig. 1), noise-variance gains (Table I) and bounds A_d, A_dd",
        description="Write the differentiation part of the report for D1 (11), D2 (12) and "
        "the [filters.NAME] tables of a TOML file: Fig. 1, Table I beside the closed forms "
        "(24), (25) and the paper's values, and the bounds A_d, A_dd on the paper's T1.",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        metavar="DIR",
        help="report folder (default: ./%(default)s)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    add_filter_arguments(parser)
    parser.add_argument(
        "--kappa",
        type=float,
        default=None,
        metavar="K",
        help="position resolution in rad; noise variance K^2/12 "
        "(default: 2*pi/(2^15*32), a 15-bit encoder behind 32:1 gears)",
    )
    return parser


def _config_text(args: argparse.Namespace, *, kappa: float) -> str:
    """The command's settings and the filter file (named without its folder), as TOML."""
    note = "" if args.kappa is not None else "  # default: 2*pi/(2^15*32)"
    lines = [
        "# workbench report filters",
        f"ts = {args.ts!r}",
        f"wc = {args.wc!r}",
        f"kappa = {kappa!r}{note}",
    ]
    if args.config is not None:
        lines += ["", f"# filters from {args.config.name}:", read_text_file(args.config)]
    return "\n".join(lines)


def run_filters(args: argparse.Namespace) -> int:
    """Write the Bode/noise-variance report and print where it is; return 0.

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
        On a bad ``--ts``, ``--wc``, ``--kappa`` or ``--config``; the CLI prints it on one line.
    """
    from reports.filters_report import DEFAULT_KAPPA, build_filters_report
    from reports.folders import staged_output_folder
    from reports.provenance import package_versions
    from workbench.progress import working

    chosen = selected_filters(ts=args.ts, omega_c=args.wc, config=args.config)
    versions = package_versions()
    if versions.get(PROJECT_DISTRIBUTION) == "not installed":
        versions[PROJECT_DISTRIBUTION] = f"{__version__} (source tree)"
    kappa = DEFAULT_KAPPA if args.kappa is None else args.kappa
    text = _config_text(args, kappa=kappa)
    with (
        staged_output_folder(args.out, kind="filters report", config_text=text) as staging,
        working("report filters: figures and tables", quiet=args.quiet),
    ):
        build_filters_report(
            chosen,
            out_dir=staging,
            ts=args.ts,
            omega_c=args.wc,
            config_text=text,
            kappa=kappa,
            versions=versions,
        )
    page = Path(args.out) / "report.html"
    print(f"report written to {page}")
    print(f"figures in {page.parent / 'figures'}, tables in {page.parent / 'tables'}")
    return 0


def register_identification(
    parts: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Add ``report identification ESTIMATE.json`` to the sub-commands of ``report``.

    Parameters
    ----------
    parts : argparse._SubParsersAction
        The sub-commands of ``report``.

    Returns
    -------
    argparse.ArgumentParser
        The ``report identification`` parser.
    """
    parser = parts.add_parser(
        "identification",
        help="the identification part: an estimate's parameters, σ and %%σ (8)",
        description="Write the identification part of the report for an estimate.json of "
        "'workbench identify': the base parameters, σ, %σ and, when simulated, the truth.",
    )
    parser.add_argument("estimate", type=Path, help="an estimate.json")
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        metavar="DIR",
        help="report folder (default: ./%(default)s)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    return parser


def run_identification(args: argparse.Namespace) -> int:
    """Write the identification report of ``args.estimate`` and print where it is.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from identification.estimate import Estimate
    from reports.folders import staged_output_folder
    from reports.identification_report import build_identification_report
    from workbench.progress import working

    estimate = Estimate.load(args.estimate)
    summary = {
        "robot": estimate.robot,
        "model": estimate.model,
        "method": estimate.method,
        "rows of W": estimate.n_rows,
        "cond(W)": estimate.condition_number,
        "residual σ per equation (N·m)": ", ".join(f"{v:.3g}" for v in estimate.residual_std),
    }
    text = f"# estimate {args.estimate.name}"
    with (
        staged_output_folder(args.out, kind="identification report", config_text=text) as staging,
        working("report identification: figures and tables", quiet=args.quiet),
    ):
        build_identification_report(
            estimate.to_frame(),
            out_dir=staging,
            summary=summary,
            config_text=text,
            seed=estimate.metadata.get("seed"),
        )
    page = Path(args.out) / "report.html"
    print(f"report written to {page}")
    return 0


PARTS = {"filters": run_filters, "identification": run_identification}
"""Handler of each ``report`` sub-command, keyed by its name."""
