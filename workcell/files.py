"""Files that are whole or absent, and folders whose files lfd owns.

:func:`write_atomically` writes beside the file's place, then moves it in one step: a run
interrupted while it writes (Ctrl-C, a crash) leaves the previous version of the file,
or none, never half of one.

:func:`owned_set` writes a set of files that belong together (a plan's verification,
report, preview and trajectories; a ROS 2 export) into a folder lfd owns. lfd writes
and replaces only what it owns:

- a folder lfd owns holds its ownership record, :data:`RECORD`: the name, size and
  SHA-256 of every file lfd wrote there, and the folders it made;
- lfd writes into a new folder (it makes it), an empty one, or one it owns; a folder
  that holds anything else and no record is refused, whatever it holds;
- in a folder it owns, lfd overwrites or removes only the files of its record whose
  bytes are still what it wrote; a file that changed since is the user's, and so is
  anything else there (hidden files, ``.git/``, symbolic links, a folder of one's own):
  lfd leaves it as it is, and refuses, naming it, a set that would have to replace it;
- the new set is written into a staging folder inside the folder first; only when all
  of it is written do its files move into place, each in one step, the set's ``last``
  file (a manifest) removed first and moved in last. A reader that finds no manifest,
  or files that do not match it, is reading a set being written or left incomplete;
- :func:`folder_lock` holds a lock file in the folder (``fcntl.flock``) while a process
  uses it: a second process that would write the folder is refused at once, naming the
  first one's process id and what it is doing.

Files are created readable as the umask allows, like any other file the user makes.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import secrets
import shutil
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

from workcell.errors import UserError, clip
from workcell.reading import kind_of, read_bounded

__all__ = ["write_atomically", "owned_set", "claim_folder", "folder_lock", "folder_in_use", "precheck",
           "write_owned", "FolderError", "OwnedFolder", "RECORD", "LOCK", "folder_error"]

RECORD = ".lfd-owned.json"  # the ownership record of a folder lfd made or adopted empty
LOCK = ".lfd-lock"  # the lock file of a folder in use
_STAGING = ".lfd-staging-"
_RECORD_FORMAT = "lfd-owned 1"
_RECORD_LIMIT = 4 << 20
_CHUNK = 1 << 20
# What the OS says when a folder cannot take lfd's files, and what the user can do.
# errno -> what to do (an OSError's errno may be None).
_FIXES: dict[int | None, str] = {errno.ENOSPC: "the disk is full: free some space, or give a folder on another disk",
          errno.EDQUOT: "the disk quota is used up: free some space, or give a folder on another disk",
          errno.EROFS: "it is on a read-only file system: give a folder you can write",
          errno.EACCES: "no permission to write there: give a folder you can write",
          errno.EPERM: "writing there is not permitted (an immutable or protected folder): give a folder you "
                       "can write",
          errno.ENAMETOOLONG: "a name is too long for the file system: give a shorter name",
          errno.EBUSY: "it is in use by the system (a mount point?): give a folder inside it",
          errno.EXDEV: "it spans two file systems: give a folder on one",
          errno.ENOTDIR: "a part of the path is a file, not a folder: give another folder",
          errno.ELOOP: "a symbolic link loops: give another folder",
          errno.EIO: "the disk reports an input/output error: give a folder on another disk"}


class FolderError(UserError):
    """An output folder lfd may not, or cannot, write as asked."""


def folder_error(err: OSError, folder, doing: str = "write") -> FolderError:
    """The refusal to say for ``err``, raised while lfd was writing ``folder``."""
    fix = _FIXES.get(err.errno, "give another folder")
    return FolderError(f"{clip(folder, 200)}: cannot {doing} there ({err.strerror or err}): {fix}; nothing of "
                       f"this set was left half-written")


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


def _lstat(path: Path):
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None


def _digest(path: Path) -> str:
    """The SHA-256 of a regular file, opened without blocking and without following a link."""
    descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(descriptor, "rb") as file:
        if not stat.S_ISREG(os.fstat(descriptor).st_mode):
            raise FolderError(f"{path}: is not a file")
        digest = hashlib.sha256()
        while chunk := file.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def _entry_of(path: Path, info) -> dict:
    if stat.S_ISDIR(info.st_mode):
        return {"kind": "folder"}
    return {"kind": "file", "states": [[info.st_size, _digest(path)]]}


class OwnedFolder:
    """A folder lfd owns: its path and its ownership record (name -> entry).

    An entry is ``{"kind": "folder"}`` or ``{"kind": "file", "states": [[size, sha256], ...]}``:
    the states the file may be in and still be lfd's (two while a set is moved into place);
    with ``"set"``, the set it belongs to (:func:`owned_set`'s ``what``).
    """

    def __init__(self, path: Path, entries: dict, made: bool, staging: list, what: str):
        self.path, self.entries, self.made, self.staging, self.what = path, entries, made, staging, what

    # -- what is whose ----------------------------------------------------------------

    def foreign(self, name: str) -> str | None:
        """None when ``name`` is absent or lfd's as its record says; else why it is not."""
        path = self.path / name
        for parent in list(Path(name).parents)[-2::-1]:  # a folder on the way may be a link of the user's
            if _lstat(self.path / parent) is not None and stat.S_ISLNK(os.lstat(self.path / parent).st_mode):
                return f"{self.path / parent}: is a symbolic link, and lfd never writes through or replaces one"
        info = _lstat(path)
        if info is None:
            return None
        entry = self.entries.get(name)
        if stat.S_ISLNK(info.st_mode):
            return f"{path}: is a symbolic link, and lfd never writes through or replaces one"
        if entry is None:
            return f"{path}: is {kind_of(info.st_mode)} that lfd did not write"
        if entry["kind"] == "folder":
            return None if stat.S_ISDIR(info.st_mode) else f"{path}: is {kind_of(info.st_mode)} now, not lfd's folder"
        if not stat.S_ISREG(info.st_mode):
            return f"{path}: is {kind_of(info.st_mode)} now, not the file lfd wrote"
        sizes = {size for size, _ in entry["states"]}
        if info.st_size not in sizes or _digest(path) not in {d for _, d in entry["states"]}:
            return f"{path}: changed since lfd wrote it (its bytes are not lfd's any more: the file is yours)"
        return None

    def owns(self, name: str) -> bool:
        """Whether ``name`` is there and still lfd's."""
        return name in self.entries and _lstat(self.path / name) is not None and self.foreign(name) is None

    def refuse_foreign(self, names) -> None:
        """Refuse, naming it, the first of ``names`` that lies there and is not lfd's."""
        for name in names:
            why = self.foreign(name)
            if why is not None:
                raise FolderError(f"{why}; lfd never overwrites or deletes a file it did not write: move it "
                                  f"away, or give lfd another {self.what}")

    # -- the record -------------------------------------------------------------------

    def reload(self) -> None:
        """The record as it is now (another process may have written the folder before
        this one took its lock)."""
        if _lstat(self.path / RECORD) is not None:
            fresh = _read_record(self.path, self.what)
            self.entries, self.staging = fresh.entries, fresh.staging
            self.made = self.made or fresh.made

    def save(self) -> None:
        record = {"format": _RECORD_FORMAT, "what": self.what, "made": self.made, "staging": list(self.staging),
                  "entries": self.entries}
        write_atomically(self.path / RECORD, json.dumps(record, indent=1, sort_keys=True) + "\n")

    def record_file(self, name: str) -> None:
        """Add the file ``name``, as it is now, to the record (lfd just wrote it there)."""
        self.reload()
        info = _lstat(self.path / name)
        if info is not None and stat.S_ISREG(info.st_mode):
            self.entries[name] = _entry_of(self.path / name, info)
            self.save()

    # -- staging ----------------------------------------------------------------------

    def new_staging(self) -> Path:
        name = f"{_STAGING}{os.getpid()}-{secrets.token_hex(4)}"
        self.staging.append(name)
        self.save()
        os.mkdir(self.path / name, 0o777)
        return self.path / name

    def drop_staging(self, staging: Path) -> None:
        shutil.rmtree(staging, ignore_errors=True)
        if staging.name in self.staging:
            self.staging.remove(staging.name)
        try:
            self.save()
        except OSError:
            pass

    def clear_stale_staging(self) -> None:
        """Staging folders left by a process killed half way (the caller holds the lock)."""
        if not self.staging:
            return
        for name in list(self.staging):
            shutil.rmtree(self.path / name, ignore_errors=True)
        self.staging = []
        self.save()

    def remove_if_unused(self) -> None:
        """A folder lfd claimed for a set it then did not write, as it was: lfd's record
        and lock gone again if it holds nothing else, and the folder too if lfd made it."""
        try:
            if set(os.listdir(self.path)) <= {RECORD, LOCK}:
                for name in (RECORD, LOCK):
                    (self.path / name).unlink(missing_ok=True)
                if self.made:
                    os.rmdir(self.path)
        except OSError:
            pass

    # -- moving a staged set into place ------------------------------------------------

    def of_set(self, group: str) -> list:
        """The recorded names of the set ``group`` (a plan, an export) in this folder."""
        return sorted(n for n, e in self.entries.items() if e.get("set") == group)

    def commit(self, staging: Path, *, group: str, last: str | None = None, keep=()) -> None:
        """The staged files take their places as the set ``group``; lfd's files of that
        set before that the new one does not hold are removed (but ``keep``; another set
        in the same folder, a plan beside an export, is left as it is); ``last`` moves in
        last of all."""
        staged = {name: dict(entry, set=group) for name, entry in _walk(staging).items()}
        previous = [n for n in self.of_set(group) if n not in staged and n not in keep]
        self.refuse_foreign(sorted(staged) + previous)
        for name, entry in staged.items():  # lfd's either way while the files move
            old = self.entries.get(name)
            if entry["kind"] == "file" and old is not None and old["kind"] == "file":
                entry = dict(entry, states=old["states"] + entry["states"])
            self.entries[name] = entry
        self.save()
        if last is not None and last in staged:
            (self.path / last).unlink(missing_ok=True)
        for name in sorted(staged):  # parents before their files
            if name == last:
                continue
            if staged[name]["kind"] == "folder":
                if _lstat(self.path / name) is None:
                    os.mkdir(self.path / name, 0o777)
            else:
                os.replace(staging / name, self.path / name)
        self._remove(previous)
        if last is not None and last in staged:
            os.replace(staging / last, self.path / last)
        for name in staged:
            if staged[name]["kind"] == "file":
                self.entries[name] = staged[name]
        self.save()

    def _remove(self, names: list) -> None:
        """lfd's files and folders of ``names`` (checked as lfd's): files first, then the
        folders that are empty then (a folder holding a file of the user's stays)."""
        for name in names:
            if self.entries.get(name, {}).get("kind") == "file":
                (self.path / name).unlink(missing_ok=True)
                del self.entries[name]
        for name in sorted((n for n in names if self.entries.get(n, {}).get("kind") == "folder"), reverse=True):
            try:
                os.rmdir(self.path / name)
                del self.entries[name]
            except FileNotFoundError:
                del self.entries[name]
            except OSError:
                pass  # it holds a file that is not lfd's: the folder stays, and stays recorded


def _walk(staging: Path) -> dict:
    """name -> entry of everything written under ``staging`` (relative, POSIX names)."""
    found = {}
    for root, dirs, files in os.walk(staging):
        for name in dirs + files:
            path = Path(root) / name
            found[path.relative_to(staging).as_posix()] = _entry_of(path, os.lstat(path))
    return found


def _read_record(folder: Path, what: str) -> OwnedFolder:
    path = folder / RECORD
    if stat.S_ISLNK(os.lstat(path).st_mode):
        raise FolderError(f"{path}: is a symbolic link, not lfd's ownership record: lfd did not make {folder}; "
                          f"give lfd a new or empty {what}")
    try:
        record = json.loads(read_bounded(path, what="ownership record", limit=_RECORD_LIMIT, error=FolderError))
        entries = record["entries"]
        if record.get("format") != _RECORD_FORMAT or not isinstance(entries, dict):
            raise ValueError("not lfd's format")
        for name, entry in entries.items():
            _check_entry(folder, name, entry)
        staging = [s for s in record.get("staging", []) if isinstance(s, str) and s.startswith(_STAGING)
                   and "/" not in s]
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise FolderError(f"{path}: not an ownership record lfd wrote ({clip(err)}): lfd cannot tell its files "
                          f"from yours there; give lfd a new or empty {what}") from None
    return OwnedFolder(folder, entries, bool(record.get("made")), staging, what)


def _check_entry(folder: Path, name, entry) -> None:
    """A recorded name is a plain relative path inside the folder, by its words alone (a
    symbolic link since put at it is the user's, told by :meth:`OwnedFolder.foreign`)."""
    if not isinstance(name, str) or not name or "\0" in name or os.path.isabs(name) or name.startswith("~") \
            or ".." in Path(name).parts or name in (RECORD, LOCK) or name.startswith(_STAGING):
        raise ValueError(f"the recorded name {clip(name)} is not a name lfd writes inside the folder")
    if not isinstance(entry, dict):
        raise ValueError(f"{clip(name)}: not an entry")
    if entry.get("kind") == "folder":
        return
    if entry.get("kind") != "file" or not all(isinstance(s, int) and isinstance(d, str) for s, d in entry["states"]):
        raise ValueError(f"{clip(name)}: not a file entry")


def claim_folder(path, *, what: str = "output folder") -> OwnedFolder:
    """The folder ``path`` as lfd's to write: made if missing, adopted if empty, or
    already lfd's (it holds lfd's record); any other folder is refused.

    Raises
    ------
    FolderError
        ``path`` is a file, a pipe or a device; a folder that holds something and no
        record of lfd's; or cannot be made (the OS's reason, and the fix).
    """
    path = Path(path)
    try:
        info = os.stat(path)  # the folder the user names may be a link to one
    except FileNotFoundError:
        info = None
    except OSError as err:
        raise folder_error(err, path, "look") from None
    try:
        if info is None:
            os.makedirs(path, 0o777)
            folder = OwnedFolder(path, {}, True, [], what)
            folder.save()
            return folder
        if not stat.S_ISDIR(info.st_mode):
            raise FolderError(f"{clip(path, 200)}: is {kind_of(info.st_mode)}, not a folder; give a folder (it is "
                              f"made if missing)")
        names = os.listdir(path)
        if RECORD in names:
            return _read_record(path, what)
        if names:
            raise _not_lfds(path, names)
        folder = OwnedFolder(path, {}, False, [], what)
        folder.save()
        return folder
    except OSError as err:
        raise folder_error(err, path) from None


def _not_lfds(path: Path, names: list) -> FolderError:
    shown = ", ".join(sorted(names)[:4]) + (", ..." if len(names) > 4 else "")
    return FolderError(f"{clip(path, 200)}: not empty (it holds {clip(shown, 200)}), and lfd did not make it: lfd "
                       f"writes only into a new or empty folder, or one it made, so that it never replaces a file "
                       f"of yours; give a new folder (e.g. {clip(path / 'lfd-out', 200)})")


def precheck(path, *, what: str = "output folder", expect=()) -> None:
    """Refuse at once, before the work, what writing the set ``what`` (the names
    ``expect``) into the folder ``path`` would refuse then (nothing is made or written)."""
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as err:
        raise folder_error(err, path, "look") from None
    if not stat.S_ISDIR(info.st_mode):
        raise FolderError(f"{clip(path, 200)}: is {kind_of(info.st_mode)}, not a folder; give a folder (it is made "
                          f"if missing)")
    try:
        names = os.listdir(path)
    except OSError as err:
        raise folder_error(err, path, "look") from None
    if RECORD in names:
        folder = _read_record(path, what)
        folder.refuse_foreign(folder.of_set(what) + list(expect))
    elif names:
        raise _not_lfds(path, names)


# -- the lock ----------------------------------------------------------------------------

_INSTEAD = {"planned": "plan into another folder", "exported into": "export into another folder"}
_HELD: dict = {}  # real path of a folder -> [descriptor, purpose, depth]: the locks this process holds


@contextmanager
def folder_lock(folder: OwnedFolder, purpose: str):
    """Hold the folder's lock while it is ``purpose`` ("planned", "executed", "exported
    into"); a process holding it already (this one) takes it again at once.

    Raises
    ------
    FolderError
        Another process holds it: its process id and what it is doing.
    """
    key = os.path.realpath(folder.path)
    if key in _HELD:
        _HELD[key][2] += 1
        try:
            yield
        finally:
            _HELD[key][2] -= 1
        return
    path = folder.path / LOCK
    try:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o666)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise FolderError(f"{path}: is a symbolic link, not lfd's lock file; move it away") from None
        raise folder_error(err, folder.path) from None
    try:
        if not stat.S_ISREG(os.fstat(descriptor).st_mode):
            raise FolderError(f"{path}: is not lfd's lock file; move it away")
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(descriptor, 200, 0).decode(errors="replace").split(" ", 1)
            pid = holder[0] if holder[0].strip().isdigit() else "?"
            doing = holder[1].strip() if len(holder) > 1 else "used"
            instead = _INSTEAD.get(purpose, "give another folder")
            raise FolderError(f"{folder.path} is being {doing} (process {pid}): wait for it to finish, or "
                              f"{instead}") from None
        os.ftruncate(descriptor, 0)
        os.pwrite(descriptor, f"{os.getpid()} {purpose}".encode(), 0)
        _HELD[key] = [descriptor, purpose, 1]
        try:
            yield
        finally:
            del _HELD[key]
            os.ftruncate(descriptor, 0)
    finally:
        os.close(descriptor)


# -- a set of files ------------------------------------------------------------------------

_WRITE_ERRNOS = frozenset(_FIXES)


@contextmanager
def owned_set(path, *, what: str, last: str | None = None, keep=(), purpose: str = "written", expect=()):
    """Write a new set of files into the folder ``path``, which lfd owns (or makes).

    Yields a staging folder inside it: write the set there. Leaving the block without an
    error, the set takes its place (:meth:`OwnedFolder.commit`; ``last`` moves in last,
    lfd's files of the set before that are not in the new one go, but ``keep``). An
    error leaves the folder as it was, the staging folder gone, and a folder made for
    the set removed again. ``expect``: names the set will write, checked before the block
    runs, so that a set that could not be moved into place is refused before the work.

    Raises
    ------
    FolderError
        The folder is not lfd's, holds a file of the user's where the set goes, is in
        use by another process, or cannot take the files (full, read-only, a name too long).
    """
    folder = claim_folder(path, what=what)
    try:
        with folder_lock(folder, purpose):
            folder.reload()
            folder.clear_stale_staging()
            # Every file of the set before is replaced or removed: each must still be lfd's.
            folder.refuse_foreign(sorted(set(folder.of_set(what)) - set(keep)) + list(expect))
            staging = folder.new_staging()
            try:
                yield staging
                folder.commit(staging, group=what, last=last, keep=keep)
            finally:
                folder.drop_staging(staging)
    except OSError as err:
        if err.errno in _WRITE_ERRNOS:
            raise folder_error(err, folder.path) from None
        raise
    finally:
        folder.remove_if_unused()


@contextmanager
def folder_in_use(path, *, what: str, purpose: str):
    """The folder ``path`` claimed (:func:`claim_folder`) and locked while the block runs
    (:func:`folder_lock`): yields the :class:`OwnedFolder`."""
    folder = claim_folder(path, what=what)
    try:
        with folder_lock(folder, purpose):
            folder.reload()
            yield folder
    finally:
        folder.remove_if_unused()


def write_owned(path, name: str, data: str | bytes, *, what: str = "output folder") -> Path:
    """Write the file ``name`` into the folder ``path`` that lfd owns (or makes), whole,
    and record it as lfd's; refused when a file of the user's lies at that name."""
    folder = claim_folder(path, what=what)
    with folder_lock(folder, "written"):
        folder.reload()
        folder.refuse_foreign([name])
        try:
            write_atomically(folder.path / name, data)
            folder.record_file(name)
        except OSError as err:
            raise folder_error(err, folder.path) from None
    return folder.path / name
