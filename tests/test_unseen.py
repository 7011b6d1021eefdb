"""What a tool hides from the camera (verify.unseen): the solid behind it is what the
rendered depth image does not see; a motion that enters it is verified exactly as
before and named; it runs only once the collaborator says that space is clear; and the
evaluation's collaborator, who sees the cell, refuses a scene with a tool standing there
unseen (cluttered seed 1's scenes 46 and 63 collided before)."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import Delaunay

from bad_inputs import assert_clean_refusal, run_lfd, source_database, tree_state
from lfd.database import RobotDatabase
from lfd.evaluation import evaluate_scene, looked_behind, scene_jobs
from lfd.identification import identify, originals_from_demos
from lfd.learning import model_to_record
from lfd.online import OnlinePhase, hidden_space_question, verdict_lines
from verify.unseen import hidden_volume
from workcell.camera import project
from workcell.objects import footprint_corners, footprints_overlap
from workcell.obstacle_shapes import BoxShape
from workcell.perception.box_pixels import to_box_frame
from workcell.scenario import DEFAULT_SCENARIO, ObjectPose, Obstacle, load_scenario

BEHIND = DEFAULT_SCENARIO.parent / "behind_a_tool.yaml"


@pytest.fixture(scope="module")
def originals(nine_demos):
    with RobotDatabase(nine_demos) as db:
        return list(originals_from_demos(db.demo(d.id) for d in db.demos()))


@pytest.fixture(scope="module")
def behind(originals, learned_model):
    """(phase, perceived scene, plan) of behind_a_tool.yaml: a 30 cm toolbox between the
    camera and the right arm's way."""
    phase = OnlinePhase(load_scenario(BEHIND), originals, model=learned_model)
    scene = phase.perceive()
    return phase, scene, phase.plan(scene, learned_model.task.order)


def test_the_solid_behind_a_tool_is_what_the_camera_does_not_see(behind):
    """Points of the solid (outside the toolbox, above the table) lie behind the surface
    the camera measured along their rays; the same points raised out of it lie in front
    of it: the camera saw through them."""
    _, scene, _ = behind
    (tool,) = scene.obstacles
    camera = scene.frame.camera
    assert np.allclose(tool.seen_from, np.asarray(camera.X_WC)[:3, 3])
    corners = hidden_volume(tool, tool.seen_from)
    solid = Delaunay(corners)
    table_z = tool.position[2] - tool.size[2] / 2
    points = np.random.default_rng(0).dirichlet(np.full(len(corners), 0.3), size=6000) @ corners
    c, s = math.cos(tool.yaw), math.sin(tool.yaw)
    local = (points[:, :2] - tool.position[:2]) @ np.array([[c, -s], [s, c]])
    outside_box = np.any(np.abs(local) > np.asarray(tool.size[:2]) / 2 + 0.01, axis=1)
    hidden = points[outside_box & (points[:, 2] > table_z + 0.01)]
    raised = hidden + [0.0, 0.0, 0.06]
    raised = raised[(solid.find_simplex(raised - [0.0, 0.0, 0.01]) < 0) & (raised[:, 2] < table_z + 0.5)]
    assert len(hidden) > 1000 and len(raised) > 300

    def seen_depth(points):
        """(measured depth along each point's pixel, the point's own depth), valid pixels only."""
        uv = project(camera, points)
        rows, cols = np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)
        inside = (rows >= 0) & (rows < scene.frame.depth.shape[0]) & (cols >= 0) & (cols < scene.frame.depth.shape[1])
        measured = np.full(len(points), np.nan)
        measured[inside] = scene.frame.depth[rows[inside], cols[inside]]
        own = (points - np.asarray(camera.X_WC)[:3, 3]) @ np.asarray(camera.X_WC)[:3, 2]
        valid = np.isfinite(measured) & (measured > 0)
        return measured[valid], own[valid]

    measured, own = seen_depth(hidden)
    assert np.mean(measured < own - 0.005) > 0.99, np.mean(measured < own - 0.005)
    measured, own = seen_depth(raised)
    assert np.mean(measured > own + 0.005) > 0.99, np.mean(measured > own + 0.005)


def test_a_motion_behind_the_tool_is_verified_as_before_and_named(behind):
    """right_1 passes behind the toolbox: the verdict is the one without the hidden space
    to the digit, and the plan names that space, in the verdict lines, in
    verification.json's record and in the question to the collaborator."""
    phase, scene, plan = behind
    assert plan.passed
    assert plan.hidden_space() == {"obstacle_0": ["right_1"]}
    entry = plan.subtask("right_1").verdict.hidden_space["obstacle_0"]
    assert entry.distance < -0.01 and entry.other_body == "hidden_by_obstacle_0"
    assert plan.subtask("right_1").verdict.to_dict()["hidden_space"]["obstacle_0"]["distance_m"] == entry.distance
    unaware = phase.plan(replace(scene, obstacles=[replace(o, seen_from=None) for o in scene.obstacles]),
                         phase.model.task.order)
    for a, b in zip(plan.subtasks, unaware.subtasks, strict=True):
        assert (a.key, a.passed, a.verdict.min_clearance_m, a.verdict.closest) == \
               (b.key, b.passed, b.verdict.min_clearance_m, b.verdict.closest)
        assert a.verdict.held_part_clearance_m == b.verdict.held_part_clearance_m
        assert a.verdict.body_clearance == b.verdict.body_clearance
        assert b.verdict.hidden_space == {}
    lines = "\n".join(verdict_lines(plan))
    assert f"goes {-1000 * entry.distance:.0f} mm into what obstacle_0 hides from the camera" in lines
    question = hidden_space_question(plan)
    assert "the camera cannot see (right_1 behind obstacle_0)" in question and "is that space clear?" in question
    assert hidden_space_question(unaware) is None


def test_the_collaborator_refuses_a_tool_standing_unseen_behind_the_toolbox(behind, originals, learned_model):
    """With nothing behind the toolbox, the evaluation's collaborator lets the plan run;
    with a 12 cm tool standing in what the toolbox hides (perception reports only the
    toolbox), it refuses the scene and names the tool."""
    phase, scene, plan = behind
    assert looked_behind(plan, scene, phase.scenario) is None
    hidden_tool = Obstacle("wrench_box", ObjectPose(xy=(0.93, -0.23), yaw_deg=10.0), BoxShape((0.05, 0.03, 0.12)))
    scenario = replace(phase.scenario, obstacles=(*phase.scenario.obstacles, hidden_tool))
    with_tool = OnlinePhase(scenario, originals, model=learned_model)
    seen = with_tool.perceive()
    assert len(seen.obstacles) == 1  # the camera does not see it
    (corners,) = [hidden_volume(o, o.seen_from) for o in seen.obstacles]
    assert Delaunay(corners).find_simplex([[0.93, -0.23, seen.obstacles[0].position[2] - 0.15 + 0.06]])[0] >= 0
    refusal = looked_behind(plan, seen, scenario)
    assert refusal is not None and refusal.stage == "perception" and refusal.kind == "tool hidden"
    assert "wrench_box" in refusal.reason and "behind the tool perceived as obstacle_0" in refusal.reason
    assert "move it into view" in refusal.reason


@pytest.mark.slow
def test_lfd_export_and_execute_take_a_plan_behind_a_tool_only_once_told_the_space_is_clear(request, tmp_path, capsys):
    """lfd plan passes and names the space; lfd export and lfd execute refuse it, changing
    nothing, until --hidden-space-clear says the collaborator looked; then the goals are
    written and every part is placed."""
    db = tmp_path / "lfd.db"
    shutil.copy(source_database(request), db)
    plan = tmp_path / "plan"
    status, out, err = run_lfd(["plan", "--db", db, "--scenario", BEHIND, "--out", plan], capsys)
    assert status == 0, err[-3000:]
    assert "into what obstacle_0 hides from the camera" in out
    recorded = json.loads((plan / "verification.json").read_text())
    assert [s["key"] for s in recorded["subtasks"] if s["hidden_space"]] == ["right_1"]
    before = tree_state(plan)
    exported = tmp_path / "exported"
    status, out, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", exported], capsys)
    assert_clean_refusal(status, err, "(right_1 behind obstacle_0)", "Nothing was written", "--hidden-space-clear")
    assert not exported.exists()
    status, out, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", exported,
                                "--hidden-space-clear"], capsys)
    assert status == 0 and (exported / "steps.yaml").is_file(), err[-3000:]
    status, out, err = run_lfd(["execute", "--out", plan], capsys)
    assert_clean_refusal(status, err, "the camera cannot see (right_1 behind obstacle_0)", "Nothing was run",
                         "--hidden-space-clear")
    assert tree_state(plan) == before
    status, out, err = run_lfd(["execute", "--out", plan, "--hidden-space-clear"], capsys)
    assert status == 0, err[-3000:]
    execution = json.loads((plan / "verification.json").read_text())["execution"]
    assert all(p["fastened"] and p["demonstrated_mm"] < 3.0 for p in execution["placement"].values())
    assert execution["collisions"] == []


def test_lfd_run_asks_whether_the_space_behind_the_tool_is_clear_and_a_no_runs_nothing(
        request, tmp_path, capsys, monkeypatch):
    """The collaborator at the terminal takes the learned order, then is asked about the
    space behind the toolbox; answering no, nothing runs and the run is recorded declined."""
    import io

    shutil.copy(source_database(request), tmp_path / "lfd.db")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.stdin", io.StringIO("\nn\n\n"))
    status, out, err = run_lfd(["run", "--scenario", BEHIND], capsys)
    assert status == 0, err[-3000:]
    assert "the plan goes where the camera cannot see (right_1 behind obstacle_0)" in out
    assert "is that space clear? [y/n]" in out
    assert "not executed: the space behind the tool is not known to be clear" in out
    summary = json.loads((tmp_path / "out" / "run.json").read_text())
    assert summary["stage"] == "declined" and "execution" not in summary


def test_lfd_run_says_which_hidden_side_of_a_tool_it_took_farther_out(request, tmp_path, capsys, monkeypatch):
    """The terminal lists what perception took farther out than it saw, beside the
    obstacles, before the person chooses an order; adaptation then keeps clear of the
    tool so reported (here it stands too near the right side part, and says so)."""
    import io

    shutil.copy(source_database(request), tmp_path / "lfd.db")
    scenario = _with_tool(tmp_path, Obstacle("case", ObjectPose(xy=(0.92, -0.28), yaw_deg=10.0),
                                             BoxShape((0.12, 0.05, 0.14))))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.stdin", io.StringIO("\nn\nn\n\n"))
    status, out, err = run_lfd(["run", "--scenario", scenario], capsys)
    assert "2 obstacle(s)" in out and "obstacle at (0.954, -0.257) m, 210 x 84 x 140 mm" in out, out[:3000]
    lines = [line for line in out.splitlines() if line.startswith("  perception: the tool at x 0.880, y -0.296: its ")]
    assert len(lines) == 3 and all("side is hidden from the camera; taken" in line for line in lines), out[:3000]
    assert "+y side is hidden from the camera; taken 55 mm farther out, up to the object beside it" in lines[2]
    assert out.index(lines[0]) < out.index("which order?")
    assert status == 1 and "an obstacle (21 x 8 x 14 cm at x 0.954, y -0.257) is 16 mm from the pick object" in out
    assert json.loads((tmp_path / "out" / "run.json").read_text())["stage"] == "refused"


@pytest.mark.slow
def test_a_tool_hidden_behind_a_taller_one_is_refused_not_struck(default_scenario, learned_model, originals):
    """``lfd evaluate --difficulty cluttered --scenes 100 --seed 1 --only 46``: a 22 cm
    tool 13 cm behind a 33 cm one shows the camera five pixels; perception reports the
    taller tool alone, and the plan verified clear of it goes behind it, where the
    gripper struck the hidden tool. Now the collaborator, looking, refuses the scene."""
    (job,) = scene_jobs(default_scenario, learned_model.task, n_scenes=100, seed=1, difficulty="cluttered",
                        only=[46])
    record = evaluate_scene(model_to_record(learned_model), [o.to_dict() for o in originals], job)
    assert record["outcome"] == "refused_perception", record
    assert "obstacle_2" in record["reason"] and "perception did not report" in record["reason"]
    assert record["hidden_space"] and "execution" not in record


def _raw_and_reported(scenario, originals):
    """(the tools as perception measured them, the perceived scene OnlinePhase reports)."""
    phase = OnlinePhase(scenario, originals)
    scene = phase.perceive()
    found = identify(scene.detections.objects, originals, frame=scene.frame, table_z=scene.detections.table_height)
    return found.obstacles, scene


def _outside_by(true: Obstacle, reported) -> float:
    """How far (m) the true tool's farthest footprint corner lies outside ``reported``'s."""
    corners = footprint_corners(true.pose.xy, true.pose.yaw_deg, true.shape.size)
    local = np.abs(to_box_frame(corners, reported.position[:2], reported.yaw)) - np.asarray(reported.size[:2]) / 2
    return float(max(0.0, local.max()))


def _nearest(objects, xy):
    return min(objects, key=lambda o: float(np.linalg.norm(np.asarray(o.position[:2]) - xy)))


def _with_tool(folder, tool: Obstacle):
    """behind_a_tool.yaml with ``tool`` beside the toolbox, written to ``folder`` and
    loaded (so checked as a user's scenario is: nothing intersects)."""
    (x, y), size = tool.pose.xy, tool.shape.size
    path = folder / f"{tool.name}_behind_the_toolbox.yaml"
    path.write_text(BEHIND.read_text().replace(
        "  - {name: toolbox,", f"  - {{name: {tool.name}, xy: [{x}, {y}], yaw_deg: {tool.pose.yaw_deg}, "
                               f"size: [{size[0]}, {size[1]}, {size[2]}]}}\n  - {{name: toolbox,"))
    return path


@pytest.mark.parametrize("case, stopped_by", [
    # its near end in the toolbox's shadow, its far piece cut off by it and dropped
    (Obstacle("case", ObjectPose(xy=(0.92, -0.28), yaw_deg=10.0), BoxShape((0.12, 0.05, 0.14))), "seen past"),
    # its near side hidden all the way to the toolbox
    (Obstacle("case", ObjectPose(xy=(0.97, -0.22), yaw_deg=10.0), BoxShape((0.10, 0.06, 0.20))), "another object"),
])
def test_a_tool_measured_short_behind_the_toolbox_is_reported_as_far_as_it_may_reach(originals, case, stopped_by,
                                                                                       tmp_path):
    """A tool standing partly in the toolbox's shadow is measured centimetres short on
    the hidden side (flagged uncertain). Reported, that side is pushed out until the
    depth image sees past it or it meets the toolbox: the report covers the tool within
    2 mm, says so, and the toolbox, seen whole, is reported as measured."""
    scenario = load_scenario(_with_tool(tmp_path, case))
    measured, scene = _raw_and_reported(scenario, originals)
    assert len(measured) == len(scene.obstacles) == 2
    short = _nearest(measured, case.pose.xy)
    assert _outside_by(case, short) > 0.01 and {"length", "width"} & set(short.uncertain)
    reported = _nearest(scene.obstacles, case.pose.xy)
    assert _outside_by(case, reported) <= 0.002, _outside_by(case, reported)
    assert reported.yaw == short.yaw and reported.uncertain == short.uncertain
    notes = [n for n in scene.detections.warnings if "hidden from the camera" in n]
    assert notes and all(f"x {short.position[0]:.3f}, y {short.position[1]:.3f}" in n for n in notes)
    ends = {"seen past": "to where the camera sees past it", "another object": "up to the object beside it"}
    assert any(ends[stopped_by] in n for n in notes), notes
    toolbox_true = scenario.obstacles[1]
    toolbox = _nearest(scene.obstacles, toolbox_true.pose.xy)
    assert np.allclose(toolbox.size, _nearest(measured, toolbox_true.pose.xy).size)
    assert _outside_by(toolbox_true, toolbox) <= 0.002
    toolbox_footprint = footprint_corners(toolbox.position[:2], math.degrees(toolbox.yaw), toolbox.size)
    reported_footprint = footprint_corners(reported.position[:2], math.degrees(reported.yaw), reported.size)
    assert not footprints_overlap(toolbox_footprint, reported_footprint, tolerance=0.003)
    if stopped_by == "another object":  # pushed up to the toolbox: it hides all between
        assert footprints_overlap(toolbox_footprint, reported_footprint, tolerance=-0.008)
