"""The C allocator of a process that lives all day (the station) kept from hoarding memory.

glibc's malloc gives each thread that allocates an arena of its own (up to eight per
core) and keeps what is freed in them for later. The station runs each run's work in
threads (the cell thread, meshcat's server, the camera's pool), and pydrake, VTK and
numpy free a run's cells and arrays back into those arenas: the resident set then grows
by an arena's worth at the second run and never shrinks, though nothing leaks. Two
arenas and a trim after each command (``malloc_trim``, which hands the free pages back)
keep it level. Elsewhere than glibc (musl, macOS) both do nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from functools import cache

__all__ = ["limit_allocator_arenas", "give_back_free_memory", "ARENAS"]

ARENAS = 2  # malloc arenas for the whole process: the station's threads take turns, they rarely contend
_M_ARENA_MAX = -8  # glibc's mallopt parameter (malloc.h)


@cache
def _glibc():
    """glibc, or None where the C library is another."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
    except OSError:
        return None
    return libc if hasattr(libc, "malloc_trim") and hasattr(libc, "mallopt") else None


def limit_allocator_arenas(arenas: int = ARENAS) -> bool:
    """At most ``arenas`` malloc arenas from now on (threads made after this share them);
    whether the C library took it."""
    libc = _glibc()
    return bool(libc is not None and libc.mallopt(_M_ARENA_MAX, arenas) == 1)


def give_back_free_memory() -> bool:
    """The allocator's free pages handed back to the system; whether any were."""
    libc = _glibc()
    return bool(libc is not None and libc.malloc_trim(0) == 1)
