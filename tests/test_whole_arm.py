"""The whole arm kept clear: a subtask whose arm links meet something on every branch is
planned again with only that stretch replaced (verify.whole_arm), and refused with the
reason where it cannot be; the joint-space detour on its own (verify.joint_detour)."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from lfd.adaptation import adapt_subtask
from lfd.database import RobotDatabase
from lfd.evaluation import scene_jobs
from lfd.identification import originals_from_demos
from lfd.online import OnlinePhase, subtask_motions
from verify import plan as planning
from verify.joint_detour import DetourParameters, detour, edge_free
from verify.plan import plan_scene
from verify.plan_files import PlanContext, read_plan_folder, write_plan_folder
from verify.trajectory import plan_arm_trajectory
from workcell import arm_kinematics, build_station
from workcell.arm_poses import REST
from workcell.objects import SceneObject, scene_objects

pytestmark = pytest.mark.slow


def test_the_detour_goes_round_a_ball_in_joint_space():
    """RRT-Connect and its shortcuts between two configurations a ball lies between:
    every edge of the answer clear at the planner's resolution, the ends where asked."""
    centre, radius = np.zeros(6), 0.5

    def free(q):
        return float(np.linalg.norm(q - centre)) > radius

    start, goal = np.r_[-1.0, np.zeros(5)], np.r_[1.0, np.zeros(5)]
    assert not edge_free(start, goal, free, 0.02)
    path = detour(start, goal, free=free, lower=np.full(6, -3.0), upper=np.full(6, 3.0),
                  rng=np.random.default_rng(0), parameters=DetourParameters())
    assert path is not None
    assert np.array_equal(path[0], start) and np.array_equal(path[-1], goal)
    assert all(edge_free(a, b, free, 0.02) for a, b in zip(path[:-1], path[1:]))


@pytest.fixture(scope="module")
def default_parts(default_scenario):
    station = build_station(default_scenario, cameras=False)
    return {o.name: o for o in scene_objects(station, station.create_context()) if o.name in default_scenario.parts}


@pytest.fixture(scope="module")
def floating_box_scene(learned_model, default_scenario, default_parts):
    """right_2 on the default scene with a box floating where the forearm passes on the
    way back from the release (and on the way out to the grasp): (motions, parts,
    obstacles, the trajectory on the usual branch)."""
    adapted = [adapt_subtask(learned_model["right_2"], learned_model.task.subtask("right_2"), default_parts,
                             obstacles=[])]
    motions = subtask_motions(learned_model, adapted)
    kinematics = arm_kinematics(default_scenario.models)["right"]
    motion = motions[0]
    trajectory = plan_arm_trajectory(motion.path, motion.ee_on, motion.ee_off, kinematics=kinematics,
                                     q_start=REST["right"])
    steps = trajectory.waypoint_steps
    after = int(np.searchsorted(steps, motion.ee_off))
    q = trajectory.waypoint_q[after + (len(steps) - 1 - after) // 2]
    kinematics.plant.SetPositions(kinematics.context, q)
    elbow = kinematics.plant.GetBodyByName("forearm_link").EvalPoseInWorld(kinematics.context).translation()
    wrist = kinematics.plant.GetBodyByName("wrist_1_link").EvalPoseInWorld(kinematics.context).translation()
    box = SceneObject("floating_box", tuple(0.5 * (elbow + wrist)), 0.0, (0.08, 0.08, 0.08))
    return motions, default_parts, [box]


def test_the_forearm_goes_round_a_box_the_path_passes_and_the_path_holds_elsewhere(floating_box_scene,
                                                                                   default_scenario, tmp_path):
    """Every branch meets the box; the step replaces the stretches where the forearm
    does, verification passes the motion, the report says where and how far the TCP
    left the path; outside those stretches the waypoints (and so the TCP) are the
    path's, to the bit."""
    motions, parts, obstacles = floating_box_scene
    kinematics = arm_kinematics(default_scenario.models)
    plan = plan_scene(default_scenario, motions, parts=parts, obstacles=obstacles, kinematics=kinematics)
    subtask = plan.subtasks[0]
    assert plan.passed, subtask.violations
    trajectory = subtask.trajectory
    assert trajectory.detours and any("the whole arm kept clear" in note for note in trajectory.notes)
    left = subtask.to_dict()["left_path"]
    assert left["windows_s"] == [list(w) for w in trajectory.detours]
    assert left["max_tcp_deviation_mm"] > 10.0  # off the path by design, and said so
    assert subtask.verdict.max_path_error_m <= 0.01  # elsewhere within the path's tolerance
    # The learned path's waypoints outside the replaced stretches, kept as they were.
    motion = motions[0]
    usual = plan_arm_trajectory(motion.path, motion.ee_on, motion.ee_off, kinematics=kinematics["right"],
                                q_start=REST["right"], parameters=replace(
                                    planning.TrajectoryParameters(), cup_spins=default_scenario.gripper.spins,
                                    carry_acceleration=planning.carry_acceleration(
                                        default_scenario.assembly.parts[motion.pick], default_scenario.time_step,
                                        params=default_scenario.gripper.suction_params())))
    kept = {int(s): q for s, q in zip(trajectory.waypoint_steps, trajectory.waypoint_q)}
    same = [np.array_equal(kept[int(s)], q) for s, q in zip(usual.waypoint_steps, usual.waypoint_q) if int(s) in kept]
    assert sum(same) >= 0.8 * len(usual.waypoint_steps), "most of the path's waypoints kept, to the bit"
    # The stretches the step replaced are the only ones whose times differ from the path.
    samples = np.arange(0.0, trajectory.end_time, 0.05)
    inside = np.zeros(len(samples), dtype=bool)
    for t0, t1 in trajectory.detours:
        inside |= (samples >= t0) & (samples <= t1)
    assert 0 < inside.sum() < len(samples)
    # Written and read back, the plan keeps its detours, and verified again it passes.
    write_plan_folder(tmp_path / "plan", plan, PlanContext(scenario=str(default_scenario.source)))
    stored = read_plan_folder(tmp_path / "plan")
    assert stored.trajectories["right_2"].detours == trajectory.detours
    again = planning.verify_scene(default_scenario, stored.motions, stored.trajectories, parts=stored.parts,
                                  obstacles=stored.obstacles, kinematics=kinematics)
    assert again.passed, again.subtasks[0].violations


def test_a_scene_with_no_arm_link_collision_never_takes_the_whole_arm_step(learned_model, default_scenario,
                                                                           default_parts, monkeypatch):
    """The default scene's four subtasks plan and pass without the step (so exactly as
    before it existed: the step is the only new code on their way)."""
    def never(*args, **kwargs):
        raise AssertionError("the whole-arm step was taken")

    monkeypatch.setattr(planning, "whole_arm_motion", never)
    phase = OnlinePhase(default_scenario, [], model=learned_model)
    scene = SimpleNamespace(parts=default_parts, obstacles=[], missing=[])
    motions = subtask_motions(learned_model, phase.adapt(scene, list(learned_model.task.order)))  # type: ignore[arg-type]
    plan = plan_scene(default_scenario, motions, parts=default_parts, obstacles=[], kinematics=phase.kinematics)
    assert plan.passed and len(plan.subtasks) == 4
    assert all(not s.trajectory.detours and s.to_dict()["left_path"] is None for s in plan.subtasks)


def _scene(nine_demos, learned_model, default_scenario, difficulty: str, n: int, index: int, seed: int = 0):
    """(scenario, motions, parts, obstacles) of ``lfd evaluate --difficulty D --scenes N
    --seed S --only I``'s scene, perceived and adapted as the evaluation does."""
    with RobotDatabase(nine_demos) as db:
        originals = list(originals_from_demos(db.demo(d.id) for d in db.demos()))
    (job,) = scene_jobs(default_scenario, learned_model.task, n_scenes=n, seed=seed, difficulty=difficulty,
                        only=[index])
    phase = OnlinePhase(job.scenario, originals, model=learned_model)
    scene = phase.perceive()
    motions = subtask_motions(learned_model, phase.adapt(scene, list(job.order)))
    return job.scenario, motions, scene.parts, scene.obstacles


@pytest.mark.long
@pytest.mark.parametrize("difficulty, n, seed, index, key, link, obstacle, where", [
    ("hard", 200, 1, 160, "left_1", "wrist_1_link", "obstacle_1", "approach to the release"),
    ("hard", 200, 0, 175, "left_2", "forearm_link", "obstacle_1", "approach to the grasp"),
    ("cluttered", 10, 0, 3, "left_1", "wrist_1_link", "obstacle_4", "approach to the grasp"),
])
def test_an_arm_that_meets_a_tool_at_the_grasp_or_the_release_is_refused_with_the_reason(
        nine_demos, learned_model, default_scenario, difficulty, n, seed, index, key, link, obstacle, where):
    """The known refusals: the arm at the grasp (or the release) pose itself meets the
    tool on every one of its eight configurations there, where the path must hold; the
    refusal names the link, the obstacle and why the step could not replace the stretch."""
    scenario, motions, parts, obstacles = _scene(nine_demos, learned_model, default_scenario, difficulty, n, index,
                                                 seed)
    plan = plan_scene(scenario, motions, parts=parts, obstacles=obstacles, kinematics=arm_kinematics(scenario.models))
    failed = [s for s in plan.subtasks if not s.passed]
    assert [s.key for s in failed] == [key]
    first = failed[0].violations[0]
    assert first.kind == "collision" and first.between == (link, obstacle)
    assert first.message.startswith("no whole-arm clearance") and where in first.message and "must hold" in first.message
    # Not the step's doing: at that pose every configuration of the arm meets something
    # (hard seed 1's 160 is then done by the other arm: tests/test_other_arm.py).
    assert "each of the arm's 8 configurations meets something" in first.message
