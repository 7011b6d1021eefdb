"""Simulated kinesthetic demonstrations, the robot database, and the demo file format."""

import math
import signal
import sqlite3
import subprocess
import time

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from test_ur10_model import dh_transform

from lfd.database import MIGRATIONS, DatabaseError, RobotDatabase
from lfd.demo import COLUMNS, DemoFileError, read_demo_file, write_demo_file
from lfd.recording import demo_seed, record_demo, teacher_for
from tests.bad_inputs import run_lfd
from tests.conftest import LFD
from workcell import ARMS, arm_kinematics

pytestmark = pytest.mark.slow

# Where the torso mounts each arm (models/cell/dual_ur10.dmd.yaml) and where the TCP sits on
# tool0 (models/suction_gripper): written out here to check the recording independently.
MOUNT = {"left": RigidTransform(RotationMatrix.MakeZRotation(math.pi), [0.10, 0.30, 1.00]),
         "right": RigidTransform(RotationMatrix.MakeZRotation(math.pi), [0.10, -0.30, 1.00])}
TCP_ON_TOOL0 = RigidTransform([0.0, 0.0, 0.12])


@pytest.fixture(scope="module")
def db(nine_demos, tmp_path_factory):
    """A copy of the nine demos' database: these tests add to it, the others must not see that."""
    path = tmp_path_factory.mktemp("demos_copy") / "robot.db"
    path.write_bytes(nine_demos.read_bytes())
    with RobotDatabase(path) as database:
        yield database


@pytest.fixture(scope="module")
def demos(db):
    return [db.demo(info.id) for info in db.demos()]


def test_nine_demos_by_three_teachers(db, demos):
    assert len(demos) == 9
    assert [d.teacher for d in demos] == ["anna", "ben", "chris"] * 3
    assert len({d.seed for d in demos}) == 9


def test_each_demo_grasps_and_releases_four_parts_in_the_taught_order(demos):
    for demo in demos:
        events = sorted((t, arm, on) for arm in ARMS for t, on in demo.suction_events(arm))
        assert [(arm, on) for _, arm, on in events] == [
            ("left", True), ("left", False), ("right", True), ("right", False)] * 2
        # The cup really held the part it was meant to, from On to Off.
        held = {arm: [p for p, _, _ in demo.meta["held"][arm]] for arm in ARMS}
        assert held == {"left": ["top_part", "left_side_part"],
                        "right": ["black_part", "right_side_part"]}
        # Idle at the start and the end, as people do.
        assert events[0][0] > 0.2 and demo.times[-1] - events[-1][0] > 1.0


def test_recorded_tcp_is_forward_kinematics_of_recorded_joints(demos):
    for demo in demos[:3]:
        for arm in ARMS:
            q, tcp = demo.joints(arm), demo.tcp(arm)
            for row in range(0, len(q), 97):
                T = MOUNT[arm].GetAsMatrix4() @ dh_transform(q[row]) @ TCP_ON_TOOL0.GetAsMatrix4()
                assert np.linalg.norm(T[:3, 3] - tcp[row, :3]) < 1e-9
                qx, qy, qz, qw = tcp[row, 3:]
                R = RotationMatrix(Quaternion(qw, qx, qy, qz)).matrix()
                assert np.linalg.norm(R - T[:3, :3]) < 1e-9
            # One quaternion hemisphere across the demo (no sign flips between samples).
            assert np.all(np.sum(tcp[1:, 3:] * tcp[:-1, 3:], axis=1) > 0)


def test_demos_differ_as_the_teacher_styles_say(demos):
    def by(teacher, value):
        return [value(d) for d in demos if d.teacher == teacher]

    duration = lambda d: d.duration  # noqa: E731
    assert max(by("ben", duration)) < min(by("anna", duration))  # ben is quick
    placement = lambda d: np.mean(list(d.meta["placement_error_mm"].values()))  # noqa: E731
    assert np.mean(by("anna", placement)) < np.mean(by("chris", placement))  # anna is precise
    assert max(max(d.meta["placement_error_mm"].values()) for d in demos) < 15.0

    def tremor(d):
        """RMS of the TCP's 5-15 Hz content while the left arm moves."""
        p = d.tcp("left")[:, :3]
        moving = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-5
        smooth = np.apply_along_axis(lambda x: np.convolve(x, np.ones(25) / 25, "same"), 0, p)
        return np.sqrt(np.mean(np.sum((p - smooth)[1:][moving] ** 2, axis=1)))

    assert np.mean(by("anna", tremor)) < np.mean(by("chris", tremor))
    # The parts start near, not exactly at, the scene's poses.
    starts = np.array([[o.position[:2] for o in d.objects] for d in demos])
    spread = starts.std(axis=0)
    assert np.all(spread > 0.002) and np.all(spread < 0.03)
    # Mistakes are recorded with the demo: some demos carry one, most do not.
    mistakes = [s["mistake"] for d in demos for s in d.meta["script"]["subtasks"]]
    assert mistakes.count(None) > len(mistakes) / 2


@pytest.mark.long
def test_the_same_seed_gives_the_same_demo(default_scenario, demos):
    again = record_demo(default_scenario, teacher_for(1), demo_seed(0, 1))
    assert np.array_equal(again.samples, demos[1].samples)
    assert again.objects == demos[1].objects


def test_export_then_import_round_trips_bit_for_bit(db, demos, tmp_path, default_scenario):
    path = write_demo_file(demos[2], tmp_path / "demo.csv")
    kinematics = arm_kinematics(default_scenario.models)
    back = read_demo_file(path, kinematics=kinematics)
    assert back.samples.tobytes() == demos[2].samples.tobytes()
    assert (back.teacher, back.seed, back.rate_hz) == (demos[2].teacher, demos[2].seed, demos[2].rate_hz)
    assert back.objects == demos[2].objects and back.meta == demos[2].meta
    new_id = db.add_demo(back, source=str(path), origin="imported")
    again = write_demo_file(db.demo(new_id), tmp_path / "again.csv")
    assert again.read_bytes() == path.read_bytes()


def _edit(text, column=None, row=0, value=None, drop_column=None):
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    columns = lines[header].split(",")
    if drop_column is not None:
        k = columns.index(drop_column)
        lines = lines[:header] + [",".join(v for j, v in enumerate(line.split(",")) if j != k)
                                  for line in lines[header:-1]] + lines[-1:]
    if column is not None:
        values = lines[header + 1 + row].split(",")
        values[columns.index(column)] = value
        lines[header + 1 + row] = ",".join(values)
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def demo_text(demos, tmp_path_factory):
    return write_demo_file(demos[1], tmp_path_factory.mktemp("file") / "demo.csv").read_text()


def _malformed(text):
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    q = COLUMNS.index("left_qw")
    suction = [COLUMNS.index(f"{arm}_suction") for arm in ARMS]
    t_backwards = lines[header + 11].split(",")[0]

    def no_switch():
        rows = [line.split(",") for line in lines[header + 1:-1]]
        for row in rows:
            for k in suction:
                row[k] = "0"
        return "\n".join(lines[:header + 1] + [",".join(r) for r in rows] + lines[-1:]) + "\n"

    return {
        "missing column": (_edit(text, drop_column="right_qw"), "missing column 'right_qw'"),
        "NaN": (_edit(text, column="left_q3", row=40, value="nan"), "left_q3 is nan"),
        "non-unit quaternion": (_edit(text, column="left_qw", row=7, value="0.5"),
                                "left TCP quaternion has norm"),
        "time backwards": (_edit(text, column="t", row=20, value=t_backwards), "time goes backwards"),
        "suction never switching": (no_switch(), "suction never switches"),
        "wrong arm count": (text.replace('# arms: ["left", "right"]', '# arms: ["left", "middle", "right"]'),
                            "this cell has two arms"),
        "truncated": ("\n".join(lines[: len(lines) // 2]) + "\n", "truncated"),
        "truncated mid-line": (text[: len(text) // 2], "truncated"),
        "not a demo": ("name,age\nanna,34\n", "not an lfd demo file"),
        "binary": (None, "not an lfd demo file"),
    }, q


@pytest.mark.parametrize("case", ["missing column", "NaN", "non-unit quaternion", "time backwards",
                                  "suction never switching", "wrong arm count", "truncated",
                                  "truncated mid-line", "not a demo", "binary"])
def test_malformed_import_is_refused_and_changes_nothing(case, demo_text, nine_demos, tmp_path, capsys):

    cases, _ = _malformed(demo_text)
    text, expected = cases[case]
    path = tmp_path / "bad.csv"
    if text is None:
        path.write_bytes(bytes(range(256)) * 4)
    else:
        path.write_text(text)
    before = sqlite3.connect(nine_demos).execute(
        "SELECT (SELECT COUNT(*) FROM demos), (SELECT COUNT(*) FROM scenes)").fetchone()
    status, _, err = run_lfd(["demo", "import", "--db", nine_demos, path], capsys)
    assert status == 2
    assert expected in err, err
    after = sqlite3.connect(nine_demos).execute(
        "SELECT (SELECT COUNT(*) FROM demos), (SELECT COUNT(*) FROM scenes)").fetchone()
    assert after == before


@pytest.mark.long
def test_a_file_cut_anywhere_is_called_truncated(demo_text, tmp_path):
    # Every cut in the samples: mid-number, after a comma, before a newline, mid-header line.
    lines = demo_text.splitlines(keepends=True)
    header = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    start = sum(len(line) for line in lines[:header + 1])
    row = lines[header + 5]
    at_row = start + sum(len(line) for line in lines[header + 1:header + 5])
    cuts = [at_row + j for j in range(1, len(row))] + list(range(start + 1, len(demo_text) - len(lines[-1]), 997))
    path = tmp_path / "cut.csv"
    for cut in cuts:
        path.write_text(demo_text[:cut])
        with pytest.raises(DemoFileError, match="truncated"):
            read_demo_file(path)


def test_a_demo_from_another_tool_is_refused(demo_text, tmp_path, default_scenario):
    lines = demo_text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    k = lines[header].split(",").index("left_z")
    rows = [line.split(",") for line in lines[header + 1:-1]]
    for row in rows:
        row[k] = repr(float(row[k]) + 0.05)  # a 5 cm longer tool
    path = tmp_path / "other_tool.csv"
    path.write_text("\n".join(lines[:header + 1] + [",".join(r) for r in rows] + lines[-1:]) + "\n")
    kinematics = arm_kinematics(default_scenario.models)
    with pytest.raises(DemoFileError, match="another tool or mount"):
        read_demo_file(path, kinematics=kinematics)


def test_a_failed_write_leaves_the_database_as_it_was(tmp_path, demos):
    with RobotDatabase(tmp_path / "robot.db") as database:
        database.add_demo(demos[0], source="test")
        broken = type(demos[0])(**{**demos[0].__dict__, "meta": {"not json": object()}})
        with pytest.raises(TypeError):
            database.add_demo(broken, source="test")
        assert database.count("demos") == 1 and database.count("scenes") == 1


def test_schema_versions(tmp_path):
    path = tmp_path / "robot.db"
    with RobotDatabase(path) as database:
        assert database.schema_version == len(MIGRATIONS)
    connection = sqlite3.connect(path)
    connection.execute(f"PRAGMA user_version = {len(MIGRATIONS) + 1}")
    connection.commit()
    with pytest.raises(DatabaseError, match="newer than this lfd"):
        RobotDatabase(path)
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(DatabaseError, match="not a robot database"):
        RobotDatabase(junk)


@pytest.mark.long
def test_a_killed_recording_keeps_every_finished_demo(tmp_path):
    path = tmp_path / "robot.db"
    process = subprocess.Popen([*LFD, "demo", "record", "--db", str(path),
                                "--count", "3", "--seed", "5"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # A condition wait: a demo takes half a minute alone, minutes on a loaded machine.
        deadline = time.monotonic() + 540
        while time.monotonic() < deadline:
            if path.exists():
                try:
                    if sqlite3.connect(path, timeout=1).execute("SELECT COUNT(*) FROM demos").fetchone()[0] >= 1:
                        break
                except sqlite3.OperationalError:
                    pass  # the schema is being created
            time.sleep(0.2)
        else:
            pytest.fail("the first demo was never stored")
        time.sleep(2.0)  # well into the second demo
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        process.kill()
    connection = sqlite3.connect(path)
    assert connection.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with RobotDatabase(path) as database:
        infos = database.demos()
        assert 1 <= len(infos) < 3
        for info in infos:
            demo = database.demo(info.id)
            assert len(demo.samples) == info.n_samples
            assert len(demo.suction_events("left")) == 4


def test_demos_recorded_after_a_delete_are_new_ones(nine_demos, tmp_path):
    """A deleted or disabled demo is neither recorded again nor does a stored one get a
    twin: the next demos of the session are those after the last one stored."""
    from lfd.recording import next_indices

    path = tmp_path / "robot.db"
    path.write_bytes(nine_demos.read_bytes())
    with RobotDatabase(path) as database:
        first = database.demos()[0]
        database.delete_demos([database.demos()[4].id])
        database.set_demos_enabled([first.id], False)
        stored = {d.seed for d in database.demos(include_disabled=True)}
    assert len(stored) == 8
    indices = next_indices(stored, 0, 2)
    assert list(indices) == [9, 10]
    assert not {demo_seed(0, i) for i in indices} & stored
    assert [teacher_for(i).name for i in indices] == [teacher_for(0).name, teacher_for(1).name]
