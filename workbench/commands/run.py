"""``workbench run``: the main job.

The full study of the paper (co-simulation, envelopes, detection, report) is built on the
capabilities that are not all there yet; until then ``run`` loads the robot, builds and compiles
its dynamic model, and prints its base parameters, so that a fresh install exercises the model.
"""

from __future__ import annotations

import argparse

from identification import DEFAULT_ROBOT, DynamicModel, load_robot


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` sub-command."""
    parser = subparsers.add_parser(
        "run",
        help="run the main job on a robot (default tx40)",
        description="Load the robot, build and compile its dynamic model and summarize it.",
    )
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="catalog name or robot file")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Build the model of the chosen robot and print its summary."""
    robot = load_robot(args.robot)
    model = DynamicModel(robot)
    model.compile()
    print(f"robot {robot.name}: {robot.n} joints, rigid model with {model.n_b} base parameters")
    print(model.base.to_frame().to_string(index=False))
    if robot.is_elastic:
        elastic = DynamicModel(robot, elastic=True)
        print(f"elastic model: {elastic.n_b} base parameters (rigid and flexible)")
    return 0
