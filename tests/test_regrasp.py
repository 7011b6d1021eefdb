"""A subtask no one motion of any arm does, done in two (lfd.regrasp, verify.set_down):
the part set down on a clear spot of the table and picked up again there on the branch
that reaches where it goes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd.database import RobotDatabase
from lfd.evaluation import scene_jobs
from lfd.identification import originals_from_demos
from lfd.online import OnlinePhase
from lfd.regrasp import set_down_key, set_down_model, set_down_support
from workcell.closed_form_ik import branch_solutions, flange_pose, flange_solutions
from workcell.objects import SceneObject, footprint_corners
from workcell.polygons import footprints_gap


def test_each_branch_solution_reaches_the_pose_on_its_own_branch():
    """Row 4 i + 2 j + k: the pan's solution i, wrist 2's sign j, the elbow's k; every
    row puts the flange where it was, and the reachable rows are flange_solutions'."""
    q = np.array([0.4, -1.9, 1.7, -1.4, -1.5, 0.3])
    T = flange_pose(q)
    rows = branch_solutions(T)
    assert rows.shape == (8, 6) and not np.isnan(rows).any()
    for row in rows:
        assert np.allclose(flange_pose(row), T, atol=1e-9)
    assert np.array_equal(rows, flange_solutions(T))
    for i in range(2):
        pans = rows[4 * i: 4 * i + 4, 0]
        assert np.allclose(pans, pans[0])  # one pan solution per half
    assert not np.isclose(rows[0, 0], rows[4, 0])
    for j in range(2):
        assert np.all(np.sign(np.sin(rows[[2 * j, 2 * j + 1, 4 + 2 * j, 5 + 2 * j], 4])) ==
                      np.sign(np.sin(rows[2 * j, 4])))
    assert np.sign(np.sin(rows[0, 4])) != np.sign(np.sin(rows[2, 4]))
    assert np.sign(rows[0, 2]) != np.sign(rows[1, 2])
    far = np.eye(4)
    far[:3, 3] = [3.0, 0.0, 0.0]  # out of reach: every row NaN
    assert np.isnan(branch_solutions(far)).all() and len(flange_solutions(far)) == 0


def test_the_set_down_motion_lets_the_part_go_on_the_table_at_the_spot(learned_model):
    """The side part's and the top part's set-downs (beside the base, and on it): the
    adapted release puts the part's centre on the spot and its bottom on the table,
    a few millimetres above it as the demos let go over their support."""
    from lfd.adaptation import adapt_subtask

    table_z = 0.8
    base = SceneObject("base_part", (0.55, 0.0, table_z + 0.02), math.radians(10), (0.2, 0.1, 0.04))
    for key, spot in (("left_2", (0.70, 0.35)), ("left_1", (0.45, 0.40))):
        subtask = learned_model.task.subtask(key)
        own = learned_model[key]
        part = own.pick_object
        current = {subtask.place: base if subtask.place == "base_part" else
                   SceneObject(subtask.place, (0.55, 0.0, table_z + 0.04 + 0.02), 0.0, own.place_object.size),
                   subtask.pick: SceneObject(subtask.pick, (0.40, 0.30, table_z + part.size[2] / 2), 0.3, part.size,
                                             yaw_symmetry=part.yaw_symmetry)}
        place_now = current[subtask.place]
        model = set_down_model(own, place_now=place_now, spot_xy=spot, part_yaw=0.3, table_z=table_z,
                               part_height=part.size[2])
        support = set_down_support(place_now, subtask.relation, table_z)
        down = adapt_subtask(model, subtask, {**current, subtask.place: support}, obstacles=[])
        assert down.placed is not None
        assert np.hypot(*(np.asarray(down.placed.position[:2]) - spot)) < 0.001, key
        bottom = down.placed.position[2] - part.size[2] / 2
        assert 0.0 <= bottom - table_z < 0.01, (key, bottom - table_z)
        turn = math.remainder(down.placed.yaw - 0.3, math.pi)  # the part's own symmetry at most
        assert abs(math.degrees(turn)) < 0.5, key


@pytest.mark.slow
@pytest.mark.long
def test_a_side_part_no_one_motion_reaches_is_set_down_picked_up_again_and_assembled(
        nine_demos, learned_model, default_scenario, tmp_path):
    """``lfd evaluate --difficulty cluttered --scenes 100 --seed 0 --only 10``: tools of
    up to 35 cm around the left side part and its goal. The left arm reaches the part's
    grasp clear only on its other shoulder branch and its goal only on its usual one;
    the other arm meets them too. Without a regrasp the plan is refused; with it, the
    part is set down on a spot clear of every tool and part, picked up again on the
    other branch, and the simulator assembles all four parts where the demos put them,
    touching nothing, the set-down part fastened only once it is at its goal. The plan
    written and read back keeps the set-down and passes the execution gate."""
    from lfd.execution_watch import FASTENING, execution_timeline
    from lfd.stopped_cell import StoppedCell
    from verify.plan import execution_plan, verify_scene
    from verify.plan_files import PlanContext, read_plan_folder, write_plan_folder

    with RobotDatabase(nine_demos) as db:
        originals = list(originals_from_demos(db.demo(d.id) for d in db.demos()))
    (job,) = scene_jobs(default_scenario, learned_model.task, n_scenes=100, seed=0, difficulty="cluttered",
                        only=[10])
    phase = OnlinePhase(job.scenario, originals, model=learned_model)
    scene = phase.perceive()
    without = OnlinePhase(job.scenario, originals, model=learned_model, regrasp=False).plan(scene, list(job.order))
    assert not without.passed and not without.subtask("left_2").passed
    assert "wrist_2_link" in without.subtask("left_2").violations[0].describe()
    plan = phase.plan(scene, list(job.order))
    assert plan.passed, [(s.key, s.violations[:1]) for s in plan.subtasks if not s.passed]
    keys = [s.key for s in plan.subtasks]
    assert keys.index(set_down_key("left_2")) == keys.index("left_2") - 1
    down, up = plan.subtask(set_down_key("left_2")), plan.subtask("left_2")
    assert down.set_down and not up.set_down and down.arm == up.arm == "left"
    note = next(n for n in up.trajectory.notes if n.startswith("regrasped: set down at"))
    assert "wrist_2_link" in note
    # The spot: on the table, clear of every tool (grown by 5 mm) by 6 cm.
    motion = next(m for m in plan.scene.motions if m.key == down.key)
    X_down = phase.kinematics["left"].tcp_pose(down.trajectory.trajectory.value(down.trajectory.release_time).ravel())
    part = scene.parts["left_side_part"]
    outline = [footprint_corners(X_down.translation()[:2], math.degrees(part.yaw), part.size)]
    for tool in scene.obstacles:
        grown = [footprint_corners(tool.position[:2], math.degrees(tool.yaw), np.asarray(tool.size) + 0.01)]
        assert footprints_gap(outline, grown) > 0.055
    assert motion.set_down

    write_plan_folder(tmp_path / "plan", plan, PlanContext(scenario=str(default_scenario.source)))
    stored = read_plan_folder(tmp_path / "plan")
    assert [m.set_down for m in stored.motions] == [m.set_down for m in plan.scene.motions]
    again = verify_scene(default_scenario, stored.motions, stored.trajectories, parts=stored.parts,
                         obstacles=stored.obstacles, kinematics=phase.kinematics)
    assert again.passed and [s.set_down for s in again.subtasks] == [s.set_down for s in plan.subtasks]

    # The station's timeline: no fastening after the set-down, every moment in one segment.
    timeline = execution_timeline(plan, execution_plan(plan)[1])
    assert not any(s.subtask == down.key and s.action == FASTENING for s in timeline)
    assert any(s.subtask == "left_2" and s.action == FASTENING for s in timeline)
    assert all(a.end_s == b.start_s for a, b in zip(timeline, timeline[1:]))

    # Stopped before left_2 was done, the part may lie set down where no picture shows
    # it: the rest is not planned from the first picture (RunSession.plan_rest refuses).
    before = [s.key for s in plan.subtasks[: keys.index(down.key)] if not s.set_down]
    stopped = StoppedCell(executor=None, plan=plan, subtask=None, stopped_at=0.0, poses_before={}, done=before)
    assert stopped.regrasps_not_done == ["left_2"] and "left_2" in stopped.not_done
    assert down.key not in stopped.not_done
    stopped.done = [*before, "left_2"]  # its part placed at its goal: nothing lies set down
    assert stopped.regrasps_not_done == []

    outcome = phase.execute(plan, bodies=scene.bodies)
    assert not outcome.collisions and not outcome.disturbed
    assert [s.key for s in outcome.subtasks] == list(job.order)  # the set-down is no subtask of its own
    assert all(s.fastened and s.at_goal for s in outcome.subtasks), [s.to_dict() for s in outcome.subtasks]
    side = next(s for s in outcome.subtasks if s.key == "left_2")
    assert side.demonstrated_mm < 1.0 and side.demonstrated_deg < 0.5

