"""The temporary folder an FMU is extracted to, removed even where its owner is never closed."""

from __future__ import annotations

import shutil
import tempfile
import weakref


def extraction_folder(owner: object, prefix: str) -> tuple[str, weakref.finalize]:
    """A new temporary folder for ``owner``'s extracted FMU and the finalizer that removes it.

    The finalizer runs once: when called (the owner's ``close``), when ``owner`` is collected,
    or at the interpreter's exit, whichever comes first. Only a process killed outright leaves
    the folder behind.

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
