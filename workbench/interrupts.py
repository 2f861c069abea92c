"""The signals that interrupt a command, as exceptions, and the exit status of each.

:func:`workbench.cli.main` raises :class:`Terminated` on SIGTERM as Python raises
``KeyboardInterrupt`` on SIGINT; a command that keeps what it wrote (a campaign) catches either
and returns its :func:`exit_status`.
"""

from __future__ import annotations

import signal


class Terminated(BaseException):
    """SIGTERM arrived: unwinds the command like Ctrl-C, so that it keeps what it wrote."""


STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}
"""The signals a command handles and its exit status for each (128 + the number)."""


def described(interrupt: BaseException) -> str:
    """How a command ended by ``interrupt`` says so: "interrupted", "terminated (SIGTERM)".

    Parameters
    ----------
    interrupt : KeyboardInterrupt or Terminated

    Returns
    -------
    str
    """
    return "terminated (SIGTERM)" if isinstance(interrupt, Terminated) else "interrupted"


def exit_status(interrupt: BaseException) -> int:
    """The exit status of a command ended by ``interrupt`` (130 Ctrl-C, 143 SIGTERM).

    Parameters
    ----------
    interrupt : KeyboardInterrupt or Terminated

    Returns
    -------
    int
    """
    return STATUS[signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT]


__all__ = ["STATUS", "Terminated", "described", "exit_status"]
