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
from workbench.interrupts import STATUS, Terminated, described, exit_status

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
    signals = _Signals()
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous, previous_hook = {}, sys.unraisablehook
    if in_main_thread:
        # a signal ignored since the start (``trap '' INT`` of a background job) stays ignored
        handled = [n for n in STATUS if signal.getsignal(n) is not signal.SIG_IGN]
        previous = {number: signal.signal(number, signals.handle) for number in handled}
        sys.unraisablehook = signals.unraisable
    try:
        status = int(args.handler(args) or 0)
        if signals.received is not None and status != STATUS[signals.received]:
            # its exception was only reported (a finalizer), or caught without its exit status
            signals.raise_recorded()
        return status
    except WorkbenchError as error:
        print(f"workbench {args.command}: error: {error}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Terminated) as error:
        print(f"workbench {args.command}: {described(error)}", file=sys.stderr)
        return exit_status(error)
    finally:
        signals.forget()  # first: a signal raised again later would meet the handlers put back
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
        if in_main_thread:
            sys.unraisablehook = previous_hook


_AGAIN_AFTER_S = 0.05
"""Delay before a signal whose exception a finalizer swallowed is raised again (s)."""


class _Signals:
    """The SIGINT and SIGTERM handler of :func:`main`, which records what it raised.

    Python reports an exception raised in a finalizer or a weak-reference callback and goes on;
    a signal handled there would be lost. Such a signal's exception is not reported: the signal
    is sent again a moment later to the main thread (:func:`signal.pthread_kill`, from a timer
    thread), so that
    its exception unwinds the command outside the finalizer; and the recorded signal is raised
    where the command would publish its output folder
    (:func:`reports.folders.add_publishing_check`) and when it returns.
    """

    def __init__(self):
        self.received: int | None = None
        self._report = sys.unraisablehook
        self._folders = None
        self._again: threading.Timer | None = None

    def unraisable(self, unraisable) -> None:
        """``sys.unraisablehook``: a signal's exception raised in a finalizer raises the signal
        again; anything else is reported as before."""
        if isinstance(unraisable.exc_value, (KeyboardInterrupt, Terminated)) and self.received:
            # raised from another thread a moment later, once this finalizer is done (raised
            # here, the handler would run inside this hook); the main thread handles it
            main = threading.main_thread().ident  # to the main thread: wakes a wait there
            self._again = threading.Timer(
                _AGAIN_AFTER_S, signal.pthread_kill, (main, self.received)
            )
            self._again.daemon = True
            self._again.start()
            return
        self._report(unraisable)

    def handle(self, number: int, frame: object) -> None:
        """Record ``number`` and raise its exception (KeyboardInterrupt or Terminated).

        A command writing a staged folder has imported :mod:`reports.folders`: the recorded
        signal then refuses its publication too (imported only then: it is not light).
        """
        self.received = number
        folders = sys.modules.get("reports.folders")
        if folders is not None and self._folders is None:
            self._folders = folders
            folders.add_publishing_check(self.raise_recorded)
        self.raise_recorded()

    def forget(self) -> None:
        """Cancel a signal not raised again yet; remove the publishing check, if one was added."""
        if self._again is not None:
            self._again.cancel()
        if self._folders is not None:
            self._folders.remove_publishing_check(self.raise_recorded)
            self._folders = None

    def raise_recorded(self) -> None:
        """Raise the exception of the signal received, if one was."""
        if self.received == signal.SIGTERM:
            raise Terminated
        if self.received == signal.SIGINT:
            raise KeyboardInterrupt
