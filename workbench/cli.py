"""The ``workbench`` command line: one sub-command per module of :mod:`workbench.commands`.

Each command module defines ``register(subparsers)``, which adds its parser and sets its
``handler(args) -> int``. Modules are imported only when the command line is parsed, so that
``import workbench`` stays cheap.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading
from collections.abc import Sequence

from filters.errors import WorkbenchError

COMMAND_MODULES = (
    "run",
    "robots",
    "filters",
    "bench",
    "fmu",
    "study",
    "report",
    "identify",
    "campaign",
    "detect",
    "detector",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every sub-command registered.

    Returns
    -------
    argparse.ArgumentParser
        The ``workbench`` parser; each sub-command sets ``args.handler``.
    """
    parser = argparse.ArgumentParser(
        prog="workbench",
        description="Quantify the uncertainty-induced errors of robot collision detection.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"workbench.commands.{name}")
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line and return the process exit status.

    Errors of the workbench (bad files, bad values) are printed as one line on stderr with exit
    status 2; an interruption (Ctrl-C, SIGTERM) as one line with status 130 or 143, after the
    command has kept what it wrote (:mod:`reports.folders`); anything else is a bug and keeps
    its traceback.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: the command's, 0 without a command, 2 on a :class:`WorkbenchError`,
        130 on Ctrl-C, 143 on SIGTERM.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return 0
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main_thread else None
    try:
        return int(args.handler(args) or 0)
    except WorkbenchError as error:
        print(f"workbench {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"workbench {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"workbench {args.command}: terminated (SIGTERM)", file=sys.stderr)
        return 143
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


class Terminated(BaseException):
    """SIGTERM arrived: unwinds the command like Ctrl-C, so that it keeps what it wrote."""


def _terminate(signum: int, frame: object) -> None:
    """The SIGTERM handler of :func:`main`."""
    raise Terminated
