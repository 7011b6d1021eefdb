"""High-level learning: segmentation, object labeling, the learned task, the sequence library."""

import json
import re
from dataclasses import replace

import numpy as np
import pytest
from pydrake.math import RigidTransform

from lfd.database import RobotDatabase
from lfd.demo import COLUMNS, Demo
from lfd.labeling import LabelingError, label_objects
from lfd.segmentation import SegmentationError, segment
from lfd.sequences import SequenceError, SequenceLibrary
from lfd.task import learn_task
from lfd.teachers import RATE_HZ, TEACHERS, script_demo
from tests.bad_inputs import run_lfd
from workcell import ARMS, arm_kinematics
from workcell.arm_poses import REST
from workcell.assembly import SubtaskSpec
from workcell.objects import scene_objects
from workcell.poses import rows_from_poses

LEARNED = ["left_1", "right_1", "left_2", "right_2"]
PICKS = {"left_1": "top_part", "right_1": "black_part", "left_2": "left_side_part",
         "right_2": "right_side_part"}
SWITCH_TOLERANCE = 2  # samples: grasp and release against where the suction switched
# Start and stop against the teacher's guidance, samples (0.15 s): guidance begins and
# ends in minimum-jerk moves whose first and last 0.1 s cover well under a millimetre.
MOTION_TOLERANCE = 19
REST_TOLERANCE = 0.002  # m: outside its subtasks an arm's TCP stays this close to rest


# -- the nine recorded demos ------------------------------------------------------------

@pytest.fixture(scope="module")
def recorded(nine_demos):
    with RobotDatabase(nine_demos) as db:
        return {d.id: db.demo(d.id) for d in db.demos()}


def true_switches(demo, arm):
    """Sample indices where the recorded suction really switched On and Off."""
    on = demo.suction(arm)
    edges = np.flatnonzero(on[1:] != on[:-1]) + 1
    return list(zip(edges[::2], edges[1::2]))


def check_against_recording(demo, segmentation, shift=0):
    """Every boundary where the demo's suction and the teacher's script put it."""
    script = demo.meta["script"]["subtasks"]
    assert [s.key for s in segmentation.subtasks] == LEARNED
    assert [s.arm for s in segmentation.subtasks] == [s["arm"] for s in script]
    for arm in ARMS:
        for subtask, (on, off) in zip(segmentation.for_arm(arm), true_switches(demo, arm)):
            assert abs(subtask.grasp - shift - on) <= SWITCH_TOLERANCE
            assert abs(subtask.release - shift - off) <= SWITCH_TOLERANCE
    for subtask, truth in zip(segmentation.subtasks, script):
        assert abs((subtask.start - shift) - truth["t_start"] * demo.rate_hz) <= MOTION_TOLERANCE
        assert abs((subtask.stop - shift) - truth["t_end"] * demo.rate_hz) <= MOTION_TOLERANCE
        assert subtask.start < subtask.grasp < subtask.release < subtask.stop


def check_rest(demo, segmentation):
    """Outside its subtasks an arm rests: its TCP stays where it started."""
    for arm in ARMS:
        moving = np.zeros(len(demo.times), dtype=bool)
        for subtask in segmentation.for_arm(arm):
            moving[subtask.start: subtask.stop + 1] = True
        resting = demo.tcp(arm)[~moving, :3]
        assert np.max(np.linalg.norm(resting - demo.tcp(arm)[0, :3], axis=1)) < REST_TOLERANCE


@pytest.mark.slow
def test_nine_demos_are_segmented_and_labelled(recorded):
    assert len(recorded) >= 9 and {d.teacher for d in recorded.values()} == set(TEACHERS)
    for demo_id, demo in recorded.items():
        segmentation = segment(demo)
        check_against_recording(demo, segmentation)
        check_rest(demo, segmentation)
        labels = label_objects(demo, segmentation)
        assert [(lab.pick_id, lab.pick) for lab in labels] == [
            ("left_pick_1", "top_part"), ("right_pick_1", "black_part"),
            ("left_pick_2", "left_side_part"), ("right_pick_2", "right_side_part")]
        assert [lab.place_id for lab in labels] == ["left_place_1", "right_place_1", "left_place_2",
                                                    "right_place_2"]
        assert {lab.place for lab in labels} == {"base_part"}
        assert [lab.relation for lab in labels] == ["on", "beside", "beside", "beside"]
        # The part was let go where the plant says it ended up (it drops 1-3 mm).
        for lab in labels:
            held = [h for h in demo.meta["held"][lab.subtask.arm] if h[0] == lab.pick]
            assert held, f"demo {demo_id}: the cup never held {lab.pick}"


@pytest.mark.slow
def test_the_learned_task_of_the_nine_demos(recorded):
    task = learn_task(recorded)
    assert task.order == LEARNED and not task.disagreeing and len(task.demos) == len(recorded)
    assert {s.key: s.pick for s in task.subtasks} == PICKS
    assert task.object_ids()["base_part"] == ["left_place_1", "right_place_1", "left_place_2", "right_place_2"]
    assert all(not s.depends_on for s in task.subtasks)  # all placed on or next to the base


def with_chatter(demo, rng, burst=5):
    """The demo's suction bouncing for ``burst`` samples after every switch, and a few
    single-sample glitches while it is steady."""
    samples = demo.samples.copy()
    for arm in ARMS:
        column = COLUMNS.index(f"{arm}_suction")
        on = samples[:, column].copy()
        edges = np.flatnonzero(on[1:] != on[:-1]) + 1
        for edge in edges:
            for k in range(1, burst, 2):
                samples[edge + k, column] = 1 - on[edge]
        # Steady: at least 0.2 s from a real switch (a flip closer than 0.1 s to one is
        # chatter of that switch, by the segmentation's rule).
        steady = [i for i in range(1, len(on) - 1) if np.all(np.abs(edges - i) > 0.2 * demo.rate_hz)]
        for i in rng.choice(steady, 4, replace=False):
            samples[i, column] = 1 - on[i]
    return replace(demo, samples=samples)


def with_idle(demo, rng, before=4.0, after=6.0, noise=5e-5):
    """The demo with the robot standing still before and after, encoders a little noisy."""
    n_before, n_after = int(before * demo.rate_hz), int(after * demo.rate_hz)
    head = np.repeat(demo.samples[:1], n_before, axis=0)
    tail = np.repeat(demo.samples[-1:], n_after, axis=0)
    samples = np.vstack([head, demo.samples, tail])
    for arm in ARMS:
        i = COLUMNS.index(f"{arm}_x")
        samples[:, i: i + 3] += rng.normal(0.0, noise, (len(samples), 3))
    samples[:, 0] = np.arange(len(samples)) / demo.rate_hz
    return replace(demo, samples=samples), n_before


@pytest.mark.slow
def test_chatter_and_idle_time_do_not_move_the_boundaries(recorded):
    rng = np.random.default_rng(0)
    for demo in recorded.values():
        chattering = with_chatter(demo, rng)
        assert np.count_nonzero(chattering.samples[:, 27:] != demo.samples[:, 27:]) > 8
        segmentation = segment(chattering)
        check_against_recording(demo, segmentation)
        assert any("chattering" in note for note in segmentation.notes)
        idle, shift = with_idle(chattering, rng)
        segmentation = segment(idle)
        check_against_recording(demo, segmentation, shift=shift)
        check_rest(idle, segmentation)


# -- fast checks on scripted demos (the teacher's path without the simulator) -------------

def scripted_demo(default_station, assembly, teacher, seed, sequence=None) -> Demo:
    """A demo straight from a teacher's script: TCP paths and suction, no physics."""
    rng = np.random.default_rng(seed)
    context = default_station.create_context()
    poses = {name: default_station.part_pose(context, name) for name in default_station.part_bodies}
    kinematics = arm_kinematics(default_station.scenario.models)
    rest = {arm: kinematics[arm].tcp_pose(REST[arm]) for arm in ARMS}
    script = script_demo(TEACHERS[teacher], assembly, poses, rest_tcp=rest, rng=rng,
                         table_top_z=default_station.table_top_z, sequence=sequence)
    n = len(script.times)
    samples = np.zeros((n, len(COLUMNS)))
    samples[:, 0] = script.times
    for arm in ARMS:
        i = COLUMNS.index(f"{arm}_x")
        samples[:, i: i + 7] = rows_from_poses(script.tcp[arm])
        column = COLUMNS.index(f"{arm}_suction")
        for t, who, on in script.suction:
            if who == arm:
                samples[script.times >= t - 1e-9, column] = float(on)
    return Demo(teacher=teacher, seed=seed, rate_hz=RATE_HZ, samples=samples,
                objects=scene_objects(default_station, context), meta={"script": script.summary()})


@pytest.fixture(scope="module")
def stacking(default_scenario):
    """The assembly with the black part stacked on the top part (which lies on the base)."""
    assembly = default_scenario.assembly
    goal = dict(assembly.goal)
    goal["black_part"] = RigidTransform([0.0, 0.0, 0.02 + 0.02 + 0.025])
    return replace(assembly, goal=goal)


@pytest.fixture(scope="module")
def stacking_task(default_station, stacking):
    demos = {k + 1: scripted_demo(default_station, stacking, teacher, k)
             for k, teacher in enumerate(["anna", "ben", "chris", "anna"])}
    return learn_task(demos)


def test_a_dependency_the_demos_show_is_learned(stacking_task):
    task = stacking_task
    assert task.order == LEARNED
    black = task.subtask("right_1")
    assert (black.place, black.relation, black.depends_on) == ("top_part", "on", ("left_1",))
    assert task.object_ids()["top_part"] == ["left_pick_1", "right_place_1"]


def test_demos_in_another_order_are_reported_not_merged(default_station, default_scenario):
    assembly = default_scenario.assembly
    other = [SubtaskSpec("black_part", "right"), SubtaskSpec("top_part", "left"),
             SubtaskSpec("left_side_part", "left"), SubtaskSpec("right_side_part", "right")]
    demos = {1: scripted_demo(default_station, assembly, "anna", 1),
             2: scripted_demo(default_station, assembly, "ben", 2, sequence=other),
             3: scripted_demo(default_station, assembly, "chris", 3)}
    task = learn_task(demos)
    assert task.order == LEARNED and [d.demo_id for d in task.demos] == [1, 3]
    assert list(task.disagreeing) == [2] and "differs" in task.disagreeing[2]


def test_demos_that_cannot_be_segmented_or_labelled_say_why(default_station, default_scenario):
    demo = scripted_demo(default_station, default_scenario.assembly, "ben", 5)
    held = demo.samples.copy()
    held[-300:, COLUMNS.index("right_suction")] = 1.0  # the recording stops while holding
    with pytest.raises(SegmentationError, match="still On at the end"):
        segment(replace(demo, samples=held))
    moved = [replace(o, position=(o.position[0] + 0.2, *o.position[1:])) if o.name == "top_part" else o
             for o in demo.objects]  # the recorded scene is not the one demonstrated in
    with pytest.raises(LabelingError, match="the cup is on no object's top face"):
        label_objects(replace(demo, objects=moved), segment(demo))


# -- the sequence library ----------------------------------------------------------------

def test_suggestion_refusal_and_feedback_through_the_database(stacking_task, tmp_path):
    task = stacking_task
    path = tmp_path / "robot.db"
    with RobotDatabase(path) as db:
        library = SequenceLibrary(db, task)
        learned = library.learned()
        assert learned.order == LEARNED and [s.id for s in library.offered()] == [learned.id]
        for order, reason in [
            ("left_1,left_2,right_2", "leaves out right_1"),
            ("left_1,right_1,left_1,left_2,right_2", "appears twice"),
            ("left_1,right_1,left_3,right_2", "'left_3' is not a subtask"),
            ("right_1,left_1,left_2,right_2", "right_1 places black_part on top_part, which left_1 places"),
        ]:
            with pytest.raises(SequenceError, match=reason):
                library.suggest(order)
        assert db.count("sequences") == 1  # nothing refused was stored
        first = library.suggest("left_pick_1,left_side_part,right_1,right_2")  # IDs, names, keys
        second = library.suggest(["left_1", "right_2", "right_1", "left_2"])
        assert first.order == ["left_1", "left_2", "right_1", "right_2"] and first.source == "suggested"
        assert library.suggest("left_1,left_2,right_1,right_2").id == first.id  # stored once
        # Suggested orders are offered only once rated positive.
        assert [s.id for s in library.offered()] == [learned.id]
        library.feedback(first.id, True, "smooth")
        library.feedback(second.id, True)
        library.feedback(learned.id, False, "the black part swung")
    with RobotDatabase(path) as db:  # what was stored survives reopening
        library = SequenceLibrary(db, task)
        assert [s.id for s in library.offered()] == [second.id, first.id]  # newest rating first
        library.feedback(second.id, False, "knocked the side part")
        assert [s.id for s in library.offered()] == [first.id]
        library.feedback(learned.id, True)
        assert [s.id for s in library.offered()] == [learned.id, first.id]
        assert [f.positive for f in library.all()[2].feedback] == [True, False]
        with pytest.raises(SequenceError, match="not an order of the learned task"):
            library.feedback(99, True)


@pytest.mark.slow
@pytest.mark.long
def test_cli_task_show_and_sequences(nine_demos, tmp_path, capsys):
    db = tmp_path / "robot.db"
    db.write_bytes(nine_demos.read_bytes())
    report = tmp_path / "learning.html"
    status, out, err = run_lfd(["task", "show", "--db", db, "--json", "--report", report], capsys)
    assert status == 0, err
    task = json.loads(out)
    assert [s["key"] for s in task["subtasks"]] == LEARNED
    assert [s["pick_id"] for s in task["subtasks"]] == ["left_pick_1", "right_pick_1", "left_pick_2", "right_pick_2"]
    for demo in task["demos"]:
        for s in demo["subtasks"]:
            assert s["t_start"] < s["t_grasp"] < s["t_release"] < s["t_stop"]
    page = report.read_text()
    assert page.count("<img src=\"data:image/png;base64,") == len(task["demos"])
    # Self-contained: no address to fetch anything from (the pictures' base64 left out,
    # in which any four letters can stand).
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", page)
    assert "left_pick_1" in page and "http" not in text.replace("http-equiv", "")

    status, out, err = run_lfd(["sequence", "suggest", "--db", db, "right_1,left_1,right_2,left_2", "--json"], capsys)
    assert status == 0, err
    suggested = json.loads(out)[0]
    status, _, err = run_lfd(["sequence", "feedback", "--db", db, suggested["id"], "--negative",
                              "--comment", "too slow"], capsys)
    assert status == 0, err
    status, out, err = run_lfd(["sequence", "list", "--db", db, "--json"], capsys)
    assert [s["order"] for s in json.loads(out)] == [LEARNED]
    status, _, err = run_lfd(["sequence", "suggest", "--db", db, "right_1,left_1"], capsys)
    assert status == 2 and "leaves out left_2 (left_side_part), right_2 (right_side_part)" in err
    status, _, err = run_lfd(["task", "show", "--db", tmp_path / "none.db"], capsys)
    assert status == 2 and "no robot database" in err and not (tmp_path / "none.db").exists()
