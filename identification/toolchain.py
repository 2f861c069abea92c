"""The system C compiler and the on-disk cache of the shared libraries it builds.

A library is cached under the SHA-256 of its C source, the compiler's identity and the compile
flags (:func:`library_path`), so a changed source or a compiler upgrade rebuilds and everything
else is reused by later processes. :func:`build_library` compiles into a scratch folder and moves
the result into place in one step. Used by :mod:`identification.compiled` and by the FMU and
observer builders.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile

try:
    import fcntl
except ImportError:  # not a POSIX system: builds are not serialized
    fcntl = None
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from filters.errors import ToolchainError

logger = logging.getLogger(__name__)

COMPILE_FLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-pthread")


def cache_directory() -> Path:
    """Folder of compiled libraries: ``$IMPACT_WORKBENCH_CACHE`` or the user cache folder.

    Returns
    -------
    pathlib.Path
        ``$IMPACT_WORKBENCH_CACHE`` when set, else ``impact-workbench`` under
        ``$XDG_CACHE_HOME`` or ``~/.cache``.
    """
    configured = os.environ.get("IMPACT_WORKBENCH_CACHE")
    if configured:
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "impact-workbench"


def c_compiler() -> str | None:
    """The system C compiler (``$CC`` or ``cc``/``gcc``), or None when there is none.

    Returns
    -------
    str or None
        The first of ``$CC``, ``cc``, ``gcc`` found on the ``PATH``; looked up once per value
        of ``$CC`` and ``$PATH`` (the analyses ask before every compiled kernel call).
    """
    return _first_compiler(os.environ.get("CC"), os.environ.get("PATH"))


def compiler_available() -> bool:
    """Whether a C compiler is there to build the compiled kernels.

    The kernels' modules take it as their ``available`` (each a name of its own, so that a test
    can take one kernel's numpy path alone).

    Returns
    -------
    bool
        True when :func:`c_compiler` finds one.
    """
    return c_compiler() is not None


@functools.lru_cache(maxsize=16)
def _first_compiler(compiler: str | None, path: str | None) -> str | None:
    for candidate in (compiler, "cc", "gcc"):
        if candidate and shutil.which(candidate, path=path):
            return candidate
    return None


@functools.cache
def compiler_identity(compiler: str) -> str:
    """The compiler's command and the first line of its ``--version``.

    Part of the cache keys, so that a compiler upgrade rebuilds.

    Parameters
    ----------
    compiler : str
        The compiler command.

    Returns
    -------
    str
        ``"COMMAND VERSION-LINE"``; the command alone when it is not found or does not answer.
    """
    path = shutil.which(compiler)
    if path is None:
        return compiler
    try:
        done = subprocess.run(
            [path, "--version"], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return compiler
    first = done.stdout.splitlines()[0] if done.stdout else ""
    return f"{compiler} {first}".strip()


def library_path(
    source: str,
    *,
    label: str,
    compiler: str | None = None,
    flags: Sequence[str] = COMPILE_FLAGS,
) -> Path:
    """Where the shared library of a C ``source`` is (or will be) cached.

    Parameters
    ----------
    source : str
        The C source.
    label : str
        A readable prefix of the file name.
    compiler : str, optional
        The compiler command; default :func:`c_compiler` (or ``cc``).
    flags : sequence of str, optional
        The compile flags.

    Returns
    -------
    pathlib.Path
        ``LABEL-DIGEST.so`` in :func:`cache_directory`, DIGEST from the SHA-256 of the source,
        the compiler's identity and the flags.
    """
    compiler = compiler or c_compiler() or "cc"
    digest = hashlib.sha256(
        "\0".join([source, compiler_identity(compiler), *flags]).encode()
    ).hexdigest()[:20]
    return cache_directory() / f"{label}-{digest}.so"


def build_library(
    source: str,
    *,
    label: str,
    compiler: str | None = None,
    flags: Sequence[str] = COMPILE_FLAGS,
) -> Path:
    """Compile C ``source`` to a shared library unless the cache has it; return its path.

    The library is written in a scratch folder beside its cache place and moved there in one
    step, so concurrent builds and interrupted ones never leave a partial file.

    Parameters
    ----------
    source : str
        The C source.
    label : str
        A readable prefix of the file name.
    compiler : str, optional
        The compiler command; default :func:`c_compiler`.
    flags : sequence of str, optional
        The compile flags.

    Returns
    -------
    pathlib.Path
        The cached library (see :func:`library_path`).

    Raises
    ------
    ToolchainError
        When no C compiler is found or compilation fails (the message holds the command and
        the compiler's last output).
    """
    compiler = compiler or c_compiler()
    if compiler is None or shutil.which(compiler) is None:
        looked_for = compiler or "$CC, cc, gcc"
        raise ToolchainError(
            f"no C compiler found (looked for {looked_for}): install one, e.g. "
            "'apt-get install gcc', or set CC"
        )
    path = library_path(source, label=label, compiler=compiler, flags=flags)

    def compile_into(scratch: Path) -> Path:
        target = scratch / path.name
        return compile_shared(source, target, compiler=compiler, flags=flags, what=label)

    return cached_build(path, compile_into, what="cached library")


def cached_build(cached: Path, build: Callable[[Path], Path], *, what: str) -> Path:
    """The intact cached artefact ``cached``, built by ``build`` when absent or damaged.

    Processes that need the same artefact at once (the workers of a campaign or of a test run)
    build it once: the first takes a lock beside it (``flock`` where the system has it) and the
    others wait, then find it built. The artefact is written in a scratch folder beside its
    place and moved there with its integrity record (:func:`replace_with_record`), so an
    interrupted build never leaves a file that is trusted.

    Parameters
    ----------
    cached : pathlib.Path
        Its place in the cache.
    build : callable
        ``build(scratch)`` writes the artefact in the folder ``scratch`` and returns its path.
    what : str
        What it is, for the log (``"cached library"``, ``"cached FMU"``).

    Returns
    -------
    pathlib.Path
        ``cached``, matching its record (:func:`cache_problem`).
    """
    if cached.exists() and cache_problem(cached) is None:
        return cached
    cached.parent.mkdir(parents=True, exist_ok=True)
    with _build_lock(cached.with_name(cached.name + ".lock")):
        if cached.exists():
            problem = cache_problem(cached)
            if problem is None:
                return cached
            logger.warning("%s %s %s: rebuilding it", what, cached, problem)
        with tempfile.TemporaryDirectory(dir=cached.parent) as scratch:
            replace_with_record(build(Path(scratch)), cached)
    return cached


@contextlib.contextmanager
def _build_lock(lock: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on the file ``lock`` (no lock where ``fcntl`` is missing)."""
    if fcntl is None:
        yield
        return
    with open(lock, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


INTEGRITY_SUFFIX = ".sha256"
"""Suffix of the record beside each cached artefact: its SHA-256 and size, written after it."""


def replace_with_record(built: Path, cached: Path) -> Path:
    """Move a freshly built file to its cache place, then write its integrity record beside it.

    The record is written last: a file without one (an interrupted move) is never trusted.

    Parameters
    ----------
    built : pathlib.Path
        The new file, on the cache's file system.
    cached : pathlib.Path
        Its place in the cache (replaced).

    Returns
    -------
    pathlib.Path
        ``cached``.
    """
    data = built.read_bytes()
    record = built.with_name(built.name + INTEGRITY_SUFFIX)
    record.write_text(f"{hashlib.sha256(data).hexdigest()} {len(data)}\n")
    os.replace(built, cached)
    os.replace(record, cached.with_name(cached.name + INTEGRITY_SUFFIX))
    return cached


def cache_problem(cached: Path) -> str | None:
    """Why a cached artefact cannot be trusted, or None when it matches its record.

    A truncated shared library kills the process that loads it (SIGBUS), so a cached file is
    used only when its size and SHA-256 are those recorded when it was built.

    Parameters
    ----------
    cached : pathlib.Path
        A cached file.

    Returns
    -------
    str or None
        ``"has no integrity record"``, ``"is 120 bytes, 41382 recorded"`` or ``"does not
        match its recorded SHA-256"``; None when its size and hash are those recorded.
    """
    try:
        recorded = cached.with_name(cached.name + INTEGRITY_SUFFIX).read_text().split()
        data = cached.read_bytes()
    except OSError:
        return "has no integrity record"
    if len(recorded) != 2 or not recorded[1].isdigit():
        return "has a malformed integrity record"
    if len(data) != int(recorded[1]):
        return f"is {len(data)} bytes, {recorded[1]} recorded"
    if hashlib.sha256(data).hexdigest() != recorded[0]:
        return "does not match its recorded SHA-256"
    return None


def compile_shared(
    source: str, target: Path, *, compiler: str, flags: Sequence[str], what: str
) -> Path:
    """Compile C ``source`` into the shared library ``target``, linking libm.

    The folder of ``target`` also gets the source, as ``target`` with the suffix ``.c``.

    Parameters
    ----------
    source : str
        The C source.
    target : pathlib.Path
        The shared library to write.
    compiler : str
        The compiler command.
    flags : sequence of str
        The compile flags.
    what : str
        What is compiled, named in the error message.

    Returns
    -------
    pathlib.Path
        ``target``.

    Raises
    ------
    ToolchainError
        When the compiler fails: the message holds ``what``, the command and the compiler's last
        output.
    """
    source_file = target.with_suffix(".c")
    source_file.write_text(source)
    command = [compiler, *flags, str(source_file), "-o", str(target), "-lm"]
    logger.info("compiling %s", target.name)
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise ToolchainError(
            f"compiling {what} failed ({' '.join(command)}):\n{done.stderr[-2000:]}"
        )
    return target
