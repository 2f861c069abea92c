"""Is a file a loadable shared library of this platform? A structural check of its ELF header.

Loading a truncated library does not fail cleanly: ``dlopen`` maps its segments past the end of
the file and the process dies of SIGBUS on the first access. :func:`shared_library_problem`
reads the ELF header (System V ABI, chapter 4) and the program and section header tables, and
says why the bytes cannot be this platform's library (empty, not ELF, another word size, byte
order or machine, not a shared object, a table or segment past the end of the file) before
anything loads them. It costs microseconds; it does not replace loading the library, which
:mod:`fmus.probe` does in a child process.
"""

from __future__ import annotations

import platform
import struct
import sys

ELF_MAGIC = b"\x7fELF"
ELF_HEADER_SIZE = 64
"""Size of the ELF64 header (bytes)."""
PROGRAM_HEADER_SIZE = 56
SECTION_HEADER_SIZE = 64
SHARED_OBJECT = 3
"""``ET_DYN``, the ``e_type`` of a shared object."""
LOADED_TYPES = {1: "PT_LOAD", 2: "PT_DYNAMIC"}
"""Segments the loader reads from the file."""
MACHINES = {3: "i386", 40: "arm", 62: "x86_64", 183: "aarch64", 243: "riscv64"}
"""``e_machine`` codes → names."""
PLATFORM_MACHINES = {"x86_64": 62, "amd64": 62, "aarch64": 183, "arm64": 183, "riscv64": 243}
"""``platform.machine()`` (lower case) → the ``e_machine`` its libraries have."""


def shared_library_problem(data: bytes) -> str | None:
    """Why ``data`` cannot be a shared library of this platform, or None (module docstring).

    Only ELF platforms (Linux) are checked; elsewhere the answer is always None.

    Parameters
    ----------
    data : bytes
        The library file's content.

    Returns
    -------
    str or None
        What is wrong, e.g. ``"truncated: its segment PT_LOAD at bytes 44520…45096 ends past
        the 25400-byte file"``; None when the headers describe a library that fits in the file.
    """
    if not sys.platform.startswith("linux"):
        return None
    if not data:
        return "empty (0 bytes)"
    if not data.startswith(ELF_MAGIC):
        return f"not an ELF shared library (it starts with bytes {data[:4].hex(' ')})"
    if len(data) < ELF_HEADER_SIZE:
        return f"truncated: {len(data)} bytes, shorter than an ELF header"
    return _header_problem(data) or _table_problem(data)


def _header_problem(data: bytes) -> str | None:
    word, order = data[4], data[5]
    if word != 2:
        return f"a {'32' if word == 1 else 'unknown'}-bit ELF file; this platform loads 64-bit"
    if order != 1:
        return "a big-endian ELF file; this platform is little-endian"
    kind, machine = struct.unpack_from("<HH", data, 16)
    if kind != SHARED_OBJECT:
        return f"an ELF file of type {kind}, not a shared object (type {SHARED_OBJECT})"
    expected = PLATFORM_MACHINES.get(platform.machine().lower())
    if expected is not None and machine != expected:
        return (
            f"built for {MACHINES.get(machine, f'machine {machine}')}, not for this "
            f"{MACHINES[expected]} platform"
        )
    return None


def _table_problem(data: bytes) -> str | None:
    size = len(data)
    phoff, shoff = struct.unpack_from("<QQ", data, 32)
    phnum, shnum = struct.unpack_from("<H", data, 56)[0], struct.unpack_from("<H", data, 60)[0]
    end = phoff + phnum * PROGRAM_HEADER_SIZE
    if end > size:
        return f"truncated: its program headers end at byte {end} of the {size}-byte file"
    for index in range(phnum):
        kind, _, offset = struct.unpack_from("<IIQ", data, phoff + index * PROGRAM_HEADER_SIZE)
        filesz = struct.unpack_from("<Q", data, phoff + index * PROGRAM_HEADER_SIZE + 32)[0]
        if kind in LOADED_TYPES and offset + filesz > size:
            return (
                f"truncated: its segment {LOADED_TYPES[kind]} at bytes {offset}…"
                f"{offset + filesz} ends past the {size}-byte file"
            )
    end = shoff + shnum * SECTION_HEADER_SIZE
    if shoff and end > size:
        return f"truncated: its section headers end at byte {end} of the {size}-byte file"
    return None
