"""The robot database: one SQLite file holding scenes, demos, sequences, the
collaborator's feedback and the learned models.

The schema is versioned (SQLite's ``user_version``); :data:`MIGRATIONS` lists the steps
from an empty file to the current version, each applied in its own transaction. Every
write is one transaction: a failure (or a killed process) in the middle leaves the file
as it was before. The default file is ``lfd.db`` in the current directory, or the path in
the ``LFD_DB`` environment variable.
"""

from __future__ import annotations

import json
import os
import sqlite3
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from lfd.database_files import MAKE_ONE, Cursor, DatabaseError, check_database_path, check_schema, connect
from lfd.demo import COLUMNS, Demo, DemoFileError, content_digest, demo_digest
from lfd.demo_checks import check_stored_demo, stored_objects

__all__ = ["RobotDatabase", "DatabaseError", "DuplicateDemoError", "MAKE_ONE", "DemoInfo", "SequenceInfo", "Feedback", "default_database_path", "MIGRATIONS",
           "RUN_STAGES", "UNFINISHED_RUN_STAGES"]

# Each entry brings the schema from version i to i + 1.
MIGRATIONS = [
    """
    CREATE TABLE scenes (
        id INTEGER PRIMARY KEY,
        created TEXT NOT NULL,
        source TEXT NOT NULL,            -- scenario file, or where the objects came from
        objects TEXT NOT NULL            -- JSON list of SceneObject records
    );
    CREATE TABLE demos (
        id INTEGER PRIMARY KEY,
        scene_id INTEGER NOT NULL REFERENCES scenes(id),
        created TEXT NOT NULL,
        origin TEXT NOT NULL,            -- 'simulated' or 'imported'
        teacher TEXT NOT NULL,
        seed INTEGER,                    -- NULL for demos recorded on a real robot
        rate_hz REAL NOT NULL,
        n_samples INTEGER NOT NULL,
        duration_s REAL NOT NULL,
        columns TEXT NOT NULL,           -- JSON list of column names of samples
        samples BLOB NOT NULL,           -- float64, row-major, n_samples x len(columns)
        meta TEXT NOT NULL               -- JSON: the teacher's script, placement errors, ...
    );
    CREATE INDEX demos_by_teacher ON demos(teacher);
    """,
    """
    CREATE TABLE sequences (
        id INTEGER PRIMARY KEY,
        created TEXT NOT NULL,
        source TEXT NOT NULL,            -- 'learned' or 'suggested'
        task TEXT NOT NULL,              -- JSON: sorted [key, pick, place] of the task's subtasks
        subtask_order TEXT NOT NULL,     -- JSON list of subtask keys
        UNIQUE (task, subtask_order)
    );
    CREATE TABLE feedback (
        id INTEGER PRIMARY KEY,
        sequence_id INTEGER NOT NULL REFERENCES sequences(id),
        created TEXT NOT NULL,
        positive INTEGER NOT NULL CHECK (positive IN (0, 1)),
        comment TEXT NOT NULL
    );
    CREATE INDEX feedback_by_sequence ON feedback(sequence_id);
    """,
    """
    CREATE TABLE models (
        id INTEGER PRIMARY KEY,
        created TEXT NOT NULL,
        demo_ids TEXT NOT NULL,          -- JSON list: the demos the task was learned from
        parameters TEXT NOT NULL,        -- JSON: lfd.learning.LearningParameters
        task TEXT NOT NULL,              -- JSON: the learned task (lfd.task.Task.to_dict)
        subtasks TEXT NOT NULL           -- JSON list of lfd.learning.SubtaskModel.to_dict
    );
    """,
    """
    CREATE TABLE runs (
        id INTEGER PRIMARY KEY,
        created TEXT NOT NULL,
        updated TEXT NOT NULL,
        scenario TEXT NOT NULL,          -- the working scene
        out_dir TEXT NOT NULL,           -- where the run's reports are
        stage TEXT NOT NULL,             -- see RUN_STAGES
        model_id INTEGER REFERENCES models(id),
        sequence_id INTEGER REFERENCES sequences(id),
        executed TEXT NOT NULL,          -- JSON list of the subtask keys executed so far
        summary TEXT NOT NULL            -- JSON: placements, clearances, times
    );
    """,
    """
    ALTER TABLE demos ADD COLUMN digest TEXT;         -- lfd.demo.demo_digest; NULL: stored by an older lfd
    ALTER TABLE demos ADD COLUMN disabled INTEGER NOT NULL DEFAULT 0;  -- 1: kept, but left out of learning
    ALTER TABLE models ADD COLUMN stale TEXT;         -- why the model no longer stands for its demos, or NULL
    CREATE INDEX demos_by_digest ON demos(digest);
    """,
]

# What a run (``lfd run``) is doing or how it ended. A run found in an unfinished stage
# was interrupted (Ctrl-C, a crash) and is marked ``interrupted`` by the next one.
RUN_STAGES = {
    "planning": "perceiving, adapting, planning and verifying",
    "executing": "executing in the simulator",
    "refused": "verification (or adaptation) refused the plan",
    "declined": "the collaborator did not let the plan run",
    "stopped": "the collaborator stopped the robot between subtasks",
    "executed": "every subtask executed",
    "interrupted": "interrupted before it finished",
}
UNFINISHED_RUN_STAGES = ("planning", "executing")


class DuplicateDemoError(DatabaseError):
    """The demo is stored already (same samples, rate and objects); nothing was added."""

    def __init__(self, message: str, demo_id: int):
        super().__init__(message)
        self.demo_id = demo_id


@dataclass(frozen=True)
class DemoInfo:
    id: int
    teacher: str
    seed: int | None
    origin: str
    n_samples: int
    duration_s: float
    created: str
    enabled: bool = True  # False: kept, but left out of learning (`lfd demo disable`)

    @property
    def state(self) -> str:
        return "enabled" if self.enabled else "disabled"

    def to_dict(self) -> dict:
        return {**self.__dict__, "enabled": bool(self.enabled), "state": self.state}


@dataclass(frozen=True)
class Feedback:
    id: int
    created: str
    positive: bool
    comment: str

    def to_dict(self) -> dict:
        return {"id": self.id, "created": self.created, "positive": bool(self.positive),
                "comment": self.comment}


@dataclass(frozen=True)
class SequenceInfo:
    """A stored order of subtasks and the feedback it got (oldest first)."""

    id: int | None  # None: not stored (the learned order on a database opened read-only)
    source: str
    created: str
    order: list
    feedback: list

    def to_dict(self) -> dict:
        return {"id": self.id, "source": self.source, "created": self.created,
                "order": list(self.order), "feedback": [f.to_dict() for f in self.feedback]}


# What SQLite raises for the file's state (locked, full, read-only, damaged); its other
# errors (a constraint, an API misuse) are lfd's bugs and keep their traceback.
_FILE_ERRORS = (sqlite3.OperationalError, sqlite3.DatabaseError)


class _NotFinite(ValueError):
    pass


def _refuse_constant(name: str):
    raise _NotFinite(name)


def _finite_float(literal: str) -> float:
    value = float(literal)
    if not np.isfinite(value):
        raise _NotFinite(f"{literal[:40]} (beyond a number's range)")
    return value


def _stored_json(text, where: str):
    """A stored JSON record, every number in it finite: a model with NaN or Infinity in
    it (stored by an older lfd, or written by another tool) is refused before any
    computation takes it. The fix is to learn again, which stores a new newest model."""
    advice = "learn again ('lfd learn'), which stores a new model in its place"
    try:
        return json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except _NotFinite as err:
        raise DatabaseError(f"{where}: holds {err} where a number must be finite; {advice}") from None
    except (json.JSONDecodeError, TypeError) as err:
        raise DatabaseError(f"{where}: is not a JSON record ({type(err).__name__}); {advice}") from None


def default_database_path() -> Path:
    return Path(os.environ.get("LFD_DB", "lfd.db"))


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class RobotDatabase:
    """An open robot database.

    Parameters
    ----------
    path : path of the SQLite file
    read_only : bool
        Open with SQLite's ``mode=ro``: the file must exist and is never written (nor
        migrated: an older schema is read as it is). Otherwise a missing file is created
        and an older schema migrated, each step in its own transaction.

    Raises
    ------
    DatabaseError
        The path is a folder or in a missing folder; a read-only open of a missing file;
        the file is not a robot database (see :mod:`lfd.database_files`), or newer.
    """

    def __init__(self, path: str | Path, read_only: bool = False):
        self.path = Path(path)
        self.read_only = read_only
        check_database_path(self.path, read_only)
        self._connection = connect(self.path, read_only)
        try:
            self._version = check_schema(self._connection, self.path, MIGRATIONS)
            if not read_only:
                self._migrate()
        except BaseException:
            self._connection.close()
            raise

    def _migrate(self) -> None:
        for target in range(self._version + 1, len(MIGRATIONS) + 1):
            with self.transaction() as cursor:
                # Another process may have migrated since the check: each step once.
                if cursor.execute("PRAGMA user_version").fetchone()[0] < target:
                    cursor.executescript_in_transaction(MIGRATIONS[target - 1])
                    cursor.execute(f"PRAGMA user_version = {target}")
            self._version = target

    @property
    def schema_version(self) -> int:
        return self._read("PRAGMA user_version")[0][0]

    def close(self) -> None:
        self._connection.close()

    def __enter__(self) -> "RobotDatabase":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _column(self, name: str, version: int, default: str) -> str:
        """``name`` where the schema has that column (from ``version`` on), else ``default``:
        a read-only open reads an older schema as it is."""
        return name if self._version >= version else default

    def _read(self, sql: str, parameters=()) -> list:
        """The rows of a query; a damaged file is the user's to know, not a traceback."""
        try:
            return self._connection.execute(sql, parameters).fetchall()
        except sqlite3.DatabaseError as err:
            if type(err) not in _FILE_ERRORS:
                raise
            raise DatabaseError(f"{self.path}: cannot read it ({err}); restore it from a copy") from err

    @contextmanager
    def transaction(self):
        """All statements inside commit together, or none does."""
        if self.read_only:
            raise DatabaseError(f"{self.path}: opened read-only; this command cannot change it")
        try:
            cursor = Cursor(self._connection.cursor())
            cursor.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as err:
            raise DatabaseError(f"{self.path}: cannot write to it ({err})") from err
        try:
            yield cursor
            cursor.execute("COMMIT")
        except sqlite3.DatabaseError as err:
            self._connection.rollback()
            if type(err) not in _FILE_ERRORS:
                raise
            raise DatabaseError(f"{self.path}: the change was not stored ({err}); nothing changed") from err
        except BaseException:
            self._connection.rollback()
            raise

    # -- demos ----------------------------------------------------------------------
    def add_demo(self, demo: Demo, source: str, origin: str = "simulated", unique: bool = False) -> int:
        """Store a demo and the scene at its start; returns the demo's id.

        With ``unique``, a demo whose digest (:func:`lfd.demo.demo_digest`) is stored
        already raises :class:`DuplicateDemoError` naming it, and nothing is added.
        """
        samples = np.ascontiguousarray(demo.samples, dtype="<f8")
        if samples.ndim != 2 or samples.shape[1] != len(COLUMNS):
            raise ValueError(f"demo samples must have shape (n, {len(COLUMNS)}), got {samples.shape}")
        digest = demo_digest(demo)
        with self.transaction() as cursor:
            if unique:
                self._refuse_duplicate(cursor, digest)
            cursor.execute(
                "INSERT INTO scenes (created, source, objects) VALUES (?, ?, ?)",
                (_now(), source, json.dumps([o.to_dict() for o in demo.objects])))
            scene_id = cursor.lastrowid
            cursor.execute(
                "INSERT INTO demos (scene_id, created, origin, teacher, seed, rate_hz, n_samples,"
                " duration_s, columns, samples, meta, digest) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (scene_id, _now(), origin, demo.teacher, demo.seed, demo.rate_hz, len(samples),
                 demo.duration, json.dumps(COLUMNS), samples.tobytes(), json.dumps(demo.meta), digest))
            return cursor.lastrowid

    def _refuse_duplicate(self, cursor, digest: str) -> None:
        """Raise DuplicateDemoError when a stored demo has ``digest`` (digests of demos
        stored by an older lfd are filled in first, in the same transaction)."""
        for demo_id, rate, n, blob, objects in cursor.execute(
                "SELECT d.id, d.rate_hz, d.n_samples, d.samples, s.objects FROM demos d"
                " JOIN scenes s ON s.id = d.scene_id WHERE d.digest IS NULL").fetchall():
            try:
                stored = content_digest(blob, rate, json.loads(objects))
            except json.JSONDecodeError:  # a record no file can match
                stored = content_digest(blob + objects.encode(), rate, [])
            cursor.execute("UPDATE demos SET digest = ? WHERE id = ?", (stored, demo_id))
        row = cursor.execute("SELECT id, disabled FROM demos WHERE digest = ? ORDER BY id LIMIT 1",
                             (digest,)).fetchone()
        if row is not None:
            state = f" (disabled: 'lfd demo enable {row[0]}' brings it back)" if row[1] else ""
            raise DuplicateDemoError(f"already demo {row[0]}{state}: the same samples and objects; "
                                     f"nothing added", row[0])

    def demos(self, include_disabled: bool = False) -> list[DemoInfo]:
        """The demos learning uses (every enabled one), oldest first; with
        ``include_disabled``, every stored demo."""
        disabled = self._column("disabled", 5, "0")
        rows = self._read(
            f"SELECT id, teacher, seed, origin, n_samples, duration_s, created, {disabled} = 0 FROM demos"
            + ("" if include_disabled else f" WHERE {disabled} = 0") + " ORDER BY id")
        return [DemoInfo(demo_id, teacher, seed, origin, n_samples, duration_s, created, enabled=bool(enabled))
                for demo_id, teacher, seed, origin, n_samples, duration_s, created, enabled in rows]

    def demo(self, demo_id: int) -> Demo:
        """Demo ``demo_id`` (enabled or not), checked as the demo reader checks a file's
        values: a demo stored broken by an older lfd is named with what to do."""
        rows = self._read(
            "SELECT d.teacher, d.seed, d.rate_hz, d.n_samples, d.columns, d.samples, d.meta, s.objects"
            " FROM demos d JOIN scenes s ON s.id = d.scene_id WHERE d.id = ?", (demo_id,))
        if not rows:
            known = ", ".join(str(d.id) for d in self.demos(include_disabled=True)) or "none"
            raise DatabaseError(f"{self.path}: no demo {demo_id} (demos: {known})")
        teacher, seed, rate, n, columns, blob, meta, objects = rows[0]
        where = f"{self.path}: demo {demo_id}"
        advice = f"; delete it ('lfd demo delete {demo_id}') or leave it out ('lfd demo disable {demo_id}')"
        if json.loads(columns) != COLUMNS:
            raise DatabaseError(f"{where} has columns this lfd does not know{advice}")
        if not isinstance(blob, bytes) or len(blob) != 8 * n * len(COLUMNS):
            raise DatabaseError(f"{where}: its samples are not {n} rows of {len(COLUMNS)} numbers{advice}")
        try:
            demo = Demo(teacher=teacher, seed=seed, rate_hz=rate,
                        samples=np.frombuffer(blob, dtype="<f8").reshape(n, len(COLUMNS)).copy(),
                        objects=stored_objects(objects, where), meta=json.loads(meta))
            check_stored_demo(demo, COLUMNS, where)
        except DemoFileError as err:
            raise DatabaseError(f"{err}{advice}") from err
        return demo

    def delete_demos(self, demo_ids: list) -> list:
        """Delete the demos (and their scenes) in one transaction; every model learned
        from one of them is marked stale. Returns the models marked."""
        demo_ids = sorted(set(demo_ids))
        with self.transaction() as cursor:
            self._known(cursor, demo_ids)
            for demo_id in demo_ids:
                scene_id = cursor.execute("SELECT scene_id FROM demos WHERE id = ?", (demo_id,)).fetchone()[0]
                cursor.execute("DELETE FROM demos WHERE id = ?", (demo_id,))
                if cursor.execute("SELECT 1 FROM demos WHERE scene_id = ?", (scene_id,)).fetchone() is None:
                    cursor.execute("DELETE FROM scenes WHERE id = ?", (scene_id,))
            return self._mark_stale(cursor, demo_ids, "deleted")

    def set_demos_enabled(self, demo_ids: list, enabled: bool) -> list:
        """Enable or disable the demos in one transaction; disabling marks every model
        learned from one of them stale. Returns the models marked."""
        demo_ids = sorted(set(demo_ids))
        with self.transaction() as cursor:
            self._known(cursor, demo_ids)
            cursor.execute(f"UPDATE demos SET disabled = ? WHERE id IN ({', '.join('?' * len(demo_ids))})",
                           (int(not enabled), *demo_ids))
            return [] if enabled else self._mark_stale(cursor, demo_ids, "disabled")

    def _known(self, cursor, demo_ids: list) -> None:
        stored = {row[0] for row in cursor.execute("SELECT id FROM demos")}
        unknown = [i for i in demo_ids if i not in stored]
        if unknown:
            known = ", ".join(map(str, sorted(stored))) or "none"
            raise DatabaseError(f"{self.path}: no demo {unknown[0]} (demos: {known}); nothing changed")

    def _mark_stale(self, cursor, demo_ids: list, what: str) -> list:
        """Mark every current model learned from one of ``demo_ids`` stale; their ids."""
        marked = []
        for model_id, learned_from in cursor.execute(
                "SELECT id, demo_ids FROM models WHERE stale IS NULL").fetchall():
            gone = sorted(set(demo_ids) & set(json.loads(learned_from)))
            if gone:
                reason = f"demo {', '.join(map(str, gone))} {'was' if len(gone) == 1 else 'were'} {what}"
                cursor.execute("UPDATE models SET stale = ? WHERE id = ?", (f"{reason} on {_now()}", model_id))
                marked.append(model_id)
        return marked

    # -- sequences and feedback --------------------------------------------------------
    def add_sequence(self, task: list, order: list, source: str) -> int:
        """Store an order of a task's subtasks (once); returns its id."""
        key = (json.dumps(task), json.dumps(order))
        with self.transaction() as cursor:
            cursor.execute("INSERT OR IGNORE INTO sequences (created, source, task, subtask_order)"
                           " VALUES (?, ?, ?, ?)", (_now(), source, *key))
            return cursor.execute("SELECT id FROM sequences WHERE task = ? AND subtask_order = ?",
                                  key).fetchone()[0]

    def sequences(self, task: list) -> list[SequenceInfo]:
        """The stored orders of ``task``, each with its feedback, oldest first."""
        rows = self._read(
            "SELECT id, source, created, subtask_order FROM sequences WHERE task = ? ORDER BY id",
            (json.dumps(task),))
        out = []
        for sequence_id, source, created, order in rows:
            feedback = [Feedback(*row) for row in self._read(
                "SELECT id, created, positive, comment FROM feedback WHERE sequence_id = ?"
                " ORDER BY id", (sequence_id,))]
            out.append(SequenceInfo(sequence_id, source, created, json.loads(order), feedback))
        return out

    def add_feedback(self, sequence_id: int, positive: bool, comment: str = "") -> int:
        with self.transaction() as cursor:
            if cursor.execute("SELECT 1 FROM sequences WHERE id = ?", (sequence_id,)).fetchone() is None:
                raise DatabaseError(f"{self.path}: no sequence {sequence_id}; `lfd sequence list --all` shows them")
            cursor.execute("INSERT INTO feedback (sequence_id, created, positive, comment) VALUES (?, ?, ?, ?)",
                           (sequence_id, _now(), int(bool(positive)), comment))
            return cursor.lastrowid

    # -- learned models -------------------------------------------------------------------
    def add_model(self, demo_ids: list, parameters: dict, task: dict, subtasks: list) -> int:
        """Store a learned model (JSON records); returns its id."""
        with self.transaction() as cursor:
            cursor.execute("INSERT INTO models (created, demo_ids, parameters, task, subtasks) VALUES (?, ?, ?, ?, ?)",
                           (_now(), json.dumps(demo_ids), json.dumps(parameters), json.dumps(task),
                            json.dumps(subtasks)))
            return cursor.lastrowid

    def latest_model(self) -> dict | None:
        """The newest stored model as its JSON records, or None. ``stale`` says why the
        model no longer stands for its demos (one was deleted or disabled), else None."""
        stale = self._column("stale", 5, "NULL")
        rows = self._read(f"SELECT id, created, demo_ids, parameters, task, subtasks, {stale} FROM models"
                          f" ORDER BY id DESC LIMIT 1")
        if not rows:
            return None
        model_id, created, demo_ids, parameters, task, subtasks, stale = rows[0]
        where = f"{self.path}: model {model_id}"
        return {"id": model_id, "created": created, "demo_ids": _stored_json(demo_ids, f"{where} (demo_ids)"),
                "parameters": _stored_json(parameters, f"{where} (parameters)"),
                "task": _stored_json(task, f"{where} (task)"),
                "subtasks": _stored_json(subtasks, f"{where} (subtasks)"), "stale": stale}

    # -- runs ---------------------------------------------------------------------------
    def start_run(self, scenario: str, out_dir: str, model_id: int | None) -> int:
        with self.transaction() as cursor:
            cursor.execute("INSERT INTO runs (created, updated, scenario, out_dir, stage, model_id, executed, summary)"
                           " VALUES (?, ?, ?, ?, 'planning', ?, '[]', '{}')",
                           (_now(), _now(), scenario, str(out_dir), model_id))
            return cursor.lastrowid

    def update_run(self, run_id: int, stage: str | None = None, sequence_id: int | None = None,
                   executed: list | None = None, summary: dict | None = None) -> None:
        """Change what is given of run ``run_id``, all in one transaction."""
        if stage is not None and stage not in RUN_STAGES:
            raise ValueError(f"run stage {stage!r}: one of {', '.join(RUN_STAGES)}")
        changes = {"stage": stage, "sequence_id": sequence_id,
                   "executed": None if executed is None else json.dumps(list(executed)),
                   "summary": None if summary is None else json.dumps(summary)}
        changes = {k: v for k, v in changes.items() if v is not None}
        with self.transaction() as cursor:
            cursor.execute(f"UPDATE runs SET updated = ?{''.join(f', {k} = ?' for k in changes)} WHERE id = ?",
                           (_now(), *changes.values(), run_id))

    def runs(self) -> list[dict]:
        """Every run, oldest first, as dicts (executed and summary decoded)."""
        rows = self._read(
            "SELECT id, created, updated, scenario, out_dir, stage, model_id, sequence_id, executed, summary"
            " FROM runs ORDER BY id")
        keys = ("id", "created", "updated", "scenario", "out_dir", "stage", "model_id", "sequence_id",
                "executed", "summary")
        out = [dict(zip(keys, row)) for row in rows]
        for run in out:
            run["executed"], run["summary"] = json.loads(run["executed"]), json.loads(run["summary"])
        return out

    def count(self, table: str) -> int:
        if table not in ("scenes", "demos", "sequences", "feedback", "models", "runs"):
            raise ValueError(table)
        return self._read(f"SELECT COUNT(*) FROM {table}")[0][0]
