"""``workbench identify``: the identification pipeline, its parameter table and estimate files."""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from workbench.progress import ProgressBar

if TYPE_CHECKING:  # pandas is imported when the command runs: `workbench --help` stays fast
    import pandas as pd


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``identify`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "identify",
        help="identify the base parameters with their covariance (exciting trajectory, "
        "co-simulation or data file, least squares)",
        description="Optimize an exciting trajectory, co-simulate it on the plant FMU (or read "
        "a CSV/Parquet data file), condition the data and estimate the base parameters with "
        "their covariance and %σ, eqs. (5)-(8). Writes DIR/estimate.json and DIR/estimate.csv.",
    )
    parser.add_argument("config", nargs="?", help="TOML file with an [identify] table")
    parser.add_argument("--robot", help="catalog name or robot file (default tx40)")
    parser.add_argument("--tip", help="the chain's tip link (URDF robots)")
    parser.add_argument("--elastic", action="store_true", default=None, help="elastic model (6)")
    parser.add_argument("--out", default="identification-out", help="output folder")
    parser.add_argument("--data", help="recorded data (CSV/Parquet) instead of co-simulation")
    parser.add_argument("--method", choices=("ols", "wls"), help="least squares (default wls)")
    parser.add_argument("--seed", type=int, help="seed of the exciting trajectory")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the pipeline, print the table and write the estimate files.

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
    ConfigError, IdentificationError
        As :func:`workbench.identify.identify` and
        :func:`workbench.identify.load_identify_config`; a negative ``--seed``.
    OutputError
        ``--out`` a file, a folder of the user's or not writable
        (:func:`reports.folders.check_output_folder`), checked before any work; the folder is
        written whole or not at all (:func:`reports.folders.staged_output_folder`).
    """
    from filters.errors import ConfigError
    from reports.folders import check_output_folder, staged_output_folder
    from workbench.identify.config import load_identify_config
    from workbench.identify.pipeline import IdentifyOptions, identify
    from workbench.keys import read_text_file
    from workbench.simulation.recording import save_frame

    check_output_folder(args.out)
    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be an integer ≥ 0")
    options = load_identify_config(args.config) if args.config else IdentifyOptions()
    overrides = {
        "robot": args.robot,
        "tip": args.tip,
        "elastic": args.elastic,
        "data": None if args.data is None else Path(args.data),
        "method": args.method,
        "seed": args.seed,
    }
    options = replace(options, **{k: v for k, v in overrides.items() if v is not None})
    with ProgressBar(quiet=args.quiet) as bar:
        result = identify(options, progress=bar)
    table = parameter_table(result.to_frame())
    text = read_text_file(args.config) if args.config else ""
    text += f"\n# command line: {overrides}\n"
    with staged_output_folder(args.out, kind="identification", config_text=text) as staging:
        result.estimate.save(staging / "estimate.json")
        save_frame(table.reset_index(), staging / "estimate.csv")
    out = Path(args.out)
    print(format_summary(result))
    print(table.to_string(float_format=lambda x: f"{x:.6g}"))
    print(f"wrote {out / 'estimate.json'} and {out / 'estimate.csv'}")
    return 0


def parameter_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Value, %σ and, when known, the true value and the error of every base parameter.

    Parameters
    ----------
    frame : pandas.DataFrame
        The estimate's table (:meth:`identification.estimate.Estimate.to_frame`).

    Returns
    -------
    pandas.DataFrame
        Columns ``value``, ``std``, ``percent_std`` and, when known, ``true_value``, ``error``.
    """
    columns = ["value", "std", "percent_std"] + [
        c for c in ("true_value", "error") if c in frame.columns
    ]
    return frame[columns]


def format_summary(result) -> str:
    """A few lines on the run: source, rows, cond(W), residuals, cross-validation.

    Parameters
    ----------
    result : IdentificationRun
        What :func:`workbench.identify.identify` returned.

    Returns
    -------
    str
        The lines, joined.
    """
    estimate = result.estimate
    lines = [
        f"{estimate.robot} ({estimate.model}), {estimate.method.upper()} on {estimate.n_rows} rows "
        f"({100 * result.kept_fraction:.0f} % kept after the stiction selection), "
        f"source {estimate.metadata.get('source')}",
        f"cond(W) = {estimate.condition_number:.4g}; residual σ per equation (N·m): "
        + " ".join(f"{s:.3g}" for s in estimate.residual_std),
    ]
    if result.excitation is not None:
        excitation = result.excitation
        lines.append(
            f"excitation: cond {excitation.before:.3g} -> {excitation.after:.3g} in "
            f"{excitation.iterations} evaluations ({excitation.status})"
        )
    if result.validation is not None:
        relative = result.validation.relative
        shown = " ".join("-" if math.isnan(r) else f"{100 * r:.1f}%" for r in relative)
        lines.append(f"cross-validation, relative RMS torque error per equation: {shown}")
    return "\n".join(lines)
