"""The bridge to a real cell, without a ROS install: rosbag2 recordings of the UR driver
in (``lfd demo import-bag``), the driver's goals out (``lfd export --format ros2``).

The bags are real rosbag2 files (sqlite3 and MCAP, written by rosbags as the driver and
``ros2 bag record`` would: tests/ros2_bags.py) made from the first run's recorded demos;
the plan exported is the first run's verified plan. Everything a user types runs
through ``lfd``'s ``main`` in this process.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
import yaml

from lfd.cli import main
from tests.bad_inputs import state
from tests.ros2_bags import DriverRecording, import_options, write_driver_bag

# The round trips read and write a few 100 000 messages: one worker keeps the module's fixtures.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ros2")]

ROUND_TRIPS = {  # name -> (demo id, how the driver recorded it)
    # one topic for both arms (12 joints a message), IO at 10 Hz, the valves on pins 0 and 1
    "sqlite3, one topic, IO 10 Hz": (1, DriverRecording(storage="sqlite3", io_rate_hz=10.0, seed=1)),
    # each arm's driver in its namespace, its own IO controller at the CB3's control rate
    "mcap, per-arm topics, IO 125 Hz": (2, DriverRecording(storage="mcap", per_arm=True, io_rate_hz=125.0, seed=2)),
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("ros2")


@pytest.fixture(scope="module")
def db(nine_demos, folder):
    path = folder / "robot.db"
    shutil.copy(nine_demos, path)
    return path


@pytest.fixture(scope="module")
def originals(nine_demos):
    from lfd.database import RobotDatabase

    with RobotDatabase(nine_demos, read_only=True) as source:
        return {demo_id: source.demo(demo_id) for demo_id in (1, 2)}


def objects_scenario(demo, path):
    """A scenario that lays the parts where they lay at the demo's start (for --objects-from)."""
    parts = {o.name: {"xy": [o.position[0], o.position[1]], "yaw_deg": float(np.degrees(o.yaw)),
                      "z": o.position[2]} for o in demo.objects}
    path.write_text(yaml.safe_dump({"parts": parts}))
    return path


def newest_demo(db):
    from lfd.database import RobotDatabase

    with RobotDatabase(db, read_only=True) as database:
        last = max(d.id for d in database.demos())
        return last, database.demo(last)


@pytest.fixture(scope="module")
def imported(db, originals, folder):
    """Each round trip's bag written and imported: name -> dict(original, imported, bag, ...)."""
    out = {}
    for name, (demo_id, recording) in ROUND_TRIPS.items():
        original = originals[demo_id]
        bag = folder / f"demo{demo_id}_{recording.storage}"
        written = write_driver_bag(original, bag, recording)
        scenario = objects_scenario(original, folder / f"objects{demo_id}.yaml")
        argv = ["demo", "import-bag", str(bag), "--db", str(db), "--objects-from", str(scenario),
                "--teacher", original.teacher] + import_options(recording)
        assert main(argv) == 0
        new_id, demo = newest_demo(db)
        out[name] = dict(original=original, imported=demo, id=new_id, bag=bag, recording=recording, **written)
    return out


# -- the round trip -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ROUND_TRIPS))
def test_a_driver_bag_imports_to_the_recorded_joints(name, imported):
    """At our rate, the joints equal the recording within the linear interpolation's
    bound: h^2 / 8 times the largest joint acceleration, h the longest spacing of the
    driver's stamps (2 ms +- jitter)."""
    case = imported[name]
    original, demo = case["original"], case["imported"]
    assert demo.rate_hz == 125.0 and demo.seed is None and demo.teacher == original.teacher
    assert demo.meta["source"] == "rosbag2"
    assert len(demo.samples) == len(original.samples)
    assert np.max(np.abs(demo.times - (original.times - original.times[0]))) < 1e-9
    h = float(np.max(np.diff(case["stamps"])))
    assert h < 2e-3 + 2.5 * 2 * case["recording"].jitter_s + 1e-12
    for arm in ("left", "right"):
        spline = case["splines"][arm]
        # The spline's second derivative is piecewise linear: its largest value is at a knot.
        acceleration = float(np.max(np.abs(spline(spline.x, 2))))
        bound = acceleration * h**2 / 8
        error = float(np.max(np.abs(demo.joints(arm) - original.joints(arm))))
        print(f"{name}: {arm} arm: joints within {error:.3g} rad of the recording (bound {bound:.3g} rad: "
              f"h = {h * 1e3:.3f} ms, largest acceleration {acceleration:.3g} rad/s^2)")
        assert error <= bound + 1e-12
        assert error < 1e-4
        # The TCP is this cell's forward kinematics: as the recording's, within what the joints differ.
        assert np.max(np.linalg.norm(demo.tcp(arm)[:, :3] - original.tcp(arm)[:, :3], axis=1)) < 1e-4


@pytest.mark.parametrize("name", list(ROUND_TRIPS))
def test_grasps_and_releases_come_with_the_io_messages(name, imported):
    """Suction is held from the latest IO message: a switch is never early, and late by at
    most one IO period and the sample after it: here within one sample when the IO
    controller publishes at the control rate (125 Hz, half a period off the samples),
    within 0.1 s and a sample at 10 Hz."""
    case = imported[name]
    original, demo, recording = case["original"], case["imported"], case["recording"]
    sample = 1.0 / 125.0
    late_at_most = 1.0 / recording.io_rate_hz + sample + 1e-3
    for arm in ("left", "right"):
        before = original.suction_events(arm)
        after = demo.suction_events(arm)
        assert [on for _, on in after] == [on for _, on in before]
        late = np.array([t1 - (t0 - original.times[0]) for (t1, _), (t0, _) in zip(after, before)])
        print(f"{name}: {arm} switches late by {np.round(late * 1e3, 1).tolist()} ms")
        assert np.all(late >= -1e-9) and np.all(late <= late_at_most)
        if recording.io_rate_hz >= 125.0:
            assert np.all(late <= sample + 1e-9)  # within one sample


def test_bag_demos_segment_label_and_learn_as_the_originals(imported):
    from lfd.labeling import label_objects
    from lfd.segmentation import segment
    from lfd.task import learn_task

    for name, case in imported.items():
        original, demo = case["original"], case["imported"]
        before, after = segment(original), segment(demo)
        assert [(s.key, s.order) for s in after.subtasks] == [(s.key, s.order) for s in before.subtasks]
        for a, b in zip(after.subtasks, before.subtasks):
            assert 0 <= a.grasp - b.grasp <= 13 and 0 <= a.release - b.release <= 13, name  # the IO's delay
            assert abs(a.start - b.start) <= 13 and abs(a.stop - b.stop) <= 13, name
        labels = [(lab.pick_id, lab.pick, lab.place_id, lab.place, lab.relation) for lab in label_objects(demo, after)]
        assert labels == [(lab.pick_id, lab.pick, lab.place_id, lab.place, lab.relation)
                          for lab in label_objects(original, before)], name
    learned = learn_task({case["id"]: case["imported"] for case in imported.values()})
    expected = learn_task({k + 1: case["original"] for k, case in enumerate(imported.values())})
    assert not learned.disagreeing and learned.subtasks == expected.subtasks
    assert learned.order == ["left_1", "right_1", "left_2", "right_2"]


def test_a_bag_demo_is_what_the_demo_file_reader_gives(imported, folder):
    """Stored as an imported demo file would be: exported and read back (with the cell's
    checks), the same bits."""
    from lfd.demo import read_demo_file, write_demo_file
    from workcell import arm_kinematics, load_scenario

    demo = next(iter(imported.values()))["imported"]
    scenario = load_scenario()
    read = read_demo_file(write_demo_file(demo, folder / "bag_demo.csv"), kinematics=arm_kinematics(scenario.models),
                          assembly=scenario.assembly)
    assert np.array_equal(read.samples, demo.samples) and read.objects == demo.objects
    assert (read.teacher, read.seed, read.rate_hz) == (demo.teacher, demo.seed, demo.rate_hz)


# -- bags refused --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def excerpt(originals):
    """The first 12 s of demo 1 (the left arm's first grasp at 7.4 s): a valid demo, cheap to write."""
    demo = originals[1]
    return replace(demo, samples=demo.samples[demo.times - demo.times[0] <= 12.0])


@pytest.fixture(scope="module")
def small_db(folder):
    """A robot database with no demos: what a refused bag must leave as it was (small, so
    that comparing it before and after is quick)."""
    from lfd.database import RobotDatabase

    path = folder / "small.db"
    RobotDatabase(path).close()
    return path


def _refused(argv, db, capsys, *fragments) -> str:
    before = state(db)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, err
    assert state(db) == before
    return err


BAD_BAGS = {  # what the driver's recording did -> what the refusal names (the problem, then the fix)
    "no IO topic": (dict(without_io=True), [],
                    ["no topic /io_and_status_controller/io_states in the bag", "/joint_states (sensor_msgs/msg/JointState)",
                     "--io-topic"]),
    "one arm only": (dict(only_left=True), [],
                     ["no JointState on /joint_states names the right arm's joints", "right_shoulder_pan_joint",
                      "A demo needs both arms", "the other arm's joints only ('left_'): record both arms"]),
    "a gap of seconds": (dict(gap_s=(4.0, 6.5)), [],
                         ["a gap of 2.5 s in the left arm's joint states", "messages were lost", "record again"]),
    "a Panda's joints": (dict(only_left=True, names=[f"panda_joint{i}" for i in range(1, 8)]), [],
                         ["names the left arm's joints", "panda_joint1", "not a UR arm's joints",
                          "record the UR driver's joint states"]),
    "other prefixes": (dict(prefixes={"left": "arm_a_", "right": "arm_b_"}), [],
                       ["no JointState on /joint_states names the left arm's joints", "'arm_a_' or 'arm_b_'",
                        "--prefix-left"]),
    "stamps out of order": (dict(swap_at=700), [],
                            ["the left arm's joint states on /joint_states are out of order: message 701",
                             "record again from one driver"]),
    "a per-arm bag read as one topic": (dict(per_arm=True), [],
                                        ["no topic /joint_states in the bag", "/left/joint_states", "--topic"]),
    "the wrong pins": (dict(), ["--pin-left", "5", "--pin-right", "6"],
                       ["the suction never switches (left pin 5", "the outputs that switch in the bag are pins 0",
                        "--pin-left and --pin-right"]),
}


@pytest.mark.parametrize("case", list(BAD_BAGS))
def test_a_bad_bag_is_refused_with_the_problem_and_the_fix(case, excerpt, small_db, folder, capsys):
    db = small_db
    how, options, fragments = BAD_BAGS[case]
    bag = folder / f"bad_{case.replace(' ', '_').replace(chr(39), '')}"
    write_driver_bag(excerpt, bag, DriverRecording(**how))
    _refused(["demo", "import-bag", str(bag), "--db", str(db)] + options, db, capsys, str(bag), *fragments)


def test_what_is_not_a_bag_is_refused(folder, small_db, capsys):
    db = small_db
    empty = folder / "not_a_bag"
    empty.mkdir()
    _refused(["demo", "import-bag", str(empty), "--db", str(db)], db, capsys, "not a rosbag2 lfd can read",
             "give the folder 'ros2 bag record' wrote")
    text = folder / "demo.mcap"
    text.write_text("# lfd-demo 1\n")
    _refused(["demo", "import-bag", str(text), "--db", str(db)], db, capsys, "not a rosbag2 lfd can read")
    _refused(["demo", "import-bag", str(folder / "missing"), "--db", str(db)], db, capsys, "no such file or folder")


def test_contradicting_options_are_refused(folder, small_db, capsys):
    db = small_db
    _refused(["demo", "import-bag", str(folder), "--db", str(db), "--topic-left", "/left/joint_states"], db, capsys,
             "give both --topic-left and --topic-right")
    _refused(["demo", "import-bag", str(folder), "--db", str(db), "--pin-right", "0"], db, capsys,
             "both arms' suction is pin 0", "--pin-left, --pin-right")


def test_the_same_bag_twice_is_refused_as_a_duplicate(excerpt, small_db, folder, capsys):
    db = small_db
    bag = folder / "excerpt"
    write_driver_bag(excerpt, bag, DriverRecording(storage="mcap"))
    assert main(["demo", "import-bag", str(bag), "--db", str(db)]) == 0
    _, demo = newest_demo(db)
    assert demo.teacher == "excerpt" and len(demo.samples) == len(excerpt.samples)
    _refused(["demo", "import-bag", str(bag), "--db", str(db)], db, capsys, "already demo")


# -- conventions ----------------------------------------------------------------------------------

# ur_description's UR10 (Universal_Robots_ROS2_Description, config/ur10/default_kinematics.yaml):
# each joint's origin in its parent (x, y, z, roll, pitch, yaw); every joint turns about its z.
UR_DESCRIPTION_UR10 = [(0, 0, 0.1273, 0, 0, 0), (0, 0, 0, 1.570796327, 0, 0), (-0.612, 0, 0, 0, 0, 0),
                       (-0.5723, 0, 0.163941, 0, 0, 0), (0, -0.1157, -2.373046667922381e-11, 1.570796327, 0, 0),
                       (0, 0.0922, -1.891053610911353e-11, 1.570796326589793, np.pi, np.pi)]


def test_joint_angles_are_the_drivers_and_only_the_base_frame_turns():
    """ur_description's chain (its base_link -> base_link_inertia turned by pi about z,
    the joints, flange, tool0) at the same joint values equals ours (DH base -> tool0)
    turned by pi about z: the joint zeros and signs are UR's, nothing to convert."""
    from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

    from models.generate_ur10 import JOINTS
    from workcell import arm_kinematics, load_scenario
    from workcell.ros2_types import UR_JOINTS, joint_names

    assert list(UR_JOINTS) == JOINTS and joint_names("left_")[0] == "left_shoulder_pan_joint"

    def origin(xyz, rpy):
        return RigidTransform(RollPitchYaw(*rpy), list(xyz))

    def ur_description(q):
        X = origin((0, 0, 0), (0, 0, np.pi))
        for (x, y, z, *rpy), angle in zip(UR_DESCRIPTION_UR10, q):
            X = X @ origin((x, y, z), rpy) @ RigidTransform(RotationMatrix.MakeZRotation(angle), [0, 0, 0])
        return X @ origin((0, 0, 0), (0, -np.pi / 2, -np.pi / 2)) @ origin((0, 0, 0), (np.pi / 2, 0, np.pi / 2))

    arm = arm_kinematics(load_scenario().models)["left"]
    turned = RigidTransform(RotationMatrix.MakeZRotation(np.pi), [0, 0, 0])
    for q in np.random.default_rng(0).uniform(-np.pi, np.pi, (20, 6)):
        arm.plant.SetPositions(arm.context, q)
        ours = arm.tool0.CalcPose(arm.context, arm.base)
        assert np.max(np.abs(ur_description(q).GetAsMatrix4() - (turned @ ours).GetAsMatrix4())) < 1e-8


def test_the_ur_msgs_types_are_registered():
    from workcell.ros2_types import typestore

    store = typestore()
    request = store.types["ur_msgs/srv/SetIO_Request"](fun=1, pin=0, state=1.0)
    assert request.FUN_SET_DIGITAL_OUT == 1 and request.STATE_ON == 1 and request.PIN_TOOL_DOUT1 == 17
    raw = store.serialize_cdr(request, "ur_msgs/srv/SetIO_Request")
    assert store.deserialize_cdr(raw, "ur_msgs/srv/SetIO_Request").pin == 0
    fields = store.types["ur_msgs/msg/IOStates"].__dataclass_fields__
    assert list(fields)[:5] == ["digital_in_states", "digital_out_states", "flag_states", "analog_in_states",
                                "analog_out_states"]
    assert store.types["ur_msgs/msg/Analog"].VOLTAGE == 1


# -- export ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def plan_folder(first_run, folder):
    """The first run's verified (and executed) plan: a copy to read."""
    run_folder, run = first_run
    assert run.returncode in (0, 1), run.stderr[-3000:]
    target = folder / "plan"
    shutil.copytree(run_folder / "out" / "plan", target)
    assert json.loads((target / "verification.json").read_text())["passed"]
    return target


@pytest.fixture(scope="module")
def exported(plan_folder, folder):
    out = folder / "ros2"
    assert main(["export", "--plan", str(plan_folder), "--format", "ros2", "--out", str(out)]) == 0
    return out


def _stored(plan_folder) -> list:
    """Per subtask (key, arm, times, q, events, the verified trajectory) as the plan stores it."""
    from pydrake.trajectories import PiecewisePolynomial

    out = []
    with np.load(plan_folder / "plan.npz") as data:
        meta = json.loads(str(data["meta"]))
        for k, m in enumerate(meta["motions"]):
            t, q = data[f"s{k}_t"], data[f"s{k}_q"]
            out.append((m["key"], m["arm"], t, q, data[f"s{k}_events"],
                        PiecewisePolynomial.CubicShapePreserving(t, q.T, True)))
    return out


def _check_points(times_from_start, positions, velocities, stored, lead_in):
    """The goal's points are samples of the verified trajectory, ``lead_in`` late: times to
    the microsecond, positions and velocities as the plan has them there (to the digits
    written); the controller's interpolation between them is the verified trajectory
    within the deviation the export measured."""
    from verify.ros2_export import _hermite

    key, arm, t, q, events, trajectory = stored
    times = np.asarray(times_from_start) - lead_in
    index = np.searchsorted(t, times - 1e-6)
    assert np.max(np.abs(t[index] - times)) < 1e-6 and index[0] == 0 and index[-1] == len(t) - 1
    assert np.max(np.abs(positions - q[index])) < 1e-9
    expected = trajectory.derivative(1).vector_values(t[index]).T
    expected[-1] = 0.0
    assert np.max(np.abs(velocities - expected)) < 1e-6 * max(1.0, np.max(np.abs(expected)))
    assert np.all(velocities[-1] == 0.0)
    at = np.r_[t, (t[:-1] + t[1:]) / 2]
    truth = trajectory.vector_values(at).T
    return float(np.max(np.abs(_hermite(t[index], positions, velocities, at) - truth)))


def test_the_exported_bag_is_the_verified_plan(exported, plan_folder):
    from rosbags.rosbag2 import Reader

    from workcell.ros2_types import typestore

    store = typestore()
    steps = yaml.safe_load((exported / "steps.yaml").read_text())
    stored = _stored(plan_folder)
    assert steps["order"] == [s[0] for s in stored]
    trajectories, switches = {arm: [] for arm in ("left", "right")}, {arm: [] for arm in ("left", "right")}
    with Reader(exported / "bag") as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            "/lfd/left/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
            "/lfd/right/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
            "/lfd/left/set_io": "ur_msgs/srv/SetIO_Request", "/lfd/right/set_io": "ur_msgs/srv/SetIO_Request"}
        for connection, timestamp, raw in reader.messages():
            message = store.deserialize_cdr(raw, connection.msgtype)
            arm = connection.topic.split("/")[2]
            (trajectories if connection.msgtype.endswith("JointTrajectory") else switches)[arm].append(
                (timestamp, message))
    starts = []
    for step, s in zip(steps["steps"], stored):
        timestamp, message = trajectories[s[1]].pop(0)
        starts.append(timestamp)
        assert list(message.joint_names) == [f"{s[1]}_{j}" for j in (
            "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
            "wrist_3_joint")]
        assert (message.header.stamp.sec, message.header.stamp.nanosec) == (0, 0)  # start when received
        times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in message.points])
        error = _check_points(times, np.array([p.positions for p in message.points]),
                              np.array([p.velocities for p in message.points]), s, step["lead_in_s"])
        assert error <= step["max_interpolation_error_rad"] + 1e-12 and error < 1e-4
        for (when, on) in ((s[4][0], True), (s[4][1], False)):
            switch_time, request = switches[s[1]].pop(0)
            assert abs((switch_time - timestamp) * 1e-9 - (step["lead_in_s"] + when)) < 1e-6
            assert (request.fun, request.pin, request.state) == (1, {"left": 0, "right": 1}[s[1]], 1.0 if on else 0.0)
    assert not any(trajectories.values()) and not any(switches.values())
    assert starts == sorted(starts)


def test_the_yaml_goals_are_the_verified_plan_and_the_controller_takes_them(exported, plan_folder):
    """Each goal as joint_trajectory_controller's validate_trajectory_msg checks it (its
    joints, times strictly increasing, the last point at rest, no efforts), small enough
    for one shell argument, and the verified plan (the points and the interpolation)."""
    steps = yaml.safe_load((exported / "steps.yaml").read_text())
    errors = []
    for step, s in zip(steps["steps"], _stored(plan_folder)):
        key, arm, t, q, events, trajectory = s
        assert step["action"] == f"/{arm}/scaled_joint_trajectory_controller/follow_joint_trajectory"
        path = exported / step["goal"]
        assert path.stat().st_size < 128 * 1024  # MAX_ARG_STRLEN: "$(cat file)" is one argument
        goal = yaml.safe_load(path.read_text())
        assert list(goal) == ["trajectory"] and set(goal["trajectory"]) == {"joint_names", "points"}
        names, points = goal["trajectory"]["joint_names"], goal["trajectory"]["points"]
        assert names == [f"{arm}_{j}" for j in ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                                "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")]
        assert all(set(p) == {"positions", "velocities", "time_from_start"} for p in points)
        assert all(isinstance(v, float) for p in points for v in p["positions"] + p["velocities"])
        assert all(0 <= p["time_from_start"]["nanosec"] < 10**9 for p in points)
        times = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in points])
        assert np.all(np.diff(times) > 0) and times[0] == step["lead_in_s"] > 0
        positions = np.array([p["positions"] for p in points])
        velocities = np.array([p["velocities"] for p in points])
        assert positions.shape == velocities.shape == (len(points), 6) == (step["points"], 6)
        assert np.all(np.abs(velocities[-1]) <= np.finfo(np.float32).eps)
        assert positions[0].tolist() == step["start_positions"]
        error = _check_points(times, positions, velocities, s, step["lead_in_s"])
        assert error <= step["max_interpolation_error_rad"] + 1e-12 and error < 1e-4
        errors.append(error)
        io = yaml.safe_load((exported / step["io"]).read_text())["requests"]
        assert [(r["request"]["fun"], r["request"]["pin"], r["request"]["state"]) for r in io] == \
            [(1, {"left": 0, "right": 1}[arm], 1.0), (1, {"left": 0, "right": 1}[arm], 0.0)]
        assert [r["service"] for r in io] == ["/io_and_status_controller/set_io"] * 2
        due = [r["due"]["sec"] + r["due"]["nanosec"] * 1e-9 for r in io]
        assert due == pytest.approx([step["lead_in_s"] + e for e in events], abs=1e-6)
        assert [r["due_s"] for r in io] == pytest.approx(due, abs=1e-9)
    print(f"goals: {[step['points'] for step in steps['steps']]} points, the controller's interpolation within "
          f"{max(errors):.2g} rad of the verified trajectories")


def _reseal(folder):
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files_sha256"] = {name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
                                for name in manifest["files_sha256"]}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def test_an_unverified_or_tampered_plan_is_not_exported(plan_folder, tmp_path, capsys):
    def refused(folder, *fragments):
        out = tmp_path / f"out_{folder.name}"
        capsys.readouterr()
        assert main(["export", "--plan", str(folder), "--format", "ros2", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and not out.exists(), err
        for fragment in fragments:
            assert fragment in err, err

    tampered = tmp_path / "tampered"
    shutil.copytree(plan_folder, tampered)
    data = dict(np.load(tampered / "plan.npz"))
    data["s0_q"] = data["s0_q"] + 0.01
    np.savez_compressed(tampered / "plan.npz", **data)
    refused(tampered, "plan.npz is not the file that was verified", "plan again")
    unverified = tmp_path / "unverified"
    shutil.copytree(plan_folder, unverified)
    report = json.loads((unverified / "verification.json").read_text())
    report["subtasks"][1]["passed"] = False
    (unverified / "verification.json").write_text(json.dumps(report))
    _reseal(unverified)
    refused(unverified, f"verification did not pass {report['subtasks'][1]['key']}", "may not be exported")
    refused(tmp_path, "no plan there (no manifest.json); run 'lfd plan --out")
