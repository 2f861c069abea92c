"""``workbench robots``: list the built-in robot catalog, or describe one robot."""

from __future__ import annotations

import argparse
import json

from identification import DynamicModel, catalog_names, load_robot


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``robots`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "robots",
        help="list the robot catalog or describe one robot",
        description="List the built-in robots; with a name or a file, describe that robot "
        "and its base parameters.",
    )
    parser.add_argument("robot", nargs="?", help="catalog name or robot file to describe")
    parser.add_argument("--elastic", action="store_true", help="describe the elastic model")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """List the catalog, or print one robot's joints and base parameters.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    if args.robot is None:
        rows = []
        for name in catalog_names():
            robot = load_robot(name)
            rows.append({"name": name, "joints": robot.n, "elastic": robot.is_elastic})
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            print(f"{'name':<16}{'joints':>7}  elastic")
            for row in rows:
                print(f"{row['name']:<16}{row['joints']:>7}  {'yes' if row['elastic'] else 'no'}")
        return 0
    robot = load_robot(args.robot)
    model = DynamicModel(robot, elastic=args.elastic, evaluation="mapped")
    summary = {
        "name": robot.name,
        "source": str(robot.source),
        "joints": robot.n,
        "model": "elastic" if args.elastic else "rigid",
        "base_parameters": dict(zip(model.base_names, model.base_values.tolist(), strict=True)),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{robot.name}: {robot.n} joints, {summary['model']} model, {model.n_b} base parameters")
    print(f"from {robot.source}")
    for name, value in summary["base_parameters"].items():
        print(f"  {name:<8} {value: .6g}")
    return 0
