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

from lfd.demo import COLUMNS, Demo
from workcell.errors import UserError
from workcell.objects import SceneObject

__all__ = ["RobotDatabase", "DatabaseError", "DemoInfo", "SequenceInfo", "Feedback", "default_database_path", "MIGRATIONS",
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


class DatabaseError(UserError):
    """The database file cannot be used; the message says why and what to do."""


@dataclass(frozen=True)
class DemoInfo:
    id: int
    teacher: str
    seed: int | None
    origin: str
    n_samples: int
    duration_s: float
    created: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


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

    id: int
    source: str
    created: str
    order: list
    feedback: list

    def to_dict(self) -> dict:
        return {"id": self.id, "source": self.source, "created": self.created,
                "order": list(self.order), "feedback": [f.to_dict() for f in self.feedback]}


def default_database_path() -> Path:
    return Path(os.environ.get("LFD_DB", "lfd.db"))


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class RobotDatabase:
    """An open robot database; creates and migrates the file as needed."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._connection = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
            self._connection.execute("PRAGMA foreign_keys = ON")
            version = self._connection.execute("PRAGMA user_version").fetchone()[0]
        except sqlite3.DatabaseError as err:
            raise DatabaseError(f"{self.path}: not a robot database ({err}); give another --db path") from err
        if version > len(MIGRATIONS):
            raise DatabaseError(
                f"{self.path}: schema version {version} is newer than this lfd knows "
                f"({len(MIGRATIONS)}); upgrade lfd to use it")
        for target in range(version + 1, len(MIGRATIONS) + 1):
            with self.transaction() as cursor:
                cursor.executescript_in_transaction(MIGRATIONS[target - 1])
                cursor.execute(f"PRAGMA user_version = {target}")

    @property
    def schema_version(self) -> int:
        return self._connection.execute("PRAGMA user_version").fetchone()[0]

    def close(self) -> None:
        self._connection.close()

    def __enter__(self) -> "RobotDatabase":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def transaction(self):
        """All statements inside commit together, or none does."""
        cursor = _Cursor(self._connection.cursor())
        cursor.execute("BEGIN IMMEDIATE")
        try:
            yield cursor
        except BaseException:
            self._connection.rollback()
            raise
        else:
            cursor.execute("COMMIT")

    # -- demos ----------------------------------------------------------------------
    def add_demo(self, demo: Demo, source: str, origin: str = "simulated") -> int:
        """Store a demo and the scene at its start; returns the demo's id."""
        samples = np.ascontiguousarray(demo.samples, dtype="<f8")
        if samples.ndim != 2 or samples.shape[1] != len(COLUMNS):
            raise ValueError(f"demo samples must have shape (n, {len(COLUMNS)}), got {samples.shape}")
        with self.transaction() as cursor:
            cursor.execute(
                "INSERT INTO scenes (created, source, objects) VALUES (?, ?, ?)",
                (_now(), source, json.dumps([o.to_dict() for o in demo.objects])))
            scene_id = cursor.lastrowid
            cursor.execute(
                "INSERT INTO demos (scene_id, created, origin, teacher, seed, rate_hz, n_samples,"
                " duration_s, columns, samples, meta) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (scene_id, _now(), origin, demo.teacher, demo.seed, demo.rate_hz, len(samples),
                 demo.duration, json.dumps(COLUMNS), samples.tobytes(), json.dumps(demo.meta)))
            return cursor.lastrowid

    def demos(self) -> list[DemoInfo]:
        rows = self._connection.execute(
            "SELECT id, teacher, seed, origin, n_samples, duration_s, created FROM demos ORDER BY id")
        return [DemoInfo(*row) for row in rows]

    def demo(self, demo_id: int) -> Demo:
        row = self._connection.execute(
            "SELECT d.teacher, d.seed, d.rate_hz, d.n_samples, d.columns, d.samples, d.meta, s.objects"
            " FROM demos d JOIN scenes s ON s.id = d.scene_id WHERE d.id = ?", (demo_id,)).fetchone()
        if row is None:
            known = ", ".join(str(d.id) for d in self.demos()) or "none"
            raise DatabaseError(f"{self.path}: no demo {demo_id} (demos: {known})")
        teacher, seed, rate, n, columns, blob, meta, objects = row
        if json.loads(columns) != COLUMNS:
            raise DatabaseError(f"{self.path}: demo {demo_id} has columns this lfd does not know")
        samples = np.frombuffer(blob, dtype="<f8").reshape(n, len(COLUMNS)).copy()
        return Demo(teacher=teacher, seed=seed, rate_hz=rate, samples=samples,
                    objects=[SceneObject.from_dict(o) for o in json.loads(objects)],
                    meta=json.loads(meta))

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
        rows = self._connection.execute(
            "SELECT id, source, created, subtask_order FROM sequences WHERE task = ? ORDER BY id",
            (json.dumps(task),)).fetchall()
        out = []
        for sequence_id, source, created, order in rows:
            feedback = [Feedback(*row) for row in self._connection.execute(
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
        """The newest stored model as its JSON records, or None."""
        row = self._connection.execute(
            "SELECT id, created, demo_ids, parameters, task, subtasks FROM models ORDER BY id DESC LIMIT 1").fetchone()
        if row is None:
            return None
        model_id, created, demo_ids, parameters, task, subtasks = row
        return {"id": model_id, "created": created, "demo_ids": json.loads(demo_ids),
                "parameters": json.loads(parameters), "task": json.loads(task),
                "subtasks": json.loads(subtasks)}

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
        rows = self._connection.execute(
            "SELECT id, created, updated, scenario, out_dir, stage, model_id, sequence_id, executed, summary"
            " FROM runs ORDER BY id").fetchall()
        keys = ("id", "created", "updated", "scenario", "out_dir", "stage", "model_id", "sequence_id",
                "executed", "summary")
        out = [dict(zip(keys, row)) for row in rows]
        for run in out:
            run["executed"], run["summary"] = json.loads(run["executed"]), json.loads(run["summary"])
        return out

    def count(self, table: str) -> int:
        if table not in ("scenes", "demos", "sequences", "feedback", "models", "runs"):
            raise ValueError(table)
        return self._connection.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]


class _Cursor:
    """A cursor that can run a multi-statement script inside the open transaction.

    (``sqlite3.Cursor.executescript`` commits first, which would break atomicity.)
    """

    def __init__(self, cursor: sqlite3.Cursor):
        self._cursor = cursor

    def execute(self, sql: str, parameters=()):
        return self._cursor.execute(sql, parameters)

    def executescript_in_transaction(self, script: str) -> None:
        for statement in _statements(script):
            self._cursor.execute(statement)

    @property
    def lastrowid(self) -> int:
        return self._cursor.lastrowid


def _statements(script: str) -> list[str]:
    """Split a schema script into statements (none of ours has ';' inside a string)."""
    lines = [line.split("--")[0] for line in script.splitlines()]
    return [s.strip() for s in "\n".join(lines).split(";") if s.strip()]
