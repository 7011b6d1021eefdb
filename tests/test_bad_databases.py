"""The bad-input corpus, continued: database files, command-line options, interruptions
and the GMM API; and what becomes of a bad demo stored by an older lfd.

Each command case runs ``lfd`` in this process and must end with exit status 2 (130 for
an interruption), a message naming the problem, no traceback, and the database (or the
foreign file) as it was.
"""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest

from tests.bad_inputs import copy_database, run_lfd, source_database, state


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("bad_databases")


@pytest.fixture(scope="module")
def old_database(request, folder):
    """The nine demos' database as the previous schema version (4) holds them: the source
    itself when it is that old, else its rows in a file made by the first four migrations."""
    from lfd.database import MIGRATIONS
    from lfd.database_files import statements

    source = source_database(request)
    with sqlite3.connect(source) as connection:
        version = connection.execute("PRAGMA user_version").fetchone()[0]
    if version == 4:
        return copy_database(source, folder / "old.db")
    path = folder / "old.db"
    connection = sqlite3.connect(path)
    for step in MIGRATIONS[:4]:
        for statement in statements(step):  # as lfd's migrations run them
            connection.execute(statement)
    connection.execute("PRAGMA user_version = 4")
    connection.execute("ATTACH DATABASE ? AS source", (str(source),))
    tables = [r[0] for r in connection.execute("SELECT name FROM main.sqlite_master WHERE type = 'table' "
                                               "AND name NOT LIKE 'sqlite_%'")]
    for table in tables:
        columns = ", ".join(r[1] for r in connection.execute(f"PRAGMA main.table_info({table})"))
        connection.execute(f"INSERT INTO main.{table} ({columns}) SELECT {columns} FROM source.{table}")
    connection.commit()
    connection.execute("DETACH DATABASE source")
    connection.close()
    assert sqlite3.connect(path).execute("SELECT COUNT(*) FROM demos").fetchone()[0] == 9
    return path


@pytest.fixture(scope="module")
def database(old_database, folder):
    from lfd.database import RobotDatabase

    path = copy_database(old_database, folder / "robot.db")
    RobotDatabase(path).close()
    return path


def refused(argv, capsys, path, *fragments, status=2, exact=False):
    before = state(path, exact)
    code, out, err = run_lfd(argv, capsys)
    assert code == status, f"status {code}: {err or out}"
    assert "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, err
    assert state(path, exact) == before
    return err


# -- database files ---------------------------------------------------------------------------

def _sqlite(path, *statements, version=0):
    connection = sqlite3.connect(path)
    for statement in statements:
        connection.execute(statement)
    connection.execute(f"PRAGMA user_version = {version}")
    connection.commit()
    connection.close()
    return path


def _ours(database, path, *statements, version=None):
    copy_database(database, path)
    connection = sqlite3.connect(path)
    for statement in statements:
        connection.execute(statement)
    if version is not None:
        connection.execute(f"PRAGMA user_version = {version}")
    connection.commit()
    connection.close()
    return path


FOREIGN = {
    "not SQLite": (lambda db, p: p.write_bytes(b"this is not sqlite" * 100) or p, "not a robot database"),
    "another application's tables": (lambda db, p: _sqlite(p, "CREATE TABLE users (name TEXT)"),
                                      "another application's tables"),
    "another application's version": (lambda db, p: _sqlite(p, "CREATE TABLE users (name TEXT)", version=12345),
                                      "its schema version 12345 is another application's"),
    "a foreign table among ours": (lambda db, p: _ours(db, p, "CREATE TABLE notes (text TEXT)"),
                                   "holds the table 'notes'"),
    "a foreign index among ours": (lambda db, p: _ours(db, p, "CREATE INDEX by_origin ON demos(origin)"),
                                   "holds the index 'by_origin'"),
    "a table of ours missing": (lambda db, p: _ours(db, p, "DROP TABLE runs"), "has no table 'runs'"),
    "a table of ours defined otherwise": (lambda db, p: _ours(db, p, "DROP TABLE runs",
                                                              "CREATE TABLE runs (id INTEGER PRIMARY KEY, note TEXT)"),
                                          "its table 'runs' is not defined as lfd defines it"),
    "a newer schema": (lambda db, p: _ours(db, p, version=99), "newer than this lfd knows"),
    "cut in half": (lambda db, p: p.write_bytes(db.read_bytes()[: db.stat().st_size // 2]) or p,
                    "malformed"),
}
FOREIGN_COMMANDS = {
    "demo list": ["demo", "list"],
    "demo import": ["demo", "import", "{demo}"],
    "demo delete": ["demo", "delete", "3"],
    "model show": ["model", "show"],
}


@pytest.fixture(scope="module")
def demo_file(database, folder):
    from lfd.database import RobotDatabase
    from lfd.demo import write_demo_file

    with RobotDatabase(database, read_only=True) as db:
        demo = db.demo(1)
    demo.samples = demo.samples[::10]
    demo.rate_hz = 12.5
    return write_demo_file(demo, folder / "demo.csv")


@pytest.mark.parametrize("command", list(FOREIGN_COMMANDS))
@pytest.mark.parametrize("case", list(FOREIGN))
def test_a_file_that_is_not_our_database_is_refused_untouched(case, command, database, demo_file, folder, capsys):
    make, fragment = FOREIGN[case]
    path = folder / "foreign.db"
    path.unlink(missing_ok=True)
    make(database, path)
    argv = [a.format(demo=demo_file) for a in FOREIGN_COMMANDS[command]] + ["--db", path]
    refused(argv, capsys, path, str(path), fragment, exact=True)


READ_ONLY = {"demo list": ["demo", "list"], "demo export": ["demo", "export", "1", "{out}"],
             "task show": ["task", "show"], "model show": ["model", "show"], "sequence list": ["sequence", "list"]}
NEEDS_ONE = {**READ_ONLY, "learn": ["learn"], "plan": ["plan", "--out", "{out}.plan"],
             "sequence suggest": ["sequence", "suggest", "black_part"], "demo delete": ["demo", "delete", "1"],
             "demo disable": ["demo", "disable", "1"]}


@pytest.mark.parametrize("command", list(NEEDS_ONE))
def test_a_missing_database_is_named_and_not_made(command, folder, capsys):
    path = folder / "none.db"
    argv = [a.format(out=folder / "out.csv") for a in NEEDS_ONE[command]] + ["--db", path]
    refused(argv, capsys, path, f"{path}: no robot database there", "lfd demo record --db")
    assert not path.exists()


@pytest.mark.parametrize("case", ["a folder", "in a missing folder", "under a file"])
@pytest.mark.parametrize("command", ["demo list", "demo import"])
def test_a_database_path_that_cannot_be_one(case, command, folder, demo_file, capsys):
    path = {"a folder": folder, "in a missing folder": folder / "nowhere" / "lfd.db",
            "under a file": demo_file / "lfd.db"}[case]
    fragment = {"a folder": "is a folder", "in a missing folder": "does not exist",
                "under a file": "is a file, not a folder"}[case]
    argv = (["demo", "list"] if command == "demo list" else ["demo", "import", demo_file]) + ["--db", path]
    refused(argv, capsys, path, fragment)


@pytest.mark.parametrize("command", list(READ_ONLY))
def test_read_only_commands_work_on_an_old_database_and_leave_it_as_it_was(command, old_database, folder, capsys):
    """A read-only open: no migration, no journal, the same bytes after."""
    before = state(old_database, exact=True)
    argv = [a.format(out=folder / "export.csv") for a in READ_ONLY[command]] + ["--db", old_database]
    code, out, err = run_lfd(argv, capsys)
    assert code == 0, err
    assert state(old_database, exact=True) == before and before[2] == 4


# -- stored data and ids ----------------------------------------------------------------------

@pytest.mark.parametrize("argv, fragment", [
    (["demo", "export", "99", "x.csv"], "no demo 99 (demos: 1, 2"),
    (["demo", "delete", "3", "99"], "no demo 99"),
    (["demo", "disable", "99"], "no demo 99"),
    (["demo", "enable", "99"], "no demo 99"),
    (["sequence", "feedback", "99", "--positive"], "sequence 99"),
    (["sequence", "suggest", "screw" * 100], "(500 characters) is not a subtask"),
    (["sequence", "suggest", "left_1,left_1,right_1,right_2"], "appears twice"),
])
def test_an_unknown_id_or_order_changes_nothing(argv, fragment, database, folder, capsys, monkeypatch):
    monkeypatch.chdir(folder)
    refused(argv + ["--db", database], capsys, database, fragment)


# -- command-line options ---------------------------------------------------------------------

OPTIONS = {
    "seed negative": (["learn", "--seed", "-1"], "--seed: -1: must be at least 0"),
    "seed beyond 32 bits": (["learn", "--seed", str(2**40)], "must be at most 4294967295"),
    "seed a word": (["demo", "record", "--count", "1", "--seed", "x"], "'x' is not a whole number"),
    "seed fractional": (["evaluate", "--scenes", "1", "--seed", "1.5", "--out", "o"], "'1.5' is not a whole"),
    "seed of 100 digits": (["run", "--seed", "9" * 100], "is not a whole number"),
    "count zero": (["demo", "record", "--count", "0", "--seed", "0"], "--count: 0: must be at least 1"),
    "count huge": (["demo", "record", "--count", "1000000", "--seed", "0"], "must be at most 1000"),
    "workers zero": (["demo", "record", "--count", "1", "--seed", "0", "--workers", "0"], "must be at least 1"),
    "workers a thousand": (["evaluate", "--scenes", "1", "--workers", "1000", "--out", "o"], "must be at most 64"),
    "run workers negative": (["run", "--workers", "-2"], "--workers: -2: must be at least 0"),
    "run demos zero": (["run", "--demos", "0"], "--demos: 0: must be at least 1"),
    "scenes zero": (["evaluate", "--scenes", "0", "--out", "o"], "--scenes: 0: must be at least 1"),
    "frames zero": (["perceive", "--frames", "0"], "--frames: 0: must be at least 1"),
    "frames huge": (["plan", "--out", "p", "--frames", "1000000"], "must be at most 300"),
    "w1 NaN": (["learn", "--w1", "nan"], "--w1: 'nan': give a weight in [0, 1]"),
    "w1 above one": (["learn", "--w1", "2"], "give a weight in [0, 1]"),
    "w1 negative": (["learn", "--w1", "-0.5"], "give a weight in [0, 1]"),
    "w1 a word": (["learn", "--w1", "half"], "'half' is not a number"),
    "gaussians zero": (["learn", "--gaussians", "0"], "--gaussians: 0: must be at least 5"),
    "gaussians four": (["learn", "--gaussians", "4"], "or 'bic'"),
    "gaussians fractional": (["learn", "--gaussians", "2.5"], "'2.5' is not a whole number"),
    "gaussians huge": (["learn", "--gaussians", "99999"], "must be at most 1000"),
    "select zero": (["learn", "--select", "0"], "--select: 0: must be at least 1"),
    "demo id zero": (["demo", "export", "0", "x.csv"], "0: must be at least 1"),
    "demo id a word": (["demo", "delete", "three"], "'three' is not a whole number"),
    "no demo id": (["demo", "disable"], "the following arguments are required: ID"),
    "feedback id negative": (["sequence", "feedback", "-4", "--negative"], "must be at least 1"),
    "feedback twice rated": (["sequence", "feedback", "1", "--positive", "--negative"], "not allowed with"),
    "comment with escapes": (["sequence", "feedback", "1", "--positive", "--comment", "\x1b[2Jgone"],
                             "'\\x1b[2Jgone'"),
    "comment too long": (["sequence", "feedback", "1", "--positive", "--comment", "a" * 5000],
                         "at most 500 printable characters"),
    "plan onto a file": (["plan", "--out", "{file}"], "is a file; give a folder"),
    "plan under a file": (["plan", "--out", "{file}/plan"], "is a file, not a folder"),
    "export into a folder": (["demo", "export", "1", "{folder}"], "is a folder; give the file's name"),
    "export under a file": (["demo", "export", "1", "{file}/demo.csv"], "is a file, not a folder"),
    "report into a folder": (["task", "show", "--report", "{folder}"], "is a folder"),
    "learning report under a file": (["learn", "--report", "{file}/l.html"], "is a file, not a folder"),
    "png into a folder": (["perceive", "--png", "{folder}"], "is a folder"),
    "scene page into a folder": (["scene", "show", "--html", "{folder}"], "is a folder"),
    "sim out a file": (["sim", "pick-place", "--out", "{file}"], "is a file; give a folder"),
    "run out a file": (["run", "--out", "{file}"], "is a file; give a folder"),
    "evaluate out a file": (["evaluate", "--scenes", "1", "--out", "{file}"], "is a file; give a folder"),
    "an unknown option": (["demo", "list", "--colour"], "unrecognized arguments: --colour"),
    "an unknown command": (["teach"], "invalid choice: 'teach'"),
}


@pytest.mark.parametrize("case", list(OPTIONS))
def test_a_bad_option_is_refused_before_anything_runs(case, database, folder, capsys, monkeypatch):
    monkeypatch.chdir(folder)
    (folder / "a_file").write_text("keep me")
    argv, fragment = OPTIONS[case]
    argv = [a.format(file=folder / "a_file", folder=folder) for a in argv] + ["--db", database]
    if argv[0] in ("scene", "sim"):
        argv = argv[:-2]  # these take no database
    refused(argv, capsys, database, fragment)
    assert (folder / "a_file").read_text() == "keep me"


# -- interruptions ----------------------------------------------------------------------------

def _interrupt_on_call(monkeypatch, module, name, call: int):
    """``module.name`` raises KeyboardInterrupt on its ``call``-th call (Ctrl-C mid-write)."""
    original, calls = getattr(module, name), [0]

    def interrupted(*args, **kwargs):
        calls[0] += 1
        if calls[0] == call:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, interrupted)


@pytest.mark.parametrize("case", ["import", "delete", "disable", "feedback"])
def test_ctrl_c_in_the_middle_of_a_write_leaves_the_database_as_it_was(case, database, demo_file, folder, capsys,
                                                                       monkeypatch):
    import lfd.database

    path = copy_database(database, folder / "interrupted.db")
    # After the transaction's first statement: import inserts the scene, then the demo; the
    # others change their rows, then mark the models stale or date the feedback.
    _interrupt_on_call(monkeypatch, lfd.database, "_now", 2 if case == "import" else 1)
    argv = {"import": ["demo", "import", demo_file], "delete": ["demo", "delete", "2"],
            "disable": ["demo", "disable", "2"], "feedback": ["sequence", "feedback", "1", "--negative"]}[case]
    if case == "import":
        sqlite3.connect(path).execute("DELETE FROM demos WHERE id = 1").connection.commit()
    refused(argv + ["--db", path], capsys, path, "lfd: interrupted", status=130)


def test_ctrl_c_in_the_middle_of_a_migration_leaves_the_old_schema(old_database, demo_file, folder, capsys,
                                                                   monkeypatch):
    import lfd.database_files

    path = copy_database(old_database, folder / "migrating.db")
    original = lfd.database_files.statements

    def interrupted(script):
        parts = original(script)
        if "ALTER TABLE" not in script:
            return parts

        def two_then_ctrl_c():  # the migration's first two statements, then Ctrl-C
            yield from parts[:2]
            raise KeyboardInterrupt
        return two_then_ctrl_c()

    monkeypatch.setattr(lfd.database_files, "statements", interrupted)
    refused(["demo", "import", demo_file, "--db", path], capsys, path, "lfd: interrupted", status=130)
    assert sqlite3.connect(path).execute("PRAGMA user_version").fetchone()[0] == 4


def test_a_database_another_process_holds_is_refused_not_waited_for_forever(database, folder, capsys,
                                                                             monkeypatch):
    import lfd.database_files

    path = copy_database(database, folder / "busy.db")
    monkeypatch.setattr(lfd.database_files, "BUSY_TIMEOUT_S", 0.2)
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        refused(["demo", "disable", "2", "--db", path], capsys, path, "cannot write to it (database is locked)")
    finally:
        holder.execute("ROLLBACK")
        holder.close()


# -- a bad demo stored by an older lfd --------------------------------------------------------

def _store_broken(path, demo_id: int, rate="Infinity", objects=None) -> None:
    """Insert a copy of demo 1 as an older lfd (that did not check) would have stored it."""
    connection = sqlite3.connect(path)
    scene = connection.execute("SELECT s.objects FROM demos d JOIN scenes s ON s.id = d.scene_id WHERE d.id = 1"
                               ).fetchone()[0]
    cursor = connection.execute("INSERT INTO scenes (created, source, objects) VALUES ('x', 'old lfd', ?)",
                                (scene if objects is None else objects,))
    connection.execute("INSERT INTO demos (id, scene_id, created, origin, teacher, seed, rate_hz, n_samples,"
                       " duration_s, columns, samples, meta) SELECT ?, ?, created, 'imported', teacher, seed, ?,"
                       " n_samples, duration_s, columns, samples, meta FROM demos WHERE id = 1",
                       (demo_id, cursor.lastrowid, float(rate) if rate != "Infinity" else float("inf")))
    connection.commit()
    connection.close()


def test_bad_demos_stored_by_an_older_lfd_are_named_and_can_be_deleted(database, folder, capsys):
    path = copy_database(database, folder / "broken.db")
    _store_broken(path, 10)  # rate Infinity
    objects = json.loads(sqlite3.connect(path).execute("SELECT objects FROM scenes LIMIT 1").fetchone()[0])
    objects[0]["position"][0] = float("nan")
    _store_broken(path, 11, rate=125.0, objects=json.dumps(objects))
    _store_broken(path, 12, rate=125.0, objects="[]")
    report = folder / "learning.html"
    err = refused(["learn", "--db", path, "--report", report], capsys, path, "demo 10", "rate_hz",
                  "lfd demo delete 10")
    assert "Traceback" not in err
    for demo_id, fragment in ((10, "rate_hz"), (11, "position[0]: must be a finite number of at most 10, got nan"),
                              (12, "expected a list of 1 to 64 objects")):
        refused(["demo", "export", str(demo_id), folder / "x.csv", "--db", path], capsys, path, fragment)
    code, out, err = run_lfd(["demo", "list", "--db", path], capsys)
    assert code == 0 and "  10 " in out and "  12 " in out
    code, out, err = run_lfd(["demo", "delete", "10", "11", "12", "--db", path], capsys)
    assert code == 0, err
    code, out, err = run_lfd(["learn", "--db", path, "--report", report], capsys)
    assert code == 0, err
    assert sqlite3.connect(path).execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_disabling_a_demo_makes_its_models_stale_and_learning_leaves_it_out(database, folder, capsys):
    from lfd.database import RobotDatabase
    from lfd.learning import newest_or_learned_model

    path = copy_database(database, folder / "stale.db")
    code, out, err = run_lfd(["demo", "disable", "4", "--db", path], capsys)
    assert code == 0 and "model 1 is stale" in out, out + err
    code, out, err = run_lfd(["model", "show", "--db", path], capsys)
    assert code == 0 and "STALE: demo 4 was disabled" in out
    code, out, err = run_lfd(["demo", "list", "--db", path], capsys)
    assert [line.split()[-1] for line in out.splitlines()[1:]] == ["enabled"] * 3 + ["disabled"] + ["enabled"] * 5
    with RobotDatabase(path) as db:
        assert [d.id for d in db.demos()] == [1, 2, 3, 5, 6, 7, 8, 9]
        model = newest_or_learned_model(db)  # what lfd plan and lfd evaluate do: learn anew
        assert model.model_id == 2 and model.stale is None and 4 not in model.demo_ids
    code, out, err = run_lfd(["demo", "enable", "4", "--db", path], capsys)
    assert code == 0
    with RobotDatabase(path, read_only=True) as db:
        assert len(db.demos()) == 9 and db.latest_model()["stale"] is None


def test_stored_text_cannot_drive_the_terminal(database, folder, capsys):
    path = copy_database(database, folder / "escapes.db")
    connection = sqlite3.connect(path)
    connection.execute("UPDATE demos SET teacher = ? WHERE id = 2", ("\x1b[2J\x1b[31mben",))
    connection.execute("UPDATE feedback SET comment = ?", ("fine\x1b]0;owned\x07",))
    connection.commit()
    connection.close()
    for argv in (["demo", "list"], ["sequence", "list", "--all"]):
        code, out, err = run_lfd(argv + ["--db", path], capsys)
        assert code == 0, err
        assert "\x1b" not in out and "\x07" not in out
    assert "\\x1b[2J\\x1b[31mben" in run_lfd(["demo", "list", "--db", path], capsys)[1]
    connection = sqlite3.connect(path)
    connection.execute("UPDATE demos SET teacher = ? WHERE id = 3", ("$\\undefined{x}$",))  # not mathtext
    connection.commit()
    connection.close()
    code, out, err = run_lfd(["task", "show", "--db", path, "--report", folder / "names.html"], capsys)
    assert code == 0, err


# -- the GMM API ------------------------------------------------------------------------------

def _path(n=60, start=0.0):
    t = np.linspace(start, start + 1.0, n)
    return np.c_[t, np.sin(3 * t), np.cos(2 * t)]


GMM_CASES = {
    "a stacked 3-D array": (lambda g: g.imitate(np.stack([_path(), _path()]), 3), "pass list(array)"),
    "a clock running backwards": (lambda g: g.imitate([_path(), _path()[::-1]], 3), "its clock runs backwards"),
    "n_components fractional": (lambda g: g.imitate([_path()], 2.5), "must be a whole number"),
    "n_components a string": (lambda g: g.fit_gmm(_path(), "3"), "must be a whole number"),
    "n_components a bool": (lambda g: g.fit_gmm(_path(), True), "must be a whole number"),
    "n_components zero": (lambda g: g.fit_gmm(_path(), 0), "at least 1"),
    "more Gaussians than time steps": (lambda g: g.fit_gmm(_path(30), 11), "30 distinct time steps"),
    "repeated demos add no time steps": (lambda g: g.imitate([_path(30)] * 10, 11), "30 distinct time steps"),
    "times equal but for rounding": (lambda g: g.imitate([_path(30), _path(30) + [1e-13, 0, 0]], 11),
                                     "30 distinct time steps"),
    "no demos": (lambda g: g.imitate([], 3), "no demos"),
    "demos of different widths": (lambda g: g.imitate([_path(), _path()[:, :2]], 3), "the same d"),
    "a 1-D demo": (lambda g: g.imitate([np.arange(10.0)], 1), "every demo must have shape"),
    "a ragged demo": (lambda g: g.imitate([[[0.0, 1.0], [1.0]]], 1), "must be an array of numbers"),
    "NaN data": (lambda g: g.fit_gmm(np.r_[_path(), [[np.nan, 0, 0]]], 3), "not finite"),
    "text data": (lambda g: g.fit_gmm([["a", "b"]], 1), "must be an array of numbers"),
    "no output column": (lambda g: g.fit_gmm(_path()[:, :1], 1), "shape (n_samples, 1 + d)"),
    "a fractional BIC candidate": (lambda g: g.choose_n_components(_path(), [2, 3.5]), "must be a whole number"),
    "no BIC candidate fits": (lambda g: g.choose_n_components(_path(20), [50, 60]), "none of"),
}


@pytest.mark.parametrize("case", list(GMM_CASES))
def test_the_gmm_api_refuses_what_the_data_cannot_support(case):
    import lfd.gmm

    call, fragment = GMM_CASES[case]
    with pytest.raises(lfd.gmm.GMMError, match=None) as refusal:
        call(lfd.gmm)
    assert fragment in str(refusal.value)


def test_writers_that_open_a_new_database_at_once_migrate_it_once(database, folder):
    """Six writers open one new file together and each stores a demo: one schema, six demos."""
    from concurrent.futures import ThreadPoolExecutor

    from lfd.database import RobotDatabase

    with RobotDatabase(database, read_only=True) as db:
        demo = db.demo(1)
    path = folder / "together.db"

    def write(index):
        with RobotDatabase(path) as db:
            return db.add_demo(demo, source=f"writer {index}")

    with ThreadPoolExecutor(6) as pool:
        ids = sorted(pool.map(write, range(6)))
    assert ids == [1, 2, 3, 4, 5, 6]
    assert state(path)[:3] == ({"scenes": 6, "demos": 6, "sequences": 0, "feedback": 0, "models": 0, "runs": 0},
                               "ok", 5)
