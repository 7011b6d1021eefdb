"""A subtask the demos' arm cannot do, done by the other arm (lfd.other_arm): on a path
borrowed from one of that arm's own subtasks, the part placed where the demos put it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lfd.adaptation import adapt_subtask
from lfd.database import RobotDatabase
from lfd.evaluation import scene_jobs
from lfd.identification import originals_from_demos
from lfd.online import OnlinePhase
from lfd.other_arm import borrowed_model, other_arm
from workcell import build_station
from workcell.objects import scene_objects

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def default_parts(default_scenario):
    station = build_station(default_scenario, cameras=False)
    return {o.name: o for o in scene_objects(station, station.create_context()) if o.name in default_scenario.parts}


def _top(obj) -> float:
    return float(obj.position[2] + obj.size[2] / 2)


def test_the_left_arm_borrows_its_own_beside_subtask_and_puts_the_black_part_where_the_demos_do(
        learned_model, default_parts):
    """right_1 (the black part beside the base's end) for the left arm: the path of
    left_2 (a side part beside the base), the black part grasped as high over its top
    face as left_2 grasps its own part, and released where right_1's own model releases it."""
    assert other_arm("right") == "left" and other_arm("left") == "right"
    borrowed = borrowed_model(learned_model, "right_1", "left")
    assert borrowed is not None
    assert (borrowed.key, borrowed.arm) == ("right_1", "left")
    assert np.array_equal(borrowed.gmm.means, learned_model["left_2"].gmm.means)
    assert borrowed.placement == learned_model["right_1"].placement
    subtask = learned_model.task.subtask("right_1")
    own = adapt_subtask(learned_model["right_1"], subtask, default_parts, obstacles=[])
    other = adapt_subtask(borrowed, subtask, default_parts, obstacles=[])
    assert other.arm == "left" and other.key == "right_1"
    black = default_parts["black_part"]
    left_side = learned_model["left_2"].pick_object
    template = learned_model["left_2"]
    pick_mean = template.gmm.means[int(template.holds[0][2])]
    assert other.grasp[2] - _top(black) == pytest.approx(pick_mean[3] - _top(left_side), abs=0.001)
    assert np.hypot(*(other.grasp[:2] - np.asarray(black.position[:2]))) < 0.003  # on the face's centre
    # The part released where its own demos put it.
    assert other.placed is not None and own.placed is not None
    assert np.linalg.norm(np.subtract(other.placed.position, own.placed.position)) < 0.001
    assert abs(np.degrees(np.remainder(other.placed.yaw - own.placed.yaw + np.pi, 2 * np.pi) - np.pi)) < 0.5


def test_an_arm_without_a_subtask_on_that_place_object_borrows_none(learned_model):
    """Nothing to borrow: no subtask of the arm puts a part on the same place object."""
    task = learned_model.task
    right_only = replace(learned_model, task=replace(task, subtasks=[s for s in task.subtasks if s.arm == "right"]))
    assert borrowed_model(right_only, "right_1", "left") is None
    assert borrowed_model(learned_model, "right_1", "left") is not None


@pytest.mark.long
def test_the_right_arm_does_left_1_where_a_tool_blocks_the_left_arm_at_the_release(
        nine_demos, learned_model, default_scenario):
    """``lfd evaluate --difficulty hard --scenes 200 --seed 1 --only 160``: a 23 cm tool
    beside the base; at the top part's release every configuration of the left arm
    meets it. The right arm does left_1 instead; verification passes every subtask and
    the simulator assembles all four parts where the demos put them, touching nothing."""
    with RobotDatabase(nine_demos) as db:
        originals = list(originals_from_demos(db.demo(d.id) for d in db.demos()))
    (job,) = scene_jobs(default_scenario, learned_model.task, n_scenes=200, seed=1, difficulty="hard", only=[160])
    phase = OnlinePhase(job.scenario, originals, model=learned_model)
    scene = phase.perceive()
    plan = phase.plan(scene, list(job.order))
    assert plan.passed, [(s.key, s.violations[:1]) for s in plan.subtasks if not s.passed]
    moved = plan.subtask("left_1")
    assert moved.arm == "right" and {s.arm for s in plan.subtasks if s.key != "left_1"} == {"left", "right"}
    note = next(n for n in moved.trajectory.notes if n.startswith("done by the right arm"))
    assert "the left arm was refused" in note and "wrist_1_link" in note
    outcome = phase.execute(plan, bodies=scene.bodies)
    assert not outcome.collisions
    assert [s.key for s in outcome.subtasks] == list(job.order)
    assert all(s.fastened and s.at_goal for s in outcome.subtasks), [s.to_dict() for s in outcome.subtasks]
