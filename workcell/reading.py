"""The one way lfd opens a file it reads: a regular file, of bounded size, never a pipe.

``open()`` on a named pipe blocks until a writer comes (forever, if none does), on a
device it reads without end, on a folder it fails with an error that does not say what
was given. Every reader of a file a user names (scenarios, catalogues, meshes, the cell's
directives and the files they include, demo files, bags, plan folders, robot databases)
goes through :func:`regular_file` before anything opens the path, or reads it through
:func:`read_bounded`, which opens without blocking, checks again what it opened (the path
may have been swapped in between), and reads at most ``limit`` bytes.

:func:`name_inside` is for names that a file gives (a manifest's entries, a catalogue's
mesh, a material library): a plain relative name that stays inside its folder.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from workcell.errors import UserError, clip

__all__ = ["FileKindError", "regular_file", "read_bounded", "name_inside", "kind_of"]


class FileKindError(UserError):
    """A path that is not a readable regular file of the expected size."""


def kind_of(mode: int) -> str:
    """What a file of mode ``mode`` is, in a user's words."""
    if stat.S_ISREG(mode):
        return "a file"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def regular_file(path: str | Path, *, what: str, error: type[UserError] = FileKindError) -> Path:
    """``path`` if it names a regular file (a symbolic link to one is followed), else
    ``error`` saying what it is instead: missing, a folder, a named pipe, a device.

    Nothing is opened: a named pipe is told apart by its mode, not by reading it.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise error(f"{clip(path, 200)}: no such file; give the {what}") from None
    except OSError as err:
        raise error(f"{clip(path, 200)}: cannot read the {what}: {err.strerror}") from None
    if not stat.S_ISREG(mode):
        raise error(f"{clip(path, 200)}: is {kind_of(mode)}, not a file; give the {what}")
    return path


def read_bounded(path: str | Path, *, what: str, limit: int, error: type[UserError] = FileKindError,
                 too_large: str | None = None) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Parameters
    ----------
    path
        The file.
    what
        What the file is, for messages ("scenario", "mesh").
    limit
        The most bytes such a file may hold; a larger one is refused before it is read.
    error
        The :class:`UserError` subclass to raise.
    too_large
        What to say after "larger than N" for a file over the limit (default: that it is
        not a {what} lfd reads).
    """
    path = regular_file(path, what=what, error=error)
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise error(f"{clip(path, 200)}: cannot read the {what}: {err.strerror}") from None
    with os.fdopen(descriptor, "rb") as file:
        info = os.fstat(descriptor)
        if not stat.S_ISREG(info.st_mode):  # swapped since the check
            raise error(f"{clip(path, 200)}: is {kind_of(info.st_mode)}, not a file; give the {what}")
        if info.st_size > limit:
            raise error(f"{clip(path, 200)}: larger than {_size(limit)}: "
                        + (too_large or f"not a {what} lfd reads"))
        os.set_blocking(descriptor, True)
        try:
            data = file.read(limit + 1)
        except OSError as err:
            raise error(f"{clip(path, 200)}: cannot read the {what}: {err.strerror}") from None
    if len(data) > limit:  # grew while it was read
        raise error(f"{clip(path, 200)}: larger than {_size(limit)}: " + (too_large or f"not a {what} lfd reads"))
    return data


def name_inside(folder: str | Path, name, *, what: str, error: type[UserError] = FileKindError) -> Path:
    """The path of ``name`` in ``folder``, for a name that a file gives: a relative path
    that stays inside ``folder`` once symbolic links are followed (no ``..`` out of it,
    no absolute path, no NUL)."""
    folder = Path(folder)
    if not isinstance(name, str) or not name or "\0" in name or os.path.isabs(name) or name.startswith("~"):
        raise error(f"{folder}: the {what} {clip(name)} is not a relative name inside the folder")
    candidate = folder / name
    root = folder.resolve()
    resolved = candidate.resolve()
    if resolved != root and root not in resolved.parents:
        raise error(f"{folder}: the {what} {clip(name)} lies outside the folder; only files inside it are read")
    return candidate


def _size(limit: int) -> str:
    if limit >= 1 << 30:
        return f"{limit / (1 << 30):g} GiB"
    if limit >= 1 << 20:
        return f"{limit / (1 << 20):g} MiB"
    if limit >= 1 << 10:
        return f"{limit / (1 << 10):g} KiB"
    return f"{limit} bytes"
