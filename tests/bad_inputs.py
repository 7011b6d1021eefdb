"""What the bad-input tests share: the valid files the bad ones are made from, running
the ``lfd`` command in-process, and a database's state to compare before and after."""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import sqlite3
from pathlib import Path

from workcell.scenario import DEFAULT_SCENARIO

CATALOGUE = DEFAULT_SCENARIO.parent.parent / "assembly" / "assembly.yaml"
SHRINK = 10  # keep every 10th sample of the exported demo: a valid demo ten times shorter


def source_database(request) -> Path:
    """A robot database with the nine demos and what ``lfd run`` stored (a model, a run):
    LFD_TEST_DEMOS's file, else the first run's."""
    if os.environ.get("LFD_TEST_DEMOS"):
        return Path(os.environ["LFD_TEST_DEMOS"])
    folder, run = request.getfixturevalue("first_run")
    assert run.returncode in (0, 1), run.stderr[-3000:]
    return folder / "lfd.db"


def copy_database(source: Path, target: Path) -> Path:
    shutil.copy(source, target)
    return target


def state(path: Path, exact: bool = False):
    """What must not change: the row counts of every table, the integrity check, the
    schema (version and definitions); ``exact``: the file's bytes too (a rolled-back
    transaction may leave other bytes in free pages: the same database, other bytes).
    Of a file that is no SQLite database, its bytes."""
    if not path.is_file():
        return ("absent" if not path.exists() else "folder",)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    connection = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        schema = connection.execute("SELECT type, name, sql FROM sqlite_master ORDER BY name").fetchall()
        tables = [name for kind, name, _ in schema if kind == "table"]
        counts = {t: connection.execute(f'SELECT COUNT(*) FROM "{t}"').fetchone()[0] for t in tables}
        check = connection.execute("PRAGMA integrity_check").fetchone()[0]
        version = connection.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError:
        return (digest,)
    finally:
        connection.close()
    return counts, check, version, schema, digest if exact else None


def run_lfd(argv: list, capsys) -> tuple:
    """(exit status, stdout, stderr) of ``lfd argv`` run in this process."""
    from lfd.cli import main

    try:
        status = main([str(a) for a in argv])
    except SystemExit as exit_:  # argparse refuses an option with status 2
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


def tree_state(folder: Path, ignore=()) -> dict:
    """Everything under ``folder`` as a user would compare it before and after: each
    entry's kind and, for a file, its bytes' digest and inode (a file copied back in
    place of the original is a change); a symbolic link's target (a link replaced by a
    copy of what it points to is a change). Names in ``ignore`` (relative paths, and
    what lies under them) are left out: the files lfd owns there."""
    folder = Path(folder)
    found = {}
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            path = Path(root) / name
            relative = path.relative_to(folder).as_posix()
            if any(relative == i or relative.startswith(i.rstrip("/") + "/") for i in ignore):
                continue
            if path.is_symlink():
                found[relative] = ("link", os.readlink(path))
            elif path.is_dir():
                found[relative] = ("folder",)
            elif path.is_file():
                info = path.stat()
                found[relative] = ("file", hashlib.sha256(path.read_bytes()).hexdigest(), info.st_ino)
            else:
                found[relative] = ("other", path.lstat().st_mode)
    return found


def assert_clean_refusal(status: int, err: str, *words: str) -> None:
    """A refusal as a user reads it: exit status 2, lfd's message with ``words`` in it,
    no traceback."""
    assert status == 2, err[-2000:]
    assert "Traceback" not in err, err[-2000:]
    for word in words:
        assert word in err, (word, err[-2000:])


# -- demo files -------------------------------------------------------------------------------

def shrunk(text: str, every: int = SHRINK) -> str:
    """A valid demo of every ``every``-th sample of ``text`` (rate and end line to match)."""
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    rows = lines[header + 1:-1][::every]
    head = [line if not line.startswith("# rate_hz:") else f"# rate_hz: {125.0 / every!r}"
            for line in lines[:header + 1]]
    return "\n".join(head + rows + [f"# end: {len(rows)} samples"]) + "\n"


class DemoText:
    """A demo file's lines, edited: header values, sample values, columns."""

    def __init__(self, text: str):
        self.lines = text.splitlines()
        self.header_end = next(i for i, line in enumerate(self.lines) if line.startswith("t,"))
        self.columns = self.lines[self.header_end].split(",")

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"

    def header(self, key: str):
        line = next(line for line in self.lines if line.startswith(f"# {key}: "))
        return json.loads(line.split(": ", 1)[1])

    def set_header(self, key: str, raw: str) -> "DemoText":
        self.lines = [f"# {key}: {raw}" if line.startswith(f"# {key}: ") else line for line in self.lines]
        return self

    def drop_header(self, key: str) -> "DemoText":
        self.lines = [line for line in self.lines if not line.startswith(f"# {key}: ")]
        self.header_end -= 1
        return self

    def insert(self, index: int, line: str) -> "DemoText":
        self.lines.insert(index, line)
        if index <= self.header_end:
            self.header_end += 1
        return self

    def set_objects(self, objects) -> "DemoText":
        return self.set_header("objects", json.dumps(objects))

    def set_value(self, row: int, column: str, value: str) -> "DemoText":
        k = self.header_end + 1 + row
        values = self.lines[k].split(",")
        values[self.columns.index(column)] = value
        self.lines[k] = ",".join(values)
        return self

    def value(self, row: int, column: str) -> float:
        return float(self.lines[self.header_end + 1 + row].split(",")[self.columns.index(column)])

    def rows(self) -> int:
        return len(self.lines) - self.header_end - 2

    def map_column(self, column: str, change) -> "DemoText":
        for row in range(self.rows()):
            self.set_value(row, column, change(row, self.value(row, column)))
        return self

    def drop_column(self, column: str) -> "DemoText":
        k = self.columns.index(column)
        for i in range(self.header_end, len(self.lines) - 1):
            self.lines[i] = ",".join(v for j, v in enumerate(self.lines[i].split(",")) if j != k)
        self.columns.pop(k)
        return self

    def rotate_tcp(self, row: int, arm: str, degrees: float) -> "DemoText":
        """Turn one sample's recorded TCP orientation about its z axis (still a unit quaternion)."""
        x, y, z, w = (self.value(row, f"{arm}_q{c}") for c in "xyzw")
        half = math.radians(degrees) / 2
        c, s = math.cos(half), math.sin(half)  # q * (0, 0, s, c)
        turned = (x * c + y * s, y * c - x * s, z * c + w * s, w * c - z * s)
        for name, value in zip("xyzw", turned):
            self.set_value(row, f"{arm}_q{name}", repr(value))
        return self


def object_list(demo: DemoText, change) -> list:
    """The header's objects, ``change(objects)`` applied (it edits the list in place)."""
    objects = demo.header("objects")
    change(objects)
    return objects
