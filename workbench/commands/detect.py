"""``workbench detect RECORDING --detector CONFIG --out DIR``: monitor a recorded log."""

from __future__ import annotations

import argparse
import contextlib


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``detect`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "detect",
        help="monitor a recorded log with the online detector: alarms.csv, signals.parquet",
        description="Stream a recorded log (CSV or Parquet: t, q_meas{j}, tau_m{j}, and "
        "theta_meas{j} for an elastic model, the columns of identify --data) through the "
        "online detector of a [detector] table, chunk by chunk, and write alarms.csv (axis, "
        "onset_s, end_s, peak_abs_r, threshold_at_onset, detector) and signals.parquet (t, "
        "r{j}, threshold{j}, alarm{j}). A bad log is refused before anything is written.",
    )
    parser.add_argument("recording", help="the log (CSV or Parquet)")
    parser.add_argument(
        "--detector", help="a [detector] TOML file or a detector FMU (default: the defaults)"
    )
    parser.add_argument("--out", default="detect-out", help="output folder (default detect-out)")
    parser.add_argument("--chunk", type=int, default=50_000, help="rows per chunk (50000)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Monitor the log and print the summary.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from filters.errors import ConfigError
    from reports.folders import check_output_folder, staged_output_folder
    from workbench.deploy.config import DetectorConfig
    from workbench.deploy.monitor import monitor_log
    from workbench.deploy.online import OnlineDetector
    from workbench.keys import read_text_file

    if args.chunk < 1:
        raise ConfigError(f"--chunk {args.chunk}: must be at least 1 row")
    check_output_folder(args.out)
    with contextlib.ExitStack() as stack:
        if args.detector and args.detector.endswith(".fmu"):
            from workbench.deploy.cosim import FMUDetector

            text = f"detector FMU {args.detector}"
            # freed, and its extracted files removed, when the command ends
            detector = stack.enter_context(contextlib.closing(FMUDetector(args.detector)))
        else:
            text = read_text_file(args.detector) if args.detector else ""
            config = DetectorConfig.from_file(args.detector) if args.detector else DetectorConfig()
            detector = OnlineDetector.from_config(config)
        with staged_output_folder(args.out, kind="detect", config_text=text) as staging:
            result = monitor_log(detector, args.recording, staging, chunk=args.chunk)
    print(result.summary())
    print(f"results in {args.out}/ (alarms.csv, signals.parquet)")
    return 0
