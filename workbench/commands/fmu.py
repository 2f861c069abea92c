"""``workbench fmu build|check``: build the plant FMU of a robot, or check an external FMU."""

from __future__ import annotations

import argparse
import json


def add_fmi_options(parser: argparse.ArgumentParser, *, blocks: str) -> None:
    """``--fmi-version`` and ``--array-variables``, alike for every FMU the workbench builds.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``build`` parser.
    blocks : str
        Examples of the FMU's per-axis blocks, for the help text.
    """
    parser.add_argument(
        "--fmi-version",
        choices=("2.0", "3.0"),
        default="2.0",
        help="FMI version of the co-simulation FMU (default 2.0)",
    )
    parser.add_argument(
        "--array-variables",
        action="store_true",
        help=f"FMI 3.0: each block ({blocks}) as one array variable instead of scalars",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``fmu`` sub-command and its actions.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser("fmu", help="build the plant FMU or check an external FMU")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    build = actions.add_parser(
        "build",
        help="build the FMI 2.0 co-simulation plant FMU of a robot",
        description="Generate, compile (system C compiler) and zip the plant FMU of a catalog "
        "robot or a robot file. Builds are cached by the hash of their sources.",
    )
    build.add_argument("robot", help="catalog name or robot file")
    build.add_argument("--tip", help="the chain's tip link (URDF robots)")
    build.add_argument("--elastic", action="store_true", help="elastic-joint plant (2)-(3)")
    build.add_argument("--substeps", type=int, help="RK4 steps per communication step")
    build.add_argument("-o", "--output", help="write the FMU here (default: print cache path)")
    add_fmi_options(build, blocks="tau_m, q, ...")
    build.add_argument("--quiet", action="store_true", help="no progress output")
    build.set_defaults(handler=run_build)
    check = actions.add_parser(
        "check",
        help="say which plant variables an FMU provides and what is missing",
        description="Read an FMU, find our plant variables in it (structured names, FMI 3 "
        "arrays or a mapping file), check causalities, units, value references and "
        "capabilities, then load its binary, instantiate it and take one step in a child "
        "process. Exit status 2 when it cannot be the plant.",
    )
    check.add_argument("file", help="the FMU")
    check.add_argument("--map", dest="mapping", help="mapping TOML: [variables] ours = theirs")
    check.add_argument("--json", action="store_true", help="print JSON")
    check.set_defaults(handler=run_check)


def run_build(args: argparse.Namespace) -> int:
    """Build the FMU and print its path.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from fmus.build import build_plant_fmu
    from identification import load_robot
    from workbench.progress import working

    with working(f"fmu build {args.robot}: generating and compiling", quiet=args.quiet):
        path = build_plant_fmu(
            load_robot(args.robot, tip=args.tip),
            elastic=args.elastic,
            substeps=args.substeps,
            output=args.output,
            fmi_version=args.fmi_version,
            array_variables=args.array_variables,
        )
    print(path)
    return 0


def run_check(args: argparse.Namespace) -> int:
    """Print the check report; raise when the FMU cannot be the plant.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0: the FMU can be the plant.

    Raises
    ------
    FMUFileError
        When it cannot (after the report is printed): the problems in one line, naming the
        file and the variables (the CLI's exit status 2).
    """
    from fmus.check import check_fmu
    from fmus.detector_check import is_detector_description
    from fmus.errors import FMUFileError
    from fmus.variables import read_variable_map

    if is_detector_description(args.file):
        return _check_detector(args.file)
    mapping = read_variable_map(args.mapping) if args.mapping else None
    report = check_fmu(args.file, mapping=mapping)
    if args.json:
        print(
            json.dumps(
                {
                    "file": str(report.path),
                    "fmi_version": report.fmi_version,
                    "model_name": report.model_name,
                    "n_axes": report.n_axes,
                    "elastic": report.elastic,
                    "usable": report.usable,
                    "provided": {ours: theirs for ours, theirs, _, _ in report.provided},
                    "missing": list(report.missing),
                    "problems": list(report.problems),
                    "notes": list(report.notes),
                    "capabilities": report.capabilities,
                },
                indent=2,
            )
        )
    else:
        print(report.format())
    if not report.usable:
        raise FMUFileError(
            f"FMU {report.path}: not usable as the plant: {'; '.join(report.problems)}"
        )
    return 0


def _check_detector(path: str) -> int:
    """``fmu check`` of a detector FMU (:mod:`fmus.detector_check`): exit status 0 when usable."""
    from fmus.detector_check import detector_problems
    from fmus.errors import FMUFileError
    from fmus.fmu_file import read_checked_description

    n, elastic, problems = detector_problems(path)
    kind = "elastic (motor encoders too)" if elastic else "rigid"
    if problems:
        raise FMUFileError(f"FMU {path}: not usable as a detector: {'; '.join(problems)}")
    version = read_checked_description(path).fmiVersion
    print(f"{path}: FMI {version} detector FMU, {n} axes, {kind}: inputs, outputs, k and "
          "persistence present; it loads and steps: usable as the detector")  # fmt: skip
    return 0
