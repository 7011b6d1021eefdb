"""Opening a robot database file: the path, the connection, and whether the file is ours.

Before lfd reads or migrates a file it checks the file is a robot database: its schema
version (SQLite's ``user_version``) is one lfd's migrations reach, and its tables and
indexes are exactly those the migrations up to that version create, by name and
definition. A file that is not (another application's SQLite file, one with a foreign
table or a table of our name defined otherwise, one missing a table) is refused before
anything is written to it. Read-only opening uses SQLite's ``mode=ro``: a command that
only reads works on a file it may not write, and never creates, migrates or changes one.

The path must be a regular file (or missing, for a command that creates one): a named
pipe, a device or a folder is named as such and never opened (SQLite would wait on a
pipe for ever and take ``/dev/null`` for an empty database); so must the files SQLite
keeps beside it (``-journal``, ``-wal``, ``-shm``). A hot journal (a writer killed in
the middle of a transaction) is named for what it is to a command that only reads; any
command that writes rolls it back on opening, as SQLite does.
"""

from __future__ import annotations

import sqlite3
import stat
from pathlib import Path
from urllib.parse import quote

from workcell.errors import UserError, clip
from workcell.reading import kind_of, regular_file

__all__ = ["DatabaseError", "Cursor", "check_database_path", "connect", "check_schema", "statements", "MAKE_ONE",
           "JOURNAL_SUFFIX", "interrupted_write"]

BUSY_TIMEOUT_S = 30.0  # how long a write waits for another process's transaction to end
JOURNAL_SUFFIX = "-journal"  # SQLite's rollback journal beside the database (journal_mode DELETE)
MAKE_ONE = "record demos with 'lfd demo record --db {path} --count 9 --seed 0' (or 'lfd run --db {path}')"


class DatabaseError(UserError):
    """The database file cannot be used; the message says why and what to do."""


def check_database_path(path: Path, read_only: bool) -> None:
    """Refuse a path that cannot hold a robot database: a folder, a named pipe, a device
    (told apart by its mode: a pipe is never opened, which would wait for a writer
    forever), a missing folder, a missing file for a command that only reads."""
    shown = clip(path, 200)
    if path.is_dir():
        raise DatabaseError(f"{shown}: is a folder; give the database file, e.g. --db {clip(path / 'lfd.db', 200)}")
    parent = path.parent
    if not parent.exists():
        raise DatabaseError(f"{shown}: the folder {clip(parent, 200)} does not exist; create it or give "
                            f"another --db")
    if not parent.is_dir():
        raise DatabaseError(f"{shown}: {clip(parent, 200)} is a file, not a folder; give another --db")
    if path.exists() or path.is_symlink():
        regular_file(path, what="robot database file (--db)", error=DatabaseError)
    elif read_only:
        raise DatabaseError(f"{shown}: no robot database there; {MAKE_ONE.format(path=shown)}, or give --db")
    _check_companions(path)


def _check_companions(path: Path) -> None:
    """SQLite opens the files it keeps beside a database (its rollback journal, its
    write-ahead log and shared memory) by their names: one that is a named pipe would
    block it for ever, a folder fail with a message about transactions."""
    for suffix in (JOURNAL_SUFFIX, "-wal", "-shm"):
        companion = path.with_name(path.name + suffix)
        if companion.is_symlink() or companion.exists():
            try:
                mode = companion.stat().st_mode
            except OSError:
                mode = companion.lstat().st_mode
            if not stat.S_ISREG(mode):
                what = "rollback journal" if suffix == JOURNAL_SUFFIX else f"{suffix[1:]} file"
                raise DatabaseError(f"{clip(companion, 200)}: is {kind_of(mode)}, where SQLite keeps the "
                                    f"database's {what}: not one SQLite wrote; move it away and run the command "
                                    f"again (lfd changes nothing there)")


def connect(path: Path, read_only: bool) -> sqlite3.Connection:
    """A connection in autocommit mode (lfd opens its own transactions)."""
    try:
        if read_only:
            uri = f"file:{quote(str(path.absolute()))}?mode=ro"
            connection = sqlite3.connect(uri, uri=True, isolation_level=None, timeout=BUSY_TIMEOUT_S)
        else:
            connection = sqlite3.connect(path, isolation_level=None, timeout=BUSY_TIMEOUT_S)
        connection.execute("PRAGMA foreign_keys = ON")
    except sqlite3.Error as err:
        raise DatabaseError(f"{clip(path, 200)}: cannot open it ({err}); give another --db") from err
    return connection


def _normalised(sql: str | None) -> str | None:
    return None if sql is None else " ".join(sql.replace("(", " ( ").replace(")", " ) ").replace(",", " , ").split())


def _schema(connection: sqlite3.Connection) -> dict:
    """(type, name) -> normalised SQL of every table, index, view and trigger but SQLite's own."""
    rows = connection.execute("SELECT type, name, sql FROM sqlite_master WHERE name NOT LIKE 'sqlite_%'")
    return {(kind, name): _normalised(sql) for kind, name, sql in rows}


def _expected_schema(migrations: list, version: int) -> dict:
    """The schema the first ``version`` migrations make, built in memory."""
    memory = sqlite3.connect(":memory:")
    try:
        for script in migrations[:version]:
            for statement in statements(script):
                memory.execute(statement)
        return _schema(memory)
    finally:
        memory.close()


def _difference(actual: dict, expected: dict) -> str | None:
    """What makes ``actual`` another schema than ``expected``, or None."""
    for kind, name in sorted(set(actual) - set(expected)):
        return f"holds the {kind} '{clip(name)}', which lfd does not make"
    for kind, name in sorted(set(expected) - set(actual)):
        return f"has no {kind} '{name}'"
    for key in sorted(expected):
        if actual[key] != expected[key]:
            return f"its {key[0]} '{key[1]}' is not defined as lfd defines it"
    return None


def check_schema(connection: sqlite3.Connection, path: Path, migrations: list) -> int:
    """The file's schema version, once the file is known to be a robot database of it.

    Raises
    ------
    DatabaseError
        Not an SQLite file, another application's file, a schema of ours with a table
        missing or changed, or a version newer than this lfd's.
    """
    shown = clip(path, 200)
    try:
        connection.execute("BEGIN")  # one snapshot: another process may be migrating the file
        try:
            version = connection.execute("PRAGMA user_version").fetchone()[0]
            actual = _schema(connection)
        finally:
            connection.execute("ROLLBACK")
    except sqlite3.DatabaseError as err:
        if getattr(err, "sqlite_errorname", "") == "SQLITE_READONLY_ROLLBACK":
            raise DatabaseError(interrupted_write(path)) from err
        raise DatabaseError(f"{shown}: not a robot database ({err}); give another --db") from err
    newest = len(migrations)
    if version > newest:
        if set(_expected_schema(migrations, newest)) <= set(actual):
            raise DatabaseError(f"{shown}: schema version {version} is newer than this lfd knows ({newest}); "
                                f"upgrade lfd to use it")
        raise DatabaseError(f"{shown}: not a robot database (its schema version {version} is another "
                            f"application's); give another --db")
    if version == 0 and actual:
        raise DatabaseError(f"{shown}: not a robot database (it holds another application's tables, e.g. "
                            f"{clip(sorted(actual)[0][1])}); give another --db")
    problem = _difference(actual, _expected_schema(migrations, version))
    if problem is not None:
        raise DatabaseError(f"{shown}: not a robot database of schema version {version}: it {problem}; "
                            f"give another --db (lfd changes nothing in it)")
    return version


def interrupted_write(path: Path) -> str:
    """What to tell a command that only reads a database with a hot journal beside it."""
    shown = clip(path, 200)
    return (f"{shown}: a write to it was interrupted (a process was killed in the middle of one: "
            f"{clip(path.name + JOURNAL_SUFFIX, 80)} beside it holds what that write changed), and a command "
            f"that only reads cannot undo it. Any lfd command that writes to this database (lfd demo import, "
            f"record, enable, disable, delete, lfd learn) rolls the interrupted write back first, as SQLite "
            f"does, leaving the database as it was before that write; then 'lfd demo list --db {shown}' reads "
            f"it again. Keep the {JOURNAL_SUFFIX} file until then: without it the database is damaged")


class Cursor:
    """A cursor that can run a multi-statement script inside the open transaction.

    (``sqlite3.Cursor.executescript`` commits first, which would break atomicity.)
    """

    def __init__(self, cursor: sqlite3.Cursor):
        self._cursor = cursor

    def execute(self, sql: str, parameters=()):
        return self._cursor.execute(sql, parameters)

    def executescript_in_transaction(self, script: str) -> None:
        for statement in statements(script):
            self._cursor.execute(statement)

    @property
    def lastrowid(self) -> int:
        rowid = self._cursor.lastrowid
        assert rowid is not None, "read after an insert"
        return rowid


def statements(script: str) -> list[str]:
    """Split a schema script into statements (none of ours has ';' inside a string)."""
    lines = [line.split("--")[0] for line in script.splitlines()]
    return [s.strip() for s in "\n".join(lines).split(";") if s.strip()]
