"""``workbench robots``: list the robot catalog, describe one robot, or import a URDF.

``workbench robots import FILE.urdf [--tip LINK] -o robot.toml`` writes a robot file that names the
URDF and lists, commented, what a URDF does not hold (rotor inertias, friction overrides,
elastic data, controller gains).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from filters.errors import ConfigError

if TYPE_CHECKING:  # imported when a command runs: `workbench --help` stays fast
    from identification import DynamicModel


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``robots`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "robots",
        help="list the robot catalog, describe one robot or import a URDF",
        description="List the built-in robots; with a name or a file (TOML or URDF), describe "
        "that robot, its base parameters and the defaults the study derives for it; "
        "'robots import FILE.urdf -o robot.toml' writes a robot file for a URDF.",
    )
    parser.add_argument(
        "robot", nargs="?", help="catalog name, robot file (TOML or URDF), or 'import'"
    )
    parser.add_argument("urdf", nargs="?", help="with 'import': the URDF file")
    parser.add_argument("--tip", help="the chain's tip link (URDF robots)")
    parser.add_argument("-o", "--output", help="with 'import': the robot file to write")
    parser.add_argument("--force", action="store_true", help="with 'import': replace OUTPUT")
    parser.add_argument("--elastic", action="store_true", help="describe the elastic model")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """List the catalog, describe one robot, or write a robot file for a URDF.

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
        For ``import`` without a URDF or ``-o``, an existing output without ``--force``, or a
        second positional argument without ``import``; and the errors of the robot's file.
    """
    if args.robot == "import":
        return _import(args)
    if args.urdf is not None:
        raise ConfigError(f"unexpected argument {args.urdf!r} (only 'import' takes a file)")
    if args.robot is None:
        return _list(args)
    return _describe(args)


def _list(args: argparse.Namespace) -> int:
    from identification import catalog_names, load_robot

    rows = []
    for name in catalog_names():
        try:
            robot = load_robot(name)
        except ConfigError as error:  # e.g. a URDF robot whose package is not installed
            rows.append({"name": name, "joints": None, "elastic": None, "error": str(error)})
            continue
        rows.append({"name": name, "joints": robot.n, "elastic": robot.is_elastic})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'name':<16}{'joints':>7}  elastic")
    for row in rows:
        if row["joints"] is None:
            print(f"{row['name']:<16}{'-':>7}  unavailable: {row['error']}")
            continue
        print(f"{row['name']:<16}{row['joints']:>7}  {'yes' if row['elastic'] else 'no'}")
    return 0


def _defaults(model: DynamicModel) -> dict:
    from identification.defaults import study_defaults
    from workbench.simulation.controller import (
        DEFAULT_BANDWIDTH_HZ,
        FASTEST_POLE_FRACTION_OF_NYQUIST,
        fastest_closed_loop_pole,
        gains_for_motion,
    )
    from workbench.simulation.runs import robot_trajectory
    from workbench.study import StudyConfig

    defaults = study_defaults(model.robot)
    study = StudyConfig()
    gains = gains_for_motion(
        model,
        robot_trajectory("T1", model.robot),
        duration=study.duration,
        ts=study.ts,
        q=defaults["home"],
    )
    bandwidth_hz = gains.ki[0] / gains.kp[0] * 3 / (2 * math.pi)  # k_i/k_p = ω/3
    defaults["controller"] = {
        "fastest_pole_at_home_rad_s": fastest_closed_loop_pole(model, gains, defaults["home"]),
        "rule": "from [controller]"
        if model.robot.pid_gains
        else (
            f"triple pole at -2*pi*{DEFAULT_BANDWIDTH_HZ:g} rad/s on M_jj at home, lowered "
            f"until no coupled pole on the study's T1 exceeds "
            f"{FASTEST_POLE_FRACTION_OF_NYQUIST:g}*pi/ts"
        ),
        "bandwidth_hz_on_T1": None if model.robot.pid_gains else float(f"{bandwidth_hz:.9g}"),
        "kp": gains.kp.tolist(),
        "ki": gains.ki.tolist(),
        "kd": gains.kd.tolist(),
    }
    return defaults


def _finite(values) -> list[float | None]:
    """JSON has no infinity: an absent limit is written null."""
    return [float(value) if math.isfinite(value) else None for value in values]


def _describe(args: argparse.Namespace) -> int:
    from identification import DynamicModel, load_robot

    robot = load_robot(args.robot, tip=args.tip)
    model = DynamicModel(robot, elastic=args.elastic, evaluation="mapped")
    summary = {
        "name": robot.name,
        "source": str(robot.source),
        "joints": robot.n,
        "joint_names": [joint.name for joint in robot.joints],
        "tip": robot.tip,
        "model": "elastic" if args.elastic else "rigid",
        "limits": {
            "q_min": robot.q_limits[:, 0].tolist(),
            "q_max": robot.q_limits[:, 1].tolist(),
            "qd_max": _finite(robot.qd_max),
            "tau_max": _finite([joint.tau_max for joint in robot.joints]),
        },
        "defaults": _defaults(model),
        "base_parameters": dict(zip(model.base_names, model.base_values.tolist(), strict=True)),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{robot.name}: {robot.n} joints, {summary['model']} model, {model.n_b} base parameters")
    print(f"from {robot.source}" + (f", chain to {robot.tip}" if robot.tip else ""))
    for name, value in summary["base_parameters"].items():
        print(f"  {name:<8} {value: .6g}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from identification.urdf_template import robot_file_template
    from reports.files import write_text_atomic

    if args.urdf is None or args.output is None:
        raise ConfigError("robots import: give the URDF file and -o robot.toml")
    urdf, output = Path(args.urdf), Path(args.output)
    if output.suffix != ".toml":
        raise ConfigError(f"robots import: output {str(output)!r} must end in .toml")
    if output.exists() and not args.force:
        raise ConfigError(f"robots import: {str(output)!r} exists (use --force to replace it)")
    from identification.urdf_chain import read_urdf_robot

    robot = read_urdf_robot(urdf, tip=args.tip)
    write_text_atomic(output, robot_file_template(robot, urdf, output))
    print(f"wrote {output}: {robot.name}, {robot.n} joints, chain to {robot.tip}")
    return 0
