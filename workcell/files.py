"""Files that are whole or absent, and folders whose files belong to one set.

:func:`write_atomically` writes beside the file's place, then moves it in one step: a run
interrupted while it writes (Ctrl-C, a crash) leaves the previous version of the file,
or none, never half of one. :func:`replaced_folder` does the same for a folder of files
that belong together (a plan's verification, report, preview and trajectories): the new
set is written into a fresh folder that then takes the old one's place in one step, so
the folder never holds parts of two sets. Files are created readable as the umask
allows, like any other file the user makes.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["write_atomically", "replaced_folder"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomically(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path``, creating its folder; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = data.encode() if isinstance(data, str) else data
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(raw)
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes 0600
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


@contextmanager
def replaced_folder(path: str | Path, owned=()):
    """Write a new set of files into the yielded folder; on leaving the block without an
    error it takes the place of ``path`` in one step (an atomic exchange on Linux).

    Whatever else ``path`` held (another program's files, the learning report beside a
    plan) is kept, but for the names in ``owned``: they belong to the set, and a set
    that does not write one of them leaves none. An error in the block leaves ``path``
    as it was. A folder left over by a process killed half way (``.<name>.new-*``,
    ``.<name>.old-*``) is removed the next time.
    """
    path = Path(path).absolute()
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f".{path.name}.new-*"):
        shutil.rmtree(stale, ignore_errors=True)
    for stale in path.parent.glob(f".{path.name}.old-*"):
        shutil.rmtree(stale, ignore_errors=True)
    new = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.new-"))
    try:
        os.chmod(new, 0o777 & ~_umask())
        yield new
        if path.is_dir():
            _keep_others(path, new, set(owned))
        _swap_into_place(new, path)
    finally:
        shutil.rmtree(new, ignore_errors=True)


def _keep_others(old: Path, new: Path, owned: set) -> None:
    """Hard-link (else copy) into ``new`` what ``old`` holds that ``new`` does not, but
    the ``owned`` names."""
    for entry in old.iterdir():
        target = new / entry.name
        if target.exists() or entry.name.startswith(".") or entry.name in owned:
            continue
        if entry.is_dir():
            shutil.copytree(entry, target, copy_function=_link_or_copy)
        else:
            _link_or_copy(entry, target)


def _link_or_copy(source, target) -> None:
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _swap_into_place(new: Path, path: Path) -> None:
    """``new`` becomes ``path``; the old ``path`` ends where ``new`` was (and is removed)."""
    if not path.exists():
        os.rename(new, path)
        new.mkdir()  # the caller removes it
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        exchanged = libc.renameat2(_AT_FDCWD, os.fsencode(new), _AT_FDCWD, os.fsencode(path),
                                   _RENAME_EXCHANGE) == 0
    except (AttributeError, OSError):
        exchanged = False
    if not exchanged:  # not Linux, or a file system without the exchange: two renames
        old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.old-"))
        os.rmdir(old)
        os.rename(path, old)
        os.rename(new, path)
        os.rename(old, new)
