"""Recorded inputs as hostile input: rosbags, demo files and robot databases that hold
values no recording can (NaN, infinity, a clock before 1970), that are not files at all
(a named pipe, a device, a folder), that are cut or huge; and demos whose motion passes
into the cell (an elbow through the torso), which no real robot made.

Each refusal is checked as a user sees it: exit status 2, lfd's message with the
problem's words, no traceback, the robot database as it was (``tests.bad_inputs.state``)
and the folder of what was given as it was (``tree_state``). Everything runs ``lfd`` in
this process.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests.bad_inputs import (
    DemoText,
    assert_clean_refusal,
    run_lfd,
    shrunk,
    source_database,
    state,
    tree_state,
)
from tests.ros2_bags import DriverRecording, import_options, write_driver_bag

pytestmark = pytest.mark.xdist_group("hostile_recordings")

NAN, INF = float("nan"), float("inf")
LOG = ("lfd.log",)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("hostile")


@pytest.fixture(scope="module")
def source(request) -> Path:
    return source_database(request)


@pytest.fixture(scope="module")
def demo_one(source):
    from lfd.database import RobotDatabase

    with RobotDatabase(source, read_only=True) as db:
        return db.demo(1)


@pytest.fixture(scope="module")
def excerpt(demo_one):
    """The first 9 s of demo 1 (the left arm's first grasp at 7.4 s): a valid demo, cheap to write."""
    return replace(demo_one, samples=demo_one.samples[demo_one.times - demo_one.times[0] <= 9.0])


@pytest.fixture(scope="module")
def small_db(folder):
    """A robot database with no demos: what a refused import must leave as it was."""
    from lfd.database import RobotDatabase

    path = folder / "db" / "small.db"
    path.parent.mkdir()
    RobotDatabase(path).close()
    return path


def refused(argv, capsys, db: Path, inputs: Path | None, *words, ignore=()) -> str:
    """Run ``lfd argv``: a clean refusal naming ``words``; ``db`` and the ``inputs`` folder unchanged."""
    db_before = state(db)
    inputs_before = None if inputs is None else tree_state(inputs, ignore=LOG + tuple(ignore))
    status, out, err = run_lfd(argv, capsys)
    assert_clean_refusal(status, err, *words)
    assert state(db) == db_before
    if inputs is not None:
        assert tree_state(inputs, ignore=LOG + tuple(ignore)) == inputs_before
    return err


def _case_folder(parent: Path, name: str) -> Path:
    path = parent / re.sub(r"[^A-Za-z0-9]+", "_", name)
    path.mkdir(parents=True)
    return path


# -- bags ----------------------------------------------------------------------------------------

BAG_VALUES = {  # how the driver's recording is broken -> import options, the words of the refusal
    "NaN in a left joint": (dict(values={100: {"left_elbow_joint": NAN}}), False,
                            ["message 100 on /joint_states", "left_elbow_joint = nan", "not a finite joint angle",
                             "record again"]),
    "inf in the first message": (dict(values={0: {"right_wrist_3_joint": INF}}), False,
                                 ["message 0 on /joint_states", "right_wrist_3_joint = inf", "record again"]),
    "-inf late in the bag": (dict(values={4000: {"left_shoulder_pan_joint": -INF}}), False,
                             ["message 4000 on /joint_states", "left_shoulder_pan_joint = -inf"]),
    "NaN in a per-arm bag": (dict(per_arm=True, values={42: {"right_shoulder_lift_joint": NAN}}), True,
                             ["message 42 on /right/joint_states", "right_shoulder_lift_joint = nan"]),
    "NaN in every joint": (dict(values={7: {f"{arm}_{j}_joint": NAN for arm in ("left", "right") for j in
                                            ("shoulder_pan", "elbow")}}), False,
                           ["message 7 on /joint_states", "= nan"]),
    "stamps before 1970": (dict(epoch_ns=-10_000_000_000), False,
                           ["message 0 on /joint_states is stamped -10.000000000 s, before 1970",
                            "the driver's clock", "record again"]),
    "stamps from zero": (dict(epoch_ns=0), False,
                         ["message 0 on /joint_states is stamped 0.000000000 s, before 1970 (or not at all)"]),
    "stamps crossing 1970": (dict(epoch_ns=-1_000_000_000), False,
                             ["is stamped -1.000000000 s, before 1970"]),
    "stamps before 1970 per arm": (dict(per_arm=True, epoch_ns=-5_000_000_000), True,
                                   ["on /left/joint_states is stamped -5.000000000 s, before 1970"]),
    "received before 1970": (dict(received_epoch_ns=-3_000_000_000), False,
                             ["message 0 on /joint_states was received at -3.", "before 1970",
                              "the recording computer's clock"]),
    "one joint state": (dict(joint_messages=1), False,
                        ["/joint_states holds one message of the left arm's joint states (message 0",
                         "a demo needs at least 2"]),
    "one joint state per arm": (dict(per_arm=True, joint_messages=1), True,
                                ["/left/joint_states holds one message of the left arm's joint states",
                                 "a demo needs at least 2"]),
    "one IO message": (dict(io_messages=1), False,
                       ["/io_and_status_controller/io_states holds one IO message", "a demo needs at least 2"]),
}


@pytest.mark.parametrize("case", list(BAG_VALUES))
def test_a_bag_with_values_no_driver_records_is_refused(case, excerpt, small_db, folder, capsys):
    how, per_arm_options, words = BAG_VALUES[case]
    where = _case_folder(folder / "bag_values", case)
    recording = DriverRecording(**how)
    write_driver_bag(excerpt, where / "bag", recording)
    options = import_options(recording) if per_arm_options else []
    refused(["demo", "import-bag", where / "bag", "--db", small_db, *options], capsys, small_db, where,
            str(where / "bag"), *words)


@pytest.fixture(scope="module")
def good_bags(excerpt, folder):
    """A valid bag in each storage: storage -> its folder (never changed; cases copy it)."""
    out = {}
    for storage in ("sqlite3", "mcap"):
        out[storage] = folder / "good" / storage / "bag"  # its file: bag.db3 or bag.mcap
        write_driver_bag(excerpt, out[storage], DriverRecording(storage=storage, seed=3))
    return out


def _storage_file(bag: Path) -> Path:
    return next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))


def _replace(path: Path, make) -> None:
    path.unlink()
    make(path)


def _huge(path: Path, size: int) -> None:
    with open(path, "r+b" if path.exists() else "wb") as file:
        file.truncate(size)  # sparse: no disk used


DAMAGED = "the bag is damaged or cut short"
BAG_FILES = {  # what the bag folder (or the path given) is -> (storage, how to make it, what is given, words)
    "the bag a named pipe": ("mcap", lambda bag: os.mkfifo(bag.parent / "demo.mcap"), "demo.mcap",
                             ["is a named pipe, not a file"]),
    "the bag a link to a device": ("mcap", lambda bag: os.symlink("/dev/zero", bag.parent / "demo.db3"), "demo.db3",
                                   ["is a device, not a file"]),
    "its .db3 a named pipe": ("sqlite3", lambda bag: _replace(_storage_file(bag), os.mkfifo), "bag",
                              ["bag.db3: is a named pipe, not a file", "rosbag2"]),
    "its .db3 a folder": ("sqlite3", lambda bag: _replace(_storage_file(bag), Path.mkdir), "bag",
                          ["bag.db3: is a folder, not a file"]),
    "its .mcap a link to /dev/zero": ("mcap", lambda bag: _replace(_storage_file(bag),
                                                                    lambda p: os.symlink("/dev/zero", p)), "bag",
                                      ["bag.mcap: is a device, not a file"]),
    "its metadata.yaml a named pipe": ("sqlite3", lambda bag: _replace(bag / "metadata.yaml", os.mkfifo), "bag",
                                       ["metadata.yaml: is a named pipe, not a file"]),
    "its metadata.yaml a folder": ("mcap", lambda bag: _replace(bag / "metadata.yaml", Path.mkdir), "bag",
                                   ["metadata.yaml: is a folder, not a file"]),
    "its metadata.yaml a link to a device": ("sqlite3", lambda bag: _replace(
        bag / "metadata.yaml", lambda p: os.symlink("/dev/urandom", p)), "bag", ["metadata.yaml: is a device"]),
    "a huge metadata.yaml": ("sqlite3", lambda bag: _huge(bag / "metadata.yaml", 2 << 20), "bag",
                             ["metadata.yaml: larger than 1 MiB", "not the metadata.yaml 'ros2 bag record' writes"]),
    "a huge .mcap": ("mcap", lambda bag: _huge(_storage_file(bag), 9 << 30), "bag",
                     ["larger than the 8 GiB lfd reads of one bag file", "split the bag"]),
    "a huge .db3 given alone": ("sqlite3", lambda bag: _huge(_storage_file(bag), 9 << 30), "bag/bag.db3",
                                ["larger than the 8 GiB"]),
    "a truncated .db3": ("sqlite3", lambda bag: _cut(_storage_file(bag)), "bag", ["malformed", DAMAGED]),
    "a truncated .mcap": ("mcap", lambda bag: _cut(_storage_file(bag)), "bag", [DAMAGED, "copy it again"]),
    "a truncated .mcap given alone": ("mcap", lambda bag: _cut(_storage_file(bag)), "bag/bag.mcap", [DAMAGED]),
    "metadata.yaml not YAML": ("sqlite3", lambda bag: (bag / "metadata.yaml").write_text("{{{: ["), "bag",
                               ["not a rosbag2 lfd can read", DAMAGED]),
}


def _cut(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


@pytest.mark.parametrize("case", list(BAG_FILES))
def test_a_bag_that_is_not_files_or_is_cut_is_refused_and_never_blocks(case, good_bags, small_db, folder, capsys):
    storage, make, given, words = BAG_FILES[case]
    where = _case_folder(folder / "bag_files", case)
    bag = where / "bag"
    shutil.copytree(good_bags[storage], bag)
    make(bag)
    huge = [str(p.relative_to(where)) for p in bag.iterdir() if p.is_file() and not p.is_symlink()
            and p.stat().st_size > 1 << 30]
    refused(["demo", "import-bag", where / given, "--db", small_db], capsys, small_db, where, str(where / given),
            *words, ignore=huge)


def test_a_device_given_as_the_bag_is_refused(small_db, capsys):
    refused(["demo", "import-bag", "/dev/zero", "--db", small_db], capsys, small_db, None,
            "/dev/zero: is a device, not a file")


# -- demo files -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def demo_text(demo_one, folder):
    """Demo 1 as a file, every 10th sample (a valid demo ten times shorter)."""
    from lfd.demo import write_demo_file

    return shrunk(write_demo_file(demo_one, folder / "demo_one.csv").read_text())


DEMO_KINDS = {  # what is given as the demo file -> how to make it in the case folder, the words
    "a named pipe": (os.mkfifo, "is a named pipe, not a file"),
    "a link to a named pipe": (lambda p: (os.mkfifo(p.with_suffix(".fifo")), os.symlink(p.with_suffix(".fifo"), p)),
                               "is a named pipe, not a file"),
    "a link to /dev/zero": (lambda p: os.symlink("/dev/zero", p), "is a device, not a file"),
    "a link to /dev/null": (lambda p: os.symlink("/dev/null", p), "is a device, not a file"),
    "a folder": (Path.mkdir, "is a folder, not a file"),
}


@pytest.mark.parametrize("case", list(DEMO_KINDS))
def test_a_demo_file_that_is_no_file_is_refused_and_never_blocks(case, small_db, folder, capsys):
    make, words = DEMO_KINDS[case]
    where = _case_folder(folder / "demo_kinds", case)
    make(where / "demo.csv")
    refused(["demo", "import", where / "demo.csv", "--db", small_db], capsys, small_db, where,
            str(where / "demo.csv"), words, "give the demo file")


def test_a_device_given_as_the_demo_file_is_refused(small_db, capsys):
    refused(["demo", "import", "/dev/zero", "--db", small_db], capsys, small_db, None, "/dev/zero: is a device")


DEMO_VALUES = {  # (column, row, value) -> the words after "line N: "
    "NaN time": ("t", 5, "nan", "t is nan"),
    "NaN left joint": ("left_q1", 3, "nan", "left_q1 is nan"),
    "inf right joint": ("right_q4", 40, "inf", "right_q4 is inf"),
    "-inf left position": ("left_x", 7, "-inf", "left_x is -inf"),
    "NaN right position": ("right_z", 0, "NaN", "right_z is nan"),
    "1e999 left quaternion": ("left_qw", 12, "1e999", "left_qw is inf"),
    "Infinity right quaternion": ("right_qx", 2, "Infinity", "right_qx is inf"),
    "NaN left suction": ("left_suction", 9, "nan", "left_suction is nan"),
    "-Infinity right suction": ("right_suction", 30, "-Infinity", "right_suction is -inf"),
}


@pytest.mark.parametrize("case", list(DEMO_VALUES))
def test_a_demo_file_sample_that_is_not_finite_is_refused(case, demo_text, small_db, folder, capsys):
    column, row, value, words = DEMO_VALUES[case]
    where = _case_folder(folder / "demo_values", case)
    demo = DemoText(demo_text)
    (where / "demo.csv").write_text(demo.set_value(row, column, value).text())
    line = demo.header_end + 2 + row
    refused(["demo", "import", where / "demo.csv", "--db", small_db], capsys, small_db, where,
            f"demo.csv: line {line}: {words}")


def _object_value(demo: DemoText, field: str, index: int | None, raw: str) -> str:
    """The header's objects with the first one's ``field`` (its ``index``-th number) written as ``raw``."""
    objects = demo.header("objects")
    marker = 1234.5678
    if index is None:
        objects[0][field] = marker
    else:
        objects[0][field][index] = marker
    return json.dumps(objects).replace(repr(marker), raw)


DEMO_HEADERS = {  # header key (and object field) -> raw value -> the words
    "rate_hz NaN": (lambda d: d.set_header("rate_hz", "NaN"), "rate_hz: NaN is not a finite number"),
    "seed Infinity": (lambda d: d.set_header("seed", "Infinity"), "seed: Infinity is not a finite number"),
    "an object's x NaN": (lambda d: d.set_header("objects", _object_value(d, "position", 0, "NaN")),
                          "objects: NaN is not a finite number"),
    "an object's z 1e999": (lambda d: d.set_header("objects", _object_value(d, "position", 2, "1e999")),
                            "objects: '1e999' is beyond the range of a number"),
    "an object's yaw -Infinity": (lambda d: d.set_header("objects", _object_value(d, "yaw", None, "-Infinity")),
                                  "objects: -Infinity is not a finite number"),
    "an object's size 1e400": (lambda d: d.set_header("objects", _object_value(d, "size", 1, "1e400")),
                               "beyond the range of a number"),
    "meta NaN": (lambda d: d.set_header("meta", '{"note": NaN}'), "meta: NaN is not a finite number"),
}


@pytest.mark.parametrize("case", list(DEMO_HEADERS))
def test_a_demo_file_header_value_that_is_not_finite_is_refused(case, demo_text, small_db, folder, capsys):
    change, words = DEMO_HEADERS[case]
    where = _case_folder(folder / "demo_headers", case)
    (where / "demo.csv").write_text(change(DemoText(demo_text)).text())
    refused(["demo", "import", where / "demo.csv", "--db", small_db], capsys, small_db, where,
            str(where / "demo.csv"), words)


# -- robot databases ------------------------------------------------------------------------------

DB_KINDS = {  # what --db is -> how to make it in the case folder (None: a device named directly), the words
    "a named pipe": (os.mkfifo, "is a named pipe, not a file"),
    "a link to a named pipe": (lambda p: (os.mkfifo(p.with_suffix(".fifo")), os.symlink(p.with_suffix(".fifo"), p)),
                               "is a named pipe, not a file"),
    "/dev/null": ("/dev/null", "/dev/null: is a device, not a file"),
    "/dev/zero": ("/dev/zero", "/dev/zero: is a device, not a file"),
    "a folder": (Path.mkdir, "is a folder"),
}
DB_COMMANDS = {
    "demo list": ["demo", "list"],
    "demo import": ["demo", "import", "{demo}"],
    "demo delete": ["demo", "delete", "1"],
}


@pytest.fixture(scope="module")
def demo_file(demo_text, folder):
    path = folder / "inputs" / "demo.csv"
    path.parent.mkdir()
    path.write_text(demo_text)
    return path


@pytest.mark.parametrize("command", list(DB_COMMANDS))
@pytest.mark.parametrize("case", list(DB_KINDS))
def test_a_database_that_is_no_file_is_refused_by_kind_and_never_blocks(case, command, demo_file, folder, capsys):
    make, words = DB_KINDS[case]
    where = _case_folder(folder / "db_kinds", f"{case} {command}")
    if isinstance(make, str):
        db = Path(make)
    else:
        db = where / "robot.db"
        make(db)
    argv = [a.format(demo=demo_file) for a in DB_COMMANDS[command]]
    refused(argv + ["--db", db], capsys, db, where, words, "--db")


COMPANIONS = {  # what lies where SQLite keeps a database's journal or log -> how to make it, the words
    "a named pipe as its journal": ("-journal", os.mkfifo, "robot.db-journal: is a named pipe"),
    "a folder as its journal": ("-journal", Path.mkdir, "robot.db-journal: is a folder"),
    "a device as its write-ahead log": ("-wal", lambda p: os.symlink("/dev/zero", p), "robot.db-wal: is a device"),
}


@pytest.mark.parametrize("command", ["demo list", "demo delete"])
@pytest.mark.parametrize("case", list(COMPANIONS))
def test_a_journal_that_is_no_file_is_refused_and_never_blocks(case, command, source, demo_file, folder, capsys):
    suffix, make, words = COMPANIONS[case]
    where = _case_folder(folder / "companions", f"{case} {command}")
    db = where / "robot.db"
    shutil.copy(source, db)
    make(Path(f"{db}{suffix}"))
    argv = [a.format(demo=demo_file) for a in DB_COMMANDS[command]]
    before = tree_state(where, ignore=LOG)  # the database's bytes too (SQLite would block on the pipe)
    status, out, err = run_lfd(argv + ["--db", db], capsys)
    assert_clean_refusal(status, err, words, "where SQLite keeps the database's", "move it away")
    assert tree_state(where, ignore=LOG) == before


def _kill_mid_write(path: Path) -> None:
    """A writer killed in the middle of a transaction: the database and its hot journal."""
    script = ("import os, signal, sqlite3, sys\n"
              "c = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
              "c.execute('PRAGMA cache_size = 1')\n"  # pages spill to the file before the commit
              "c.execute('PRAGMA synchronous = OFF')\n"
              "c.execute('BEGIN IMMEDIATE')\n"
              "c.execute('UPDATE demos SET teacher = \"gone\"')\n"
              "c.execute('UPDATE demos SET samples = zeroblob(length(samples)) WHERE id = 1')\n"
              "os.kill(os.getpid(), signal.SIGKILL)\n")
    done = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, timeout=120)
    assert done.returncode == -signal.SIGKILL, done.stderr
    assert Path(f"{path}-journal").stat().st_size > 0


@pytest.fixture(scope="module")
def hot(source, folder):
    """A copy of the nine demos' database whose writer was killed mid-write (a hot journal beside it)."""
    where = folder / "hot"
    where.mkdir()
    path = where / "robot.db"
    shutil.copy(source, path)
    _kill_mid_write(path)
    return path


HOT_READERS = {
    "demo list": ["demo", "list"],
    "demo export": ["demo", "export", "1", "{out}"],
    "task show": ["task", "show"],
    "model show": ["model", "show"],
    "sequence list": ["sequence", "list"],
}


@pytest.mark.parametrize("command", list(HOT_READERS))
def test_an_interrupted_write_is_named_to_a_reader_not_called_foreign(command, hot, folder, capsys):
    out = folder / "hot_out" / f"{command.replace(' ', '_')}.csv"
    out.parent.mkdir(exist_ok=True)
    argv = [a.format(out=out) for a in HOT_READERS[command]] + ["--db", hot]
    refused(argv, capsys, hot, hot.parent, "a write to it was interrupted", "robot.db-journal",
            "Any lfd command that writes to this database", "rolls the interrupted write back",
            "lfd demo list --db")
    assert not out.exists()
    assert "not a robot database" not in capsys.readouterr().err


HOT_WRITERS = {  # command -> the demos after it: (id, disabled)
    "demo disable": (["demo", "disable", "2"], [(i, int(i == 2)) for i in range(1, 10)]),
    "demo import": (["demo", "import", "{demo}"], [(i, 0) for i in range(1, 11)]),
}


@pytest.mark.parametrize("command", list(HOT_WRITERS))
def test_a_writer_rolls_the_interrupted_write_back_first(command, source, demo_file, folder, capsys):
    """SQLite rolls a hot journal back when a writer opens the file: the demos are as
    they were before the killed write, then the command's own change is made."""
    argv, after = HOT_WRITERS[command]
    where = _case_folder(folder / "hot_writer", command)
    path = where / "robot.db"
    shutil.copy(source, path)
    _kill_mid_write(path)
    status, out, err = run_lfd([a.format(demo=demo_file) for a in argv] + ["--db", path], capsys)
    assert status == 0, err
    assert not Path(f"{path}-journal").exists()
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as rolled, \
            sqlite3.connect(f"file:{source}?mode=ro", uri=True) as original:
        query = "SELECT id, teacher, samples FROM demos WHERE id <= 9 ORDER BY id"
        assert rolled.execute(query).fetchall() == original.execute(query).fetchall()
        assert rolled.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert rolled.execute("SELECT id, disabled FROM demos ORDER BY id").fetchall() == after
    status, out, err = run_lfd(["demo", "list", "--db", path], capsys)
    assert status == 0 and "gone" not in out, err


@pytest.fixture(scope="module")
def stored_nan(source, folder):
    """The nine demos with non-finite values stored in them, as an older lfd or another
    tool might have left them: demo 2's samples, demo 3's objects, demo 4's rate, and
    a newest model with NaN in its paths."""
    from lfd.demo import COLUMNS

    where = folder / "stored_nan"
    where.mkdir()
    path = where / "robot.db"
    shutil.copy(source, path)
    with sqlite3.connect(path) as connection:
        blob, n = connection.execute("SELECT samples, n_samples FROM demos WHERE id = 2").fetchone()
        samples = np.frombuffer(blob, "<f8").reshape(n, len(COLUMNS)).copy()
        samples[10, COLUMNS.index("left_q2")] = NAN
        connection.execute("UPDATE demos SET samples = ? WHERE id = 2", (samples.astype("<f8").tobytes(),))
        scene, objects = connection.execute("SELECT s.id, s.objects FROM scenes s JOIN demos d ON d.scene_id = s.id"
                                            " WHERE d.id = 3").fetchone()
        objects = json.loads(objects)
        objects[0]["position"][1] = INF
        connection.execute("UPDATE scenes SET objects = ? WHERE id = ?", (json.dumps(objects), scene))
        connection.execute("UPDATE demos SET rate_hz = ? WHERE id = 4", (INF,))  # SQLite keeps no NaN: NULL
        _insert_model(connection, "{}", '[{"key": "top_part", "path": [[0.0, NaN, 1e999]]}]')
    return path


def _insert_model(connection, parameters: str, subtasks: str) -> int:
    """A newest model row of these records (the source may hold models of its own already)."""
    return connection.execute("INSERT INTO models (created, demo_ids, parameters, task, subtasks) VALUES "
                              "(?, ?, ?, ?, ?)", ("2025-12-24T00:00:00+00:00", json.dumps(list(range(1, 10))),
                                                  parameters, "{}", subtasks)).lastrowid


def _newest_model(path: Path) -> int:
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as connection:
        return connection.execute("SELECT MAX(id) FROM models").fetchone()[0]


STORED_NAN = {  # command -> the words (the first bad demo or the model, and the fix)
    "demo export 2": (["demo", "export", "2", "{out}"], ["demo 2", "left_q2 is nan", "'lfd demo disable 2'",
                                                        "'lfd demo delete 2'"]),
    "demo export 3": (["demo", "export", "3", "{out}"], ["demo 3", "objects[0].position[1]", "inf",
                                                        "'lfd demo disable 3'"]),
    "demo export 4": (["demo", "export", "4", "{out}"], ["demo 4", "rate_hz", "inf", "'lfd demo disable 4'"]),
    "task show": (["task", "show"], ["demo 2", "left_q2 is nan", "'lfd demo disable 2'"]),
    "learn": (["learn"], ["demo 2", "left_q2 is nan", "'lfd demo disable 2'"]),
    "sequence list": (["sequence", "list"], ["demo 2", "left_q2 is nan", "'lfd demo disable 2'"]),
    "model show": (["model", "show"], ["model {model} (subtasks)", "holds NaN", "'lfd learn'"]),
    "adapt": (["adapt"], ["demo 2", "left_q2 is nan", "'lfd demo disable 2'"]),
    "plan": (["plan", "--out", "{out}.plan"], ["demo 2", "left_q2 is nan", "'lfd demo disable 2'"]),
    "run": (["run", "--yes", "--out", "{out}.run"], ["demo 2", "left_q2 is nan", "'lfd demo disable 2'"]),
}


@pytest.mark.parametrize("command", list(STORED_NAN))
def test_a_non_finite_stored_value_is_named_with_its_row_and_the_fix(command, stored_nan, folder, capsys):
    argv, words = STORED_NAN[command]
    out = folder / "stored_nan_out" / f"{command.replace(' ', '_')}.csv"
    out.parent.mkdir(exist_ok=True)
    model = _newest_model(stored_nan)
    refused([a.format(out=out) for a in argv] + ["--db", stored_nan], capsys, stored_nan, stored_nan.parent,
            *(w.format(model=model) for w in words))
    assert not out.exists()


@pytest.fixture(scope="module")
def nan_model(source, folder):
    """The nine demos as recorded, and a newest model with Infinity in its parameters."""
    where = folder / "nan_model"
    where.mkdir()
    path = where / "robot.db"
    shutil.copy(source, path)
    with sqlite3.connect(path) as connection:
        _insert_model(connection, '{"w1": Infinity}', "[]")
    return path


@pytest.mark.parametrize("command", [["model", "show"], ["adapt"], ["run", "--yes", "--out", "{out}"]],
                         ids=["model show", "adapt", "run"])
def test_a_stored_model_that_is_not_finite_is_refused_before_it_is_used(command, nan_model, folder, capsys):
    out = folder / "nan_model_out" / command[0]
    refused([a.format(out=out) for a in command] + ["--db", nan_model], capsys, nan_model, nan_model.parent,
            f"model {_newest_model(nan_model)} (parameters): holds Infinity where a number must be finite",
            "learn again ('lfd learn')")


# -- demos that pass into the cell --------------------------------------------------------------------

# The left arm's joints where a part of it lies 56 mm inside something of the cell (found with
# Drake's signed distance on the cell's plant), the order in which its joints move there from
# the home configuration, one joint group after another (the way back reversed), and the
# words naming what passes deepest into what on the way.
INTO_THE_CELL = {
    "an elbow through the torso": ([0.85291, -1.85216, -0.30378, -0.73473, 0.21888, 1.53429],
                                   [(0,), (1,), (2,), (3,), (4,), (5,)], ("the torso and the left_arm forearm_link",)),
    "a wrist through the table": ([0.13596, -0.62078, 2.341, -1.88084, -1.52021, 1.14822],
                                  [(0, 1, 2, 3, 4, 5)], ("the table and the left_arm wrist_3_link",)),
    "the arms through each other": ([-1.30603, -0.74757, 1.33013, -3.10428, -3.27528, 1.3452],
                                    [(0,), (1,), (3,), (4,), (2,), (5,)],
                                    ("the left_", "and the right_arm shoulder_link")),
    "the gripper folded into its own forearm": ([2.78299, -1.08099, 1.22381, -4.78499, -2.62843, -0.23691],
                                                [(0, 1, 2, 3, 4, 5)],
                                                ("the left_arm forearm_link and the left_gripper gripper_body",)),
}
JUST_CLEAR = [0.40682, -0.79984, 2.37824, -2.0107, -1.53001, 0.92074]  # the cup 5 mm above the table


def excursion(demo, target, legs, start_s: float = 0.2, leg_s: float = 0.096):
    """``demo`` with the left arm moved from where it stands at ``start_s`` to ``target``
    and back, joint group by group, ``leg_s`` a group (whole samples at 125 Hz, so that
    the samples pass through the waypoints; the TCP columns as forward kinematics of the
    new joints, so that only the cell's geometry can refuse it)."""
    from workcell import arm_kinematics, load_scenario

    from lfd.demo import COLUMNS

    kinematics = arm_kinematics(load_scenario().models)["left"]
    samples = demo.samples.copy()
    times = samples[:, 0] - samples[0, 0]
    i, tcp = COLUMNS.index("left_q1"), COLUMNS.index("left_x")
    start = int(np.searchsorted(times, start_s))
    home = samples[start, i:i + 6].copy()
    waypoints = [home]
    for leg in legs:
        nxt = waypoints[-1].copy()
        nxt[list(leg)] = np.asarray(target)[list(leg)]
        waypoints.append(nxt)
    waypoints += waypoints[-2::-1]
    knots = start_s + leg_s * np.arange(len(waypoints))
    window = (times >= knots[0]) & (times <= knots[-1])
    assert not np.any(np.ptp(samples[window, i:i + 6], axis=0) > 1e-3), "the left arm must stand still there"
    for row in np.flatnonzero(window):
        q = np.array([np.interp(times[row], knots, [w[j] for w in waypoints]) for j in range(6)])
        samples[row, i:i + 6] = q
        pose = kinematics.tcp_pose(q)
        quaternion = pose.rotation().ToQuaternion()
        samples[row, tcp:tcp + 7] = [*pose.translation(), quaternion.x(), quaternion.y(), quaternion.z(),
                                     quaternion.w()]
    return replace(demo, samples=samples)


def _depth_mm(err: str) -> float:
    return float(re.search(r"overlap by (\d+) mm", err).group(1))


@pytest.mark.parametrize("case", list(INTO_THE_CELL))
def test_a_demo_that_passes_into_the_cell_is_refused(case, excerpt, small_db, folder, capsys):
    from lfd.demo import write_demo_file

    target, legs, bodies = INTO_THE_CELL[case]
    where = _case_folder(folder / "into_the_cell", case)
    write_demo_file(excursion(excerpt, target, legs), where / "demo.csv")
    err = refused(["demo", "import", where / "demo.csv", "--db", small_db], capsys, small_db, where,
                  str(where / "demo.csv"), *bodies, "(t = 0.", "at most 3 mm",
                  "record the demo again on this cell")
    assert 45 <= _depth_mm(err) <= 57, err


def test_a_bag_that_passes_into_the_cell_is_refused(excerpt, small_db, folder, capsys):
    target, legs, bodies = INTO_THE_CELL["an elbow through the torso"]
    where = _case_folder(folder / "into_the_cell", "a bag")
    write_driver_bag(excursion(excerpt, target, legs), where / "bag", DriverRecording(storage="mcap", seed=4))
    err = refused(["demo", "import-bag", where / "bag", "--db", small_db], capsys, small_db, where,
                  f"{where / 'bag'}: sample ", "the torso and the left_arm forearm_link", "overlap by")
    assert 45 <= _depth_mm(err) <= 57, err


@pytest.mark.parametrize("case", ["demo file", "bag"])
def test_a_demo_just_clear_of_the_table_is_accepted(case, excerpt, folder, capsys):
    from lfd.database import RobotDatabase
    from lfd.demo import write_demo_file

    where = _case_folder(folder / "just_clear", case)
    db = where / "robot.db"
    demo = excursion(excerpt, JUST_CLEAR, [(0, 1, 2, 3, 4, 5)])
    if case == "demo file":
        given = write_demo_file(demo, where / "demo.csv")
        argv = ["demo", "import", given]
    else:
        given = where / "bag"
        write_driver_bag(demo, given, DriverRecording(storage="sqlite3", seed=5))
        argv = ["demo", "import-bag", given]
    status, out, err = run_lfd(argv + ["--db", db], capsys)
    assert status == 0, err
    with RobotDatabase(db, read_only=True) as stored:
        assert [d.id for d in stored.demos()] == [1]


def test_the_recorded_demos_pass_the_cell_check(source):
    """Every demo the simulator recorded passes (its smallest clearance is the cup's over
    the table at a grasp); how long a 75 s demo's check takes is logged, not asserted."""
    from lfd.database import RobotDatabase
    from lfd.demo_checks import check_collisions
    from workcell.cell import DEFAULT_DIRECTIVES

    clearances, rates = [], []
    with RobotDatabase(source, read_only=True) as db:
        demos = [db.demo(d.id) for d in db.demos()]
    for demo in demos:
        began = time.perf_counter()
        clearances.append(check_collisions(demo, DEFAULT_DIRECTIVES, "demo", first_line=None))
        rates.append((time.perf_counter() - began) / demo.duration)
    assert min(clearances) > 0.01, clearances
    print(f"smallest clearance {1000 * min(clearances):.1f} mm; a 75 s demo checked in {75 * max(rates):.2f} s")


@pytest.mark.parametrize("speed", [0.1, 3.0, 40.0], ids=["slow", "fast", "a jump between samples"])
def test_the_checked_configurations_are_never_farther_apart_than_a_step(speed):
    """However fast the joints move, two consecutive checked configurations are at most
    STEP_M apart in the travel bound: a penetration deeper than the tolerance plus half a
    step cannot fall between them."""
    from workcell.penetration import REACH_M, STEP_M, checked_configurations

    rng = np.random.default_rng(0)
    times = np.arange(400) / 125.0
    joints = np.cumsum(rng.normal(0.0, speed / 125.0, (400, 12)), axis=0)
    switches = np.array([37, 211])
    chosen = checked_configurations(times, joints, switches)
    steps = np.abs(np.diff(joints, axis=0)) @ np.tile(REACH_M, 2)  # along the path through the samples
    covered = np.r_[0.0, np.cumsum(steps)]
    at = np.array([covered[row] + (f * steps[row] if f else 0.0) for row, f in chosen])
    assert np.all(np.diff(at) >= 0) and np.diff(at).max() <= STEP_M * (1 + 1e-9)
    rows = {row for row, f in chosen if f == 0.0}
    assert {0, 399, 36, 37, 210, 211} <= rows and set(range(0, 400, 5)) <= rows
