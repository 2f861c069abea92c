"""The temporary folders an FMU is extracted to: removed even where their owner is never closed,
and, for a child process that loads an FMU, even where the FMU kills it."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import weakref
from collections.abc import Sequence


def extraction_folder(owner: object, prefix: str) -> tuple[str, weakref.finalize]:
    """A new temporary folder for ``owner``'s extracted FMU and the finalizer that removes it.

    The finalizer runs once: when called (the owner's ``close``), when ``owner`` is collected,
    or at the interpreter's exit, whichever comes first. A process that dies without running its
    exit handlers (SIGKILL, a crash) leaves the folder behind.

    Parameters
    ----------
    owner : object
        The object the folder belongs to (an FMU driver or detector).
    prefix : str
        Start of the folder's name in the temporary folder (:func:`tempfile.mkdtemp`).

    Returns
    -------
    folder : str
        The new folder.
    remove : weakref.finalize
        ``remove()`` deletes the folder and its files.
    """
    folder = tempfile.mkdtemp(prefix=prefix)
    return folder, weakref.finalize(owner, shutil.rmtree, folder, ignore_errors=True)


def run_with_own_scratch(
    argv: Sequence[str],
    *,
    timeout: float,
    input: str | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess:
    """Run a child process whose temporary folder is one of this process's, removed afterwards.

    A child that loads an FMU extracts it into its temporary folder; a broken binary may kill
    the child (SIGSEGV, SIGBUS) before it cleans up, and a hanging one is killed at the timeout.
    The child's ``TMPDIR`` is a folder made here and removed when the child has ended, however
    it ended.

    Parameters
    ----------
    argv : sequence of str
        The command.
    timeout : float
        Seconds before the child is killed (s).
    input : str, optional
        Text written to its standard input.
    env : dict, optional
        Its environment (default this process's), ``TMPDIR`` replaced.

    Returns
    -------
    subprocess.CompletedProcess
        With its standard output and error as text.

    Raises
    ------
    subprocess.TimeoutExpired
        When the child did not end within ``timeout`` (it was killed; its folder is removed).
    """
    with tempfile.TemporaryDirectory(prefix="fmu-child-") as scratch:
        return subprocess.run(
            list(argv),
            input=input,
            capture_output=True,
            text=True,
            timeout=timeout,
            env=(os.environ if env is None else env) | {"TMPDIR": scratch},
            check=False,
        )
