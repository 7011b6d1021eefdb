"""A harder world: the *hard* and *extreme* scenes of ``lfd evaluate --difficulty``, the
lift that clears an obstacle by the safety distance, other parts kept clear of, and
impossible scenes refused with the part named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd.adaptation import AdaptationError, AdaptationParameters, adapt_subtask, path_clearance
from lfd.evaluation import _allowed_orders, scene_jobs
from workcell import ARMS, ArmKinematics, build_station
from workcell.objects import SceneObject, scene_objects
from workcell.scenes import DIFFICULTIES, _obstacle_gap, _segment_distance, built_end_turn, goal_footprints

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def shoulders(default_scenario):
    return {arm: ArmKinematics(default_scenario.models, arm).shoulder_position() for arm in ARMS}


@pytest.fixture(scope="module")
def hard_jobs(default_scenario, learned_model):
    return scene_jobs(default_scenario, learned_model.task, n_scenes=12, seed=5, difficulty="hard")


def test_hard_scenes_move_parts_farther_and_put_tall_tools_in_the_way(hard_jobs, default_scenario, learned_model):
    level, assembly = DIFFICULTIES["hard"], default_scenario.assembly
    base = default_scenario.parts
    turns, heights, in_the_way = [], [], 0
    for job in hard_jobs:
        for name, pose in job.scenario.parts.items():
            assert math.dist(pose.xy, base[name].xy) <= level.max_shift + 1e-9
            turns.append(abs(math.remainder(pose.yaw_deg - base[name].yaw_deg, 360)))
        assert 0 <= len(job.scenario.obstacles) <= 3
        heights += [o.size[2] for o in job.scenario.obstacles]
        if job.scenario.obstacles:
            assert _obstacle_gap(job.scenario, assembly) >= level.obstacle_clearance - 1e-9
        turn = built_end_turn(assembly, base[assembly.base].yaw_deg, job.scenario.parts[assembly.base].yaw_deg)
        goals = goal_footprints(job.scenario.parts, assembly, turn)
        lines = [(np.asarray(job.scenario.parts[n].xy), np.mean(goals[n], axis=0)) for n in goals]
        in_the_way += sum(min(_segment_distance(np.asarray(o.pose.xy), a, b) for a, b in lines) < 0.01
                          for o in job.scenario.obstacles)
    assert max(turns) > 90  # turned any way, not just up to 45 degrees
    assert min(heights) >= 0.02 and max(heights) <= 0.30 and max(heights) > 0.2
    assert in_the_way >= 3  # tools left across the carry paths
    # Every order the task allows, in turn.
    allowed = _allowed_orders(learned_model.task)
    assert len(allowed) > 1 and [j.order for j in hard_jobs] == [allowed[i % len(allowed)] for i in range(12)]
    # Seeded: the same scenes again.
    again = scene_jobs(default_scenario, learned_model.task, n_scenes=3, seed=5, difficulty="hard", only=[1, 2])
    assert [(j.scenario.parts, j.scenario.obstacles) for j in again] == \
        [(j.scenario.parts, j.scenario.obstacles) for j in hard_jobs[1:3]]
    assert {"shift_cm", "turn_deg", "obstacles", "obstacle_height_cm", "order"} == set(hard_jobs[0].strata)


def test_cluttered_scenes_crowd_the_table_and_make_a_narrow_passage_across_a_carry_path(default_scenario,
                                                                                        learned_model):
    level, assembly = DIFFICULTIES["cluttered"], default_scenario.assembly
    jobs = scene_jobs(default_scenario, learned_model.task, n_scenes=6, seed=2, difficulty="cluttered")
    for job in jobs:
        obstacles = job.scenario.obstacles
        assert 4 <= len(obstacles) <= 6 and max(o.size[2] for o in obstacles) <= 0.35
        assert _obstacle_gap(job.scenario, assembly) >= level.obstacle_clearance - 1e-9
        # The passage: the first two tools, tall, parallel, a carry path running between them.
        a, b = obstacles[0], obstacles[1]
        assert min(a.size[2], b.size[2]) >= 0.20 and a.pose.yaw_deg == b.pose.yaw_deg
        centres = np.array([a.pose.xy, b.pose.xy])
        along = np.array([math.cos(math.radians(a.pose.yaw_deg)), math.sin(math.radians(a.pose.yaw_deg))])
        across = np.array([-along[1], along[0]])
        inner_gap = abs(float((centres[1] - centres[0]) @ across)) - (a.size[1] + b.size[1]) / 2
        assert 0.14 - 1e-9 <= inner_gap <= 0.22 + 1e-9
        turn = built_end_turn(assembly, default_scenario.parts[assembly.base].yaw_deg,
                              job.scenario.parts[assembly.base].yaw_deg)
        goals = goal_footprints(job.scenario.parts, assembly, turn)
        side = math.copysign(1.0, float((centres[1] - centres[0]) @ across))
        middle = centres[0] + side * (a.size[1] / 2 + inner_gap / 2) * across  # halfway between the inner faces
        assert min(_segment_distance(middle, np.asarray(job.scenario.parts[n].xy), np.mean(goals[n], axis=0))
                   for n in goals) < 1e-6  # on a part's line to its goal
    assert max(abs(math.remainder(p.yaw_deg - default_scenario.parts[n].yaw_deg, 360))
               for job in jobs for n, p in job.scenario.parts.items()) > 90
    again = scene_jobs(default_scenario, learned_model.task, n_scenes=6, seed=2, difficulty="cluttered", only=[4])
    assert again[0].scenario.obstacles == jobs[4].scenario.obstacles


def _scene_objects(scenario):
    station = build_station(scenario, cameras=False)
    objects = {o.name: o for o in scene_objects(station, station.create_context())}
    return ({n: o for n, o in objects.items() if n in scenario.parts},
            [o for n, o in objects.items() if n not in scenario.parts])


def box(x, y, size, yaw=0.0, table_z=0.8, name="obstacle"):
    return SceneObject(name, (x, y, table_z + size[2] / 2), yaw, tuple(size))


def test_no_tall_tool_stands_where_the_wrist_comes_down_and_no_part_lies_where_another_goes(default_scenario, learned_model):
    """Hard scene 143 of seed 0 was drawn with a 30 cm tool 4.8 cm from a side part's goal:
    the gripper's body and the wrist met it at the release on every branch of the arm. A
    tall tool now keeps the wrist's room; a low one may still stand as close as 2.5 cm."""
    from dataclasses import replace

    from workcell.scenes import WRIST_ROOM, _part_goal_gap, wrist_room_gap

    assembly = default_scenario.assembly
    station = build_station(default_scenario, cameras=False)
    camera_xyz = station.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        station.plant.CreateDefaultContext()).translation()
    unruled = replace(DIFFICULTIES["hard"], wrist_room=None).scene(default_scenario, np.random.default_rng([0, 143]),
                                                                   camera_xyz=camera_xyz)
    assert wrist_room_gap(unruled, assembly) == pytest.approx(0.0478, abs=5e-4)
    [job] = scene_jobs(default_scenario, learned_model.task, n_scenes=200, seed=0, difficulty="hard", only=[143])
    assert wrist_room_gap(job.scenario, assembly) >= WRIST_ROOM
    jobs = scene_jobs(default_scenario, learned_model.task, n_scenes=20, seed=0, difficulty="hard")
    assert all(wrist_room_gap(j.scenario, assembly) >= WRIST_ROOM for j in jobs)
    assert all(_part_goal_gap(j.scenario, assembly) >= 0.02 for j in jobs)
    assert min(_obstacle_gap(j.scenario, assembly) for j in jobs if j.scenario.obstacles) < 0.03  # low tools close
    # Seed 1's scene 81 left the top part lying on the black part's goal, which its order
    # fills first: the held black part met it as it went down. It is drawn again.
    unruled = replace(DIFFICULTIES["hard"], part_goal_gap=None).scene(default_scenario, np.random.default_rng([1, 81]),
                                                                      camera_xyz=camera_xyz)
    assert _part_goal_gap(unruled, assembly) == 0.0
    [job] = scene_jobs(default_scenario, learned_model.task, n_scenes=200, seed=1, difficulty="hard", only=[81])
    assert _part_goal_gap(job.scenario, assembly) >= 0.02
    # The crowded level draws until its rules hold: these scenes found none in 500 layouts.
    crowded = scene_jobs(default_scenario, learned_model.task, n_scenes=100, seed=0, difficulty="cluttered",
                         only=[24, 29])
    assert all(wrist_room_gap(j.scenario, assembly) >= WRIST_ROOM and len(j.scenario.obstacles) >= 4
               for j in crowded)


def test_the_lift_clears_a_tall_box_by_the_safety_distance_not_by_its_height(learned_model, default_scenario,
                                                                             shoulders):
    parts, _ = _scene_objects(default_scenario)
    key = "left_1"
    subtask, m = learned_model.task.subtask(key), learned_model[key]
    tall = [box(0.70, 0.20, (0.10, 0.10, 0.25))]  # across the carry path, 25 cm high
    held = parts[subtask.pick].size
    heights = {}
    for rule in ("clearance", "paper"):
        parameters = AdaptationParameters(lift=rule)
        adapted = adapt_subtask(m, subtask, parts, obstacles=tall, parameters=parameters,
                                shoulder=shoulders[subtask.arm])
        clearance = path_clearance(adapted.path, adapted.ee_on, adapted.ee_off, held_size=held, obstacles=tall)
        assert clearance.min() >= parameters.safety_distance  # both clear it
        heights[rule] = adapted.path[:, 3].max()
    top = tall[0].position[2] + tall[0].size[2] / 2
    # Ours: the held part's bottom passes the top by the safety distance and a little more
    # (the path's shape between Gaussians); the paper's rule raises it by the box's height.
    assert heights["clearance"] < top + held[2] + 0.02 + 0.06
    assert heights["paper"] > heights["clearance"] + 0.10


def test_other_parts_are_kept_clear_of(learned_model, default_scenario, shoulders):
    """A part standing across the learned carry path (waiting on the table, or placed by
    an earlier subtask) is passed over, as an obstacle would be, by the part margin."""
    parts, _ = _scene_objects(default_scenario)
    key = "left_1"
    subtask, m = learned_model.task.subtask(key), learned_model[key]
    plain = adapt_subtask(m, subtask, parts, obstacles=[], shoulder=shoulders[subtask.arm])
    middle = plain.path[(plain.ee_on + plain.ee_off) // 2]
    # As tall as the carry is high there, and 3 cm more: the path must rise over it.
    other = box(middle[1], middle[2], (0.05, 0.05, middle[3] - 0.8 + 0.03), name="left_side_part")
    held = parts[subtask.pick].size
    assert path_clearance(plain.path, plain.ee_on, plain.ee_off, held_size=held, obstacles=[other]).min() == 0.0
    parameters = AdaptationParameters()
    adapted = adapt_subtask(m, subtask, parts, obstacles=[], parameters=parameters, shoulder=shoulders[subtask.arm],
                            parts_in_the_way=[other])
    assert path_clearance(adapted.path, adapted.ee_on, adapted.ee_off, held_size=held,
                          obstacles=[other]).min() >= parameters.part_margin
    assert adapted.errors()["release_error_mm"] < 2 and adapted.lifted


def test_a_part_out_of_reach_is_refused_naming_it(learned_model, default_scenario, shoulders):
    parts, _ = _scene_objects(default_scenario)
    key = "left_1"
    subtask, m = learned_model.task.subtask(key), learned_model[key]
    far = dict(parts)
    far[subtask.pick] = SceneObject(subtask.pick, (1.13, -0.62, parts[subtask.pick].position[2]), 0.0,
                                    parts[subtask.pick].size)
    with pytest.raises(AdaptationError, match=rf"{subtask.pick} .* m from the left arm's shoulder.*out of reach"):
        adapt_subtask(m, subtask, far, obstacles=[], shoulder=shoulders["left"])


@pytest.fixture(scope="module")
def extreme_jobs(default_scenario, learned_model):
    return scene_jobs(default_scenario, learned_model.task, n_scenes=3, seed=1, difficulty="extreme")


def test_extreme_scenes_hold_each_hazard(extreme_jobs):
    assert {j.hazard["kind"] for j in extreme_jobs} == {"obstacle on a goal", "obstacle on a part", "out of reach"}


@pytest.mark.long
def test_extreme_evaluation_refuses_every_scene_naming_the_part(nine_demos, tmp_path, capsys):
    """``lfd evaluate --difficulty extreme`` in-process on three impossible scenes (one of
    each kind of hazard): every one refused before execution, the part or the obstacle
    named; the page breaks the scenes down by stratum and lists each with the command
    that reproduces it alone, which gives the same refusal."""
    import json
    import shlex
    import shutil

    from lfd.cli import main

    db = tmp_path / "robot.db"
    shutil.copy(nine_demos, db)
    out = tmp_path / "extreme"
    assert main(["evaluate", "--difficulty", "extreme", "--scenes", "3", "--seed", "1", "--db", str(db),
                 "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "3/3 impossible scenes refused before execution with a reason naming the part or the obstacle; " \
           "0 executed" in said
    report = json.loads((out / "evaluation.json").read_text())
    assert report["hazards"]["refused_named"] == 3 and report["executed"] == 0
    assert set(report["hazards"]["kinds"]) == {"obstacle on a goal", "obstacle on a part", "out of reach"}
    for scene in report["scenes_detail"]:
        assert scene["outcome"].startswith("refused") and scene["hazard_named"], scene["reason"]
    page = (out / "evaluation.html").read_text()
    assert "By stratum" in page and "Impossible scenes (extreme)" in page
    first = report["scenes_detail"][2]
    assert "--only 2 " in first["command"] and first["command"] in page.replace("&#x27;", "'")
    assert main(shlex.split(first["command"])[1:]) == 0
    again = json.loads((out / "scene_2" / "evaluation.json").read_text())["scenes_detail"]
    assert [(s["index"], s["outcome"], s["reason"]) for s in again] == [(2, first["outcome"], first["reason"])]


def test_a_part_moved_out_of_reach_is_not_taken_for_a_tool_near_where_it_was(learned_model, default_scenario):
    """Extreme scene 26 of seed 0: the black part moved 1.1 m, beyond the right arm's
    reach, in full view. A tool of 8.5 x 4.4 x 6 cm near its old place, one side of it
    unmeasured, fitted the black part's sizes too and was taken for it: the robot went for
    the tool, and hit it in the simulator. The detection that fits every size is the part:
    the black part is found where it is, and the scene refused, naming it out of reach."""
    from lfd.online import OnlinePhase, RefusedError

    job = scene_jobs(default_scenario, learned_model.task, n_scenes=50, seed=0, difficulty="extreme", only=[26])[0]
    assert (job.hazard["kind"], job.hazard["part"]) == ("out of reach", "black_part")
    phase = OnlinePhase(job.scenario, list(_scene_objects(default_scenario)[0].values()), model=learned_model)
    scene = phase.perceive()
    found = np.asarray(scene.parts["black_part"].position[:2])
    assert np.linalg.norm(found - job.scenario.parts["black_part"].xy) < 0.005, found
    assert len(scene.obstacles) == 1 and not scene.missing
    with pytest.raises(RefusedError) as refused:
        phase.plan(scene, list(job.order))
    assert "black_part" in refused.value.refusal.reason and "out of reach" in refused.value.refusal.reason


def test_a_part_seen_merged_with_a_tool_against_it_is_refused_naming_it(learned_model, default_scenario):
    """Extreme scene 81 of seed 0: a tool about the base's height lies against the base,
    where a side part goes. The camera saw the two as one object; the base's known size,
    fitted to the whole, landed 3 cm and 25 degrees off, every part was set down 3-7 cm
    from its goal, and the top part hit the tool in the simulator. Now perception refuses
    the scene, naming the base and what to do."""
    from lfd.online import OnlinePhase, RefusedError

    job = scene_jobs(default_scenario, learned_model.task, n_scenes=200, seed=0, difficulty="extreme", only=[81])[0]
    assert job.hazard["kind"] == "obstacle on a goal"
    phase = OnlinePhase(job.scenario, list(_scene_objects(default_scenario)[0].values()), model=learned_model)
    with pytest.raises(RefusedError) as refused:
        phase.perceive()
    refusal = refused.value.refusal
    assert (refusal.stage, refusal.kind) == ("perception", "part not clear")
    assert "the camera sees base_part merged with something lying against it" in refusal.reason
    assert "move what touches base_part away from it" in refusal.reason


def test_the_tcp_is_measured_against_the_path_between_its_samples():
    """Where the path drops steeply its samples lie centimetres apart: a TCP between two of
    them is on the path, one beside it is as far off as it is."""
    from verify.verification import distance_to_polyline

    path = np.array([[0.9, 0.0, 1.0], [0.9, 0.0, 0.97], [0.9, 0.0, 0.94]])  # 3 cm between samples
    points = np.array([[0.9, 0.0, 0.985], [0.91, 0.0, 0.955], [0.9, 0.0, 1.02]])
    assert np.allclose(distance_to_polyline(points, path), [0.0, 0.01, 0.02])


def test_the_fallback_timing_keeps_the_limits_in_reasonable_time():
    """Where Toppra fails, the waypoints are timed segment by segment: waypoints a hair
    apart (which made the old fallback take hours) cost nothing, and the limits hold."""
    from verify.timing import _fallback_timing, joint_samples

    rng = np.random.default_rng(3)
    q = np.cumsum(rng.uniform(-0.05, 0.05, (60, 6)), axis=0)
    q = np.insert(q, 30, q[30] + 1e-10, axis=0)  # a twin waypoint
    v_max, a_max = np.full(6, 1.0), np.full(6, 1.5)
    trajectory = _fallback_timing(q, v_max, a_max)
    _, samples, v, a = joint_samples(trajectory)
    assert np.abs(v / v_max).max() <= 1.5 + 1e-6 and np.abs(a / a_max).max() <= 1.5 + 1e-6
    assert trajectory.end_time() < 30.0  # 60 steps of at most 5 cm a joint
    assert np.allclose(samples[0], q[0]) and np.allclose(samples[-1], q[-1], atol=1e-6)


def test_a_demo_set_that_is_not_there_is_refused_with_the_fix(nine_demos, tmp_path, capsys):
    import shutil

    from lfd.cli import main

    db = tmp_path / "robot.db"
    shutil.copy(nine_demos, db)
    before = db.read_bytes()
    out = str(tmp_path / "out")
    assert main(["evaluate", "--demos", "12", "--scenes", "1", "--db", str(db), "--out", out]) == 2
    said = capsys.readouterr().err
    assert "--demos 12: " in said and "has only 9 such demos" in said
    assert main(["evaluate", "--teacher", "nobody", "--scenes", "1", "--db", str(db), "--out", out]) == 2
    said = capsys.readouterr().err
    assert "--teacher nobody: no demos by that teacher" in said and "anna" in said
    assert db.read_bytes() == before  # nothing learned was stored
