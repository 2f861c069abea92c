"""``workbench detector build [CONFIG] [-o detector.fmu] [--c-dir DIR]``: the detector as code."""

from __future__ import annotations

import argparse

from workbench.commands.fmu import add_fmi_options


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``detector`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "detector", help="build the online detector as C sources and as an FMU"
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    build = actions.add_parser(
        "build",
        help="generate the detector's C library (--c-dir) and/or its FMU (-o)",
        description="Generate the online detector of a [detector] table: with --c-dir the C "
        "sources (CasADi's per-sample terms and the wrapper), detector.h, a Makefile and a "
        "CMakeLists.txt building libdetector.a; with -o an FMI 2.0 (--fmi-version 3.0: FMI 3.0, "
        "scalar or, with --array-variables, array variables) co-simulation FMU (inputs "
        "q_meas[j], tau_m[j]; outputs r[j], threshold[j], alarm[j], alarm; parameters k, "
        "persistence). --print-config prints the default [detector] table, commented.",
    )
    build.add_argument("config", nargs="?", help="TOML file with a [detector] table")
    build.add_argument("-o", "--output", help="write the detector FMU there")
    build.add_argument("--c-dir", help="write the C library's sources there")
    add_fmi_options(build, blocks="q_meas, tau_m, r, threshold")
    build.add_argument("--print-config", action="store_true", help="print the default table")
    build.add_argument("--quiet", action="store_true", help="no progress output")
    build.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Build what was asked and say where it is.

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
    from workbench.deploy.config import DetectorConfig, default_detector_text

    if args.print_config:
        print(default_detector_text(), end="")
        return 0
    if not args.output and not args.c_dir:
        raise ConfigError("detector build: give -o detector.fmu, --c-dir DIR, or both")
    if args.array_variables and args.fmi_version != "3.0":
        raise ConfigError("detector build: --array-variables needs --fmi-version 3.0")
    from workbench.deploy.codegen import build_detector_fmu, write_c_library
    from workbench.deploy.online import OnlineDetector
    from workbench.progress import working

    config = DetectorConfig.from_file(args.config) if args.config else DetectorConfig()
    with working("detector build: resolving the [detector] table", quiet=args.quiet):
        detector = OnlineDetector.from_config(config)
    if args.c_dir:
        with working("detector build: generating the C library", quiet=args.quiet):
            written = write_c_library(detector, args.c_dir)
        names = ", ".join(path.name for path in written)
        print(f"{detector.label}: C library sources in {args.c_dir}/ ({names}); run make there")
    if args.output:
        with working("detector build: generating and compiling the FMU", quiet=args.quiet):
            path = build_detector_fmu(detector, args.output, fmi_version=args.fmi_version,
                                      array_variables=args.array_variables)  # fmt: skip
        print(f"{detector.label}: FMI {args.fmi_version} FMU {path}")
    return 0
