"""Pre-execution verification: Drake IK to joint trajectories, collisions and limits."""

import math

import numpy as np
import pytest

from lfd.adaptation import adapt_subtask
from lfd.online import subtask_motions
from tests.conftest import LFD
from verify.collision import CellChecker
from verify.trajectory import TrajectoryParameters, plan_arm_trajectory
from verify.verification import (
    ACCELERATION_LIMITS,
    VerificationParameters,
    verify_subtask,
)
from workcell import arm_kinematics, build_station
from workcell.arm_poses import REST
from workcell.objects import SceneObject, scene_objects, upright_pose
from workcell.poses import pose_from_row

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def model(learned_model):
    return learned_model


@pytest.fixture(scope="module")
def cell(default_scenario):
    station = build_station(default_scenario)
    parts = {o.name: o for o in scene_objects(station, station.create_context())}
    kinematics = arm_kinematics(default_scenario.models)
    return parts, kinematics


@pytest.fixture(scope="module")
def black(model, cell):
    """The black part's subtask on the default scene: adapted path and trajectory."""
    parts, kinematics = cell
    subtask = model.task.subtask("right_1")
    adapted = adapt_subtask(model["right_1"], subtask, parts, [])
    trajectory = plan_arm_trajectory(adapted.path, adapted.ee_on, adapted.ee_off, kinematics["right"], REST["right"])
    return subtask, adapted, trajectory


def verify(default_scenario, cell, subtask, adapted, trajectory, obstacles, parameters=None):
    parts, kinematics = cell
    checker = CellChecker.build(default_scenario, parts, obstacles)
    poses = {name: upright_pose(obj) for name, obj in parts.items()}
    kin = kinematics[subtask.arm]
    X_grasp = kin.tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
    verdict, _ = verify_subtask(subtask.key, trajectory, adapted.path, kin, checker, {"left": REST["left"]},
                                subtask.pick, subtask.place, X_grasp.inverse() @ poses[subtask.pick],
                                parts[subtask.pick].size, poses, parameters)
    return verdict


def test_ik_follows_the_path_within_the_tolerances_and_the_limits(black, cell):
    _, kinematics = cell
    subtask, adapted, trajectory = black
    parameters = TrajectoryParameters()
    kin = kinematics["right"]
    for step, q in zip(trajectory.waypoint_steps, trajectory.waypoint_q):
        X = kin.tcp_pose(q)
        target = pose_from_row(adapted.path[step, 1:])
        assert np.max(np.abs(X.translation() - target.translation())) <= parameters.position_tolerance + 1e-6
        angle = (X.rotation().inverse() @ target.rotation()).ToAngleAxis().angle()
        assert angle <= parameters.angle_tolerance + 1e-6
    assert np.max(np.abs(np.diff(trajectory.waypoint_q, axis=0))) < parameters.max_joint_step
    # Timed within the limits, still at the grasp and the release.
    dt = 0.005
    times = np.arange(0.0, trajectory.end_time, dt)
    q = np.array([trajectory.trajectory.value(t).ravel() for t in times])
    v = np.gradient(q, dt, axis=0)
    a = np.gradient(v, dt, axis=0)[2:-2]
    assert np.all(np.abs(v) <= kin.plant.GetVelocityUpperLimits() + 1e-6)
    assert np.all(np.abs(a) <= ACCELERATION_LIMITS * 1.05)
    for t in (trajectory.grasp_time, trajectory.release_time):
        assert np.linalg.norm(trajectory.trajectory.EvalDerivative(t, 1).ravel()) < 1e-6
    X_grasp = kin.tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
    assert np.linalg.norm(X_grasp.translation() - adapted.grasp[:3]) < 0.001
    assert trajectory.timing == "toppra"


def test_an_obstacle_in_the_way_is_caught_and_the_adapted_plan_passes(black, cell, model, default_scenario):
    parts, kinematics = cell
    subtask, plain, trajectory = black
    box = SceneObject("toolbox", (0.71, -0.19, 0.8 + 0.125), math.radians(30), (0.12, 0.10, 0.25))
    verdict = verify(default_scenario, cell, subtask, plain, trajectory, [box])
    assert not verdict.passed
    collision = verdict.violations[0]
    assert collision.kind == "collision" and "obstacle_0" in collision.between
    # It hits while carrying the part (the held part is a shape of the gripper body).
    assert trajectory.grasp_time < collision.time_s < trajectory.release_time
    adapted = adapt_subtask(model["right_1"], subtask, parts, [box])
    replanned = plan_arm_trajectory(adapted.path, adapted.ee_on, adapted.ee_off, kinematics["right"], REST["right"])
    verdict = verify(default_scenario, cell, subtask, adapted, replanned, [box])
    assert verdict.passed and verdict.min_clearance_m > 0
    assert verdict.max_path_error_m < 0.01


def test_a_thin_obstacle_between_two_samples_is_caught(black, cell, default_scenario):
    """With samples half a second apart, a 3 mm plate the held part passes through
    between two of them: no sample touches it, the certification between samples does."""
    subtask, adapted, trajectory = black
    kin = cell[1]["right"]
    parameters = VerificationParameters(resolution=0.5)
    tcp = lambda t: kin.tcp_pose(trajectory.trajectory.value(t).ravel()).translation()  # noqa: E731
    grid = np.arange(0.0, trajectory.end_time, parameters.resolution)
    carry = [t for t in grid if trajectory.grasp_time < t and t + parameters.resolution < trajectory.release_time]
    t0 = max(carry, key=lambda t: np.linalg.norm(tcp(t + parameters.resolution) - tcp(t)))
    pa, pb = tcp(t0), tcp(t0 + parameters.resolution)
    assert np.linalg.norm(pb - pa) > 0.12  # farther than the black part is long
    direction = (pb - pa) / np.linalg.norm(pb - pa)
    centre = 0.5 * (pa + pb) - [0, 0, 0.025]  # at the held part's middle height
    plate = SceneObject("plate", tuple(centre), math.atan2(direction[1], direction[0]), (0.003, 0.09, 0.02))
    verdict = verify(default_scenario, cell, subtask, adapted, trajectory, [plate], parameters)
    at = {t: min(world, own) for t, world, own in verdict.clearance_curve}
    assert at[t0] > 0 and at[t0 + parameters.resolution] > 0  # neither sample touches it
    assert not verdict.passed
    hit = verdict.violations[0]
    assert hit.kind == "collision" and "obstacle_0" in hit.between
    assert t0 < hit.time_s < t0 + parameters.resolution


@pytest.mark.long
def test_cli_plan_refuses_a_colliding_plan_and_executes_a_verified_one(nine_demos, tmp_path):
    import json
    import subprocess

    from models import resolve
    from workcell.scenario import DEFAULT_SCENARIO

    db = tmp_path / "robot.db"
    db.write_bytes(nine_demos.read_bytes())
    tall = tmp_path / "tall.yaml"
    tall.write_text(resolve(str(DEFAULT_SCENARIO)).read_text().replace(
        "obstacles: []", "obstacles:\n  - {name: toolbox, xy: [0.70, -0.20], yaw_deg: 30, size: [0.12, 0.10, 0.25]}"))
    refused = tmp_path / "refused"
    run = subprocess.run(LFD + ["plan", "--db", str(db), "--scenario", str(tall), "--out", str(refused)],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 1, run.stderr
    report = json.loads((refused / "verification.json").read_text())
    assert report["passed"] is False
    failed = [s for s in report["subtasks"] if not s["passed"]]
    assert failed and all(v["kind"] == "collision" for s in failed for v in s["violations"]), failed
    assert any("obstacle_0" in v["between"] for s in failed for v in s["violations"])
    assert not (refused / "preview.html").exists()
    run = subprocess.run(LFD + ["execute", "--out", str(refused)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 2 and "may not be executed" in run.stderr

    verified = tmp_path / "verified"
    run = subprocess.run(LFD + ["plan", "--db", str(db), "--out", str(verified)],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr + run.stdout
    report = json.loads((verified / "verification.json").read_text())
    assert report["passed"] is True and all(s["min_clearance_m"] > 0 for s in report["subtasks"])
    assert all(min(s["min_clearance_by_sub_path_m"].values()) == s["min_clearance_m"] for s in report["subtasks"])
    page = (verified / "preview.html").read_text()
    assert "meshcat" in page.lower() and len(page) > 1_000_000  # the animation of the whole plan
    run = subprocess.run(LFD + ["execute", "--out", str(verified)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    placement = json.loads((verified / "verification.json").read_text())["execution"]["placement"]
    assert set(placement) == {"top_part", "black_part", "left_side_part", "right_side_part"}
    # Placed where the demos placed them (relative to the base part); the catalogue's goal
    # is farther: the demos themselves missed it by millimetres (see README).
    assert all(p["demonstrated_mm"] < 3 and p["demonstrated_deg"] < 2 for p in placement.values())
    assert all(p["position_mm"] < 8 for p in placement.values())
    assert "Executed in the simulator" in (verified / "report.html").read_text()


@pytest.mark.long
def test_no_verified_plan_collides_in_the_simulator(model, default_scenario, cell):
    """Seeded scenes with obstacles: every plan verification passes runs without any
    contact it did not intend (and at least one does pass)."""
    from lfd.adaptation import AdaptationError
    from verify.plan import execution_plan, plan_scene
    from workcell.execution import Executor
    from workcell.scenes import random_scene

    kinematics = cell[1]
    executed = 0
    for seed in range(3):
        scenario = random_scene(default_scenario, np.random.default_rng(1000 + seed), max_shift=0.05,
                                max_turn_deg=20, obstacles=(1, 1))
        station = build_station(scenario)
        objects = {o.name: o for o in scene_objects(station, station.create_context())}
        parts = {n: o for n, o in objects.items() if n in scenario.parts}
        obstacles = [o for n, o in objects.items() if n not in scenario.parts]
        subtasks = model.task.subtasks
        try:
            adapted = [adapt_subtask(model[s.key], s, parts, obstacles) for s in subtasks]
        except AdaptationError:
            continue
        plan = plan_scene(scenario, subtask_motions(model, adapted), parts, obstacles, kinematics)
        if not plan.passed:
            continue
        joint_plan, boundaries = execution_plan(plan)
        executor = Executor(scenario, joint_plan)
        executor.run(settle=0.3)
        assert not executor.unintended_contacts([(pick, t0, t1) for _, pick, t0, t1 in boundaries]), seed
        assert executor.contacts  # the cups did touch their parts
        executed += 1
    assert executed >= 1


def test_the_contact_watch_sees_what_verification_refused(model, default_scenario, cell):
    """The tall box beside the right arm's path: verification refuses the plan; forced
    through (the gate bypassed here, on purpose) the simulator shows the forearm hitting it."""
    from dataclasses import replace as replaced

    from verify.plan import _joint_plan, plan_scene
    from workcell.execution import Executor
    from workcell.scenario import ObjectPose, Obstacle

    scenario = replaced(default_scenario, obstacles=(
        Obstacle(name="toolbox", pose=ObjectPose(xy=(0.70, -0.20), yaw_deg=30), size=(0.12, 0.10, 0.25)),))
    station = build_station(scenario)
    objects = {o.name: o for o in scene_objects(station, station.create_context())}
    parts = {n: o for n, o in objects.items() if n in scenario.parts}
    obstacles = [objects["toolbox"]]
    subtasks = [model.task.subtask("right_2")]
    adapted = [adapt_subtask(model["right_2"], subtasks[0], parts, obstacles)]
    plan = plan_scene(scenario, subtask_motions(model, adapted), parts, obstacles, cell[1])
    assert not plan.passed
    hit = plan.subtasks[0].verdict.violations[0]
    joint_plan, boundaries = _joint_plan(plan)  # the gate bypassed, for this test only
    executor = Executor(scenario, joint_plan)
    executor.run(settle=0.3)
    found = executor.unintended_contacts([(pick, t0, t1) for _, pick, t0, t1 in boundaries])
    assert found and any("toolbox" in (a, b) for _, a, b in found)
    first = min(t for t, a, b in found) - boundaries[0][2]
    assert abs(first - hit.time_s) < 0.5  # where verification said it would hit
