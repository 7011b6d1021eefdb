"""Pre-execution verification: Drake IK to joint trajectories, collisions and limits."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from lfd.adaptation import adapt_subtask
from lfd.online import subtask_motions
from tests.bad_inputs import run_lfd
from verify.collision import CellChecker
from verify.cup_orientation import contact_steps, steady_cup
from verify.trajectory import TrajectoryParameters, plan_arm_trajectory
from verify.verification import (
    VerificationParameters,
    distance_to_polyline,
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
    adapted = adapt_subtask(model["right_1"], subtask, parts, obstacles=[])
    trajectory = plan_arm_trajectory(adapted.path, adapted.ee_on, adapted.ee_off, kinematics=kinematics["right"],
                                     q_start=REST["right"])
    return subtask, adapted, trajectory


def verify(default_scenario, cell, subtask, adapted, trajectory, obstacles, parameters=None):
    parts, kinematics = cell
    checker = CellChecker.build(default_scenario, parts, obstacles)
    poses = {name: upright_pose(obj) for name, obj in parts.items()}
    kin = kinematics[subtask.arm]
    X_grasp = kin.tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
    verdict, _ = verify_subtask(subtask.key, trajectory, adapted.path, kinematics=kin, cell=checker,
                                other_q={"left": REST["left"]},
                                pick=subtask.pick, place=subtask.place, X_TP=X_grasp.inverse() @ poses[subtask.pick],
                                held_size=parts[subtask.pick].size, part_poses=poses, parameters=parameters)
    return verdict


def test_the_ik_puts_each_waypoint_on_the_path_by_the_closed_form(black, cell):
    """The black part's subtask: every waypoint's joints are the UR10's closed-form
    solution of its pose (Drake's IK program certified, no numerical solve), so the TCP
    is on the path at each (the numerical solve, pulled towards the previous waypoint,
    stopped at the edge of its 0.5 mm tolerance). Solved numerically instead, the same
    waypoints come out within the tolerance of those."""
    from verify.path_ik import PoseSolver

    _, kinematics = cell
    _, adapted, trajectory = black
    kin = kinematics["right"]
    parameters = TrajectoryParameters()
    contact = contact_steps(adapted.path, adapted.ee_on, adapted.ee_off, parameters.contact_zone)
    steadied = steady_cup(adapted.path, adapted.ee_on, adapted.ee_off, contact)
    assert trajectory.ik_solves["numerical"] == 0 and trajectory.ik_solves["closed form"] >= len(trajectory.waypoint_q)
    numerical = PoseSolver(kin, parameters)
    numerical._flange = None  # as for an arm the closed form does not describe
    for step, q in zip(trajectory.waypoint_steps[::10], trajectory.waypoint_q[::10]):
        target = pose_from_row(steadied[step, 1:])
        assert np.linalg.norm(kin.tcp_pose(q).translation() - target.translation()) < 1e-9
        q_numerical = numerical.solve(target, q + 0.01, tight=bool(contact[step]))
        offset = np.abs(kin.tcp_pose(q_numerical).translation() - target.translation()).max()
        assert offset <= parameters.position_tolerance + 1e-7
    assert numerical.numerical_solves > 0 and numerical.closed_form_solves == 0


def test_a_pose_at_a_joint_limit_is_solved_a_little_inside_it(cell):
    """A TCP pose whose exact joints put wrist 3 4 mrad short of its two turns (seed 1's
    hard scene 44, where a carry's turn ends there): SNOPT's solution keeps 10 mrad from
    the limit, within the path's orientation tolerance, so that the spline through it
    does not swing past the limit, which verification refuses."""
    from verify.path_ik import SOLVED_LIMIT_MARGIN_RAD, PoseSolver

    kin = cell[1]["right"]
    parameters = TrajectoryParameters()
    q_exact = np.array([0.26, -1.08, 2.28, -2.76, -1.57, kin.upper[5] - 0.004])
    solver = PoseSolver(kin, parameters)
    q = solver.solve(kin.tcp_pose(q_exact), q_exact)
    assert q is not None and solver.numerical_solves == 1  # the closed form is within 50 mrad of the limit
    assert np.all(q <= np.asarray(kin.upper) - SOLVED_LIMIT_MARGIN_RAD + 1e-9)
    assert q[5] == pytest.approx(kin.upper[5] - SOLVED_LIMIT_MARGIN_RAD, abs=1e-4)
    X, target = kin.tcp_pose(q), kin.tcp_pose(q_exact)
    assert np.abs(X.translation() - target.translation()).max() <= parameters.position_tolerance + 1e-7
    angle = math.acos(min(1.0, (np.trace(X.rotation().matrix().T @ target.rotation().matrix()) - 1) / 2))
    assert angle <= parameters.angle_tolerance + 1e-7


def test_ik_follows_the_path_within_the_tolerances_and_the_limits(black, cell):
    _, kinematics = cell
    subtask, adapted, trajectory = black
    parameters = TrajectoryParameters()
    kin = kinematics["right"]
    # Each waypoint where the path has it, within the tolerances; where the cup comes down
    # onto the part and lifts off it, and sets it down (within the contact zone of the
    # grasp and the release), held still there, and to the tighter tolerances.
    contact = contact_steps(adapted.path, adapted.ee_on, adapted.ee_off, parameters.contact_zone)
    steadied = steady_cup(adapted.path, adapted.ee_on, adapted.ee_off, contact)
    assert {adapted.ee_on, adapted.ee_off} <= set(trajectory.waypoint_steps[contact[trajectory.waypoint_steps]])
    for step, q in zip(trajectory.waypoint_steps, trajectory.waypoint_q):
        X = kin.tcp_pose(q)
        target = pose_from_row(steadied[step, 1:])
        position, angle = (parameters.contact_position_tolerance, parameters.target_angle_tolerance) if \
            contact[step] else (parameters.position_tolerance, parameters.angle_tolerance)
        assert np.max(np.abs(X.translation() - target.translation())) <= position + 1e-7
        assert (X.rotation().inverse() @ target.rotation()).ToAngleAxis().angle() <= angle + 1e-6
    # The timed motion itself, wherever its TCP is within 2 cm of the grasp or the release
    # while the cup comes down onto the part, lifts it and sets it down: on the path to
    # within half a millimetre, the cup turned less than 0.3 degrees from the steadied
    # orientation of a path step within 2 mm (0.5-0.7 before the contact zone, the IK's
    # tolerance along the rest of the path; the joint spline between the zone's waypoints
    # adds up to 0.2). (After the release the cup lifts off a part it no longer holds.)
    ends = adapted.path[[adapted.ee_on, adapted.ee_off], 1:4]
    near = 0
    for t in np.arange(0.0, trajectory.release_time, 0.005):
        X = kin.tcp_pose(trajectory.trajectory.value(t).ravel())
        if np.min(np.linalg.norm(ends - X.translation(), axis=1)) > 0.02:
            continue
        near += 1
        # The sub-path it is on: down to the grasp or the carry (the way down and the way
        # up pass the same points, with the cup turned differently).
        lo, hi = (0, adapted.ee_on) if t <= trajectory.grasp_time else (adapted.ee_on, adapted.ee_off)
        piece = adapted.path[lo: hi + 1]
        assert distance_to_polyline(X.translation()[None], piece[:, 1:4])[0] < 0.0005, t
        gaps = np.linalg.norm(piece[:, 1:4] - X.translation(), axis=1)
        nearby = lo + np.union1d(np.flatnonzero(gaps < 0.002), [np.argmin(gaps)])
        turn = min((X.rotation().inverse() @ pose_from_row(steadied[k, 1:]).rotation()).ToAngleAxis().angle()
                   for k in nearby)
        assert math.degrees(turn) < 0.3, t
    assert near > 100
    assert np.max(np.abs(np.diff(trajectory.waypoint_q, axis=0))) < parameters.max_joint_step
    # Timed within the limits, still at the grasp and the release.
    dt = 0.005
    times = np.arange(0.0, trajectory.end_time, dt)
    q = np.array([trajectory.trajectory.value(t).ravel() for t in times])
    v = np.gradient(q, dt, axis=0)
    a = np.gradient(v, dt, axis=0)[2:-2]
    assert np.all(np.abs(v) <= kin.plant.GetVelocityUpperLimits() + 1e-6)
    assert np.all(np.abs(a) <= kin.plant.GetAccelerationUpperLimits() * 1.05)
    for t in (trajectory.grasp_time, trajectory.release_time):
        assert np.linalg.norm(trajectory.trajectory.EvalDerivative(t, 1).ravel()) < 1e-6
    X_grasp = kin.tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
    assert np.linalg.norm(X_grasp.translation() - adapted.grasp[:3]) < 0.001
    assert trajectory.timing == "toppra"
    # It starts and ends where the arm stands, joined to the path by joint moves that are
    # part of it (and so verified with it), none on the path's first or last point.
    assert np.allclose(trajectory.trajectory.value(0.0).ravel(), REST["right"], atol=1e-9)
    assert np.allclose(trajectory.trajectory.value(trajectory.end_time).ravel(), REST["right"], atol=1e-9)
    assert np.abs(trajectory.waypoint_q[0] - REST["right"]).max() > 1e-3  # the path starts off rest
    (in_start, in_end), (out_start, out_end) = trajectory.joint_moves
    assert in_start == 0.0 < in_end < trajectory.grasp_time < trajectory.release_time < out_start < out_end
    assert out_end == pytest.approx(trajectory.end_time)


def test_a_plan_that_does_not_start_at_rest_is_not_executed(black, cell, default_scenario):
    """A plan (say, from an older plan file) whose trajectory starts on the path rather
    than at rest would need a move nobody verified: execution refuses it, saying so."""
    import dataclasses

    from pydrake.trajectories import PiecewisePolynomial

    from verify.plan import NotVerifiedError, PlannedSubtask, ScenePlan, execution_plan

    subtask, adapted, trajectory = black
    verdict = verify(default_scenario, cell, subtask, adapted, trajectory, [])
    assert verdict.passed
    planned = PlannedSubtask(subtask.key, subtask.arm, subtask.pick, subtask.place, trajectory, verdict)
    execution_plan(ScenePlan([subtask.key], [planned], {}))  # as planned: accepted
    (_, t0), (t1, _) = trajectory.joint_moves
    times = np.linspace(t0, t1, 200)
    on_the_path = PiecewisePolynomial.FirstOrderHold(
        times - t0, np.array([trajectory.trajectory.value(t).ravel() for t in times]).T)
    planned.trajectory = dataclasses.replace(trajectory, trajectory=on_the_path)
    with pytest.raises(NotVerifiedError, match=r"right_1's trajectory starts 0\.\d+ rad from the right arm's rest"):
        execution_plan(ScenePlan([subtask.key], [planned], {}))


def _every_motion_verified(plan, joint_plan, boundaries) -> None:
    """The simulator's joint plan moves each arm only inside its own subtasks' windows,
    along their verified trajectories, and holds it at rest everywhere else."""
    windows = [(s, t0) for s, (_, _, t0, _) in zip(plan.subtasks, boundaries)]
    end = max(t1 for *_, t1 in boundaries) + 0.5
    for t in np.arange(0.0, end, 0.05):
        moving = {s.arm: (s, t - t0) for s, t0 in windows if t0 <= t <= t0 + s.trajectory.end_time}
        for arm, trajectory in joint_plan.trajectories.items():
            q = trajectory.value(t).ravel()
            if arm in moving:
                s, local = moving[arm]
                expected = s.trajectory.trajectory.value(local).ravel()
            else:
                expected = REST[arm]
            assert np.abs(q - expected).max() < 2e-3, (arm, t)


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
    adapted = adapt_subtask(model["right_1"], subtask, parts, obstacles=[box])
    replanned = plan_arm_trajectory(adapted.path, adapted.ee_on, adapted.ee_off, kinematics=kinematics["right"],
                                    q_start=REST["right"])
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
def test_cli_plan_refuses_a_colliding_plan_and_executes_a_verified_one(nine_demos, tmp_path, capsys):
    import json

    from models import resolve
    from workcell.scenario import DEFAULT_SCENARIO

    db = tmp_path / "robot.db"
    db.write_bytes(nine_demos.read_bytes())
    tall = tmp_path / "tall.yaml"
    tall.write_text(resolve(str(DEFAULT_SCENARIO)).read_text().replace(
        "obstacles: []", "obstacles:\n  - {name: toolbox, xy: [0.70, -0.20], yaw_deg: 30, size: [0.12, 0.10, 0.25]}"
                         "\n  - {name: board, xy: [1.08, -0.40], yaw_deg: 0, size: [0.06, 0.12, 0.28]}"))
    # The right arm's forearm hits the toolbox or, on the other wrist branch, the board
    # (with the demos' arms only and each subtask in one motion: the left arm would do
    # right_2, or the right arm with a regrasp).
    refused = tmp_path / "refused"
    status, _, err = run_lfd(["plan", "--db", db, "--scenario", tall, "--out", refused, "--demonstrated-arms",
                              "--one-motion"], capsys)
    assert status == 1, err
    report = json.loads((refused / "verification.json").read_text())
    assert report["passed"] is False
    failed = [s for s in report["subtasks"] if not s["passed"]]
    assert failed and all(v["kind"] == "collision" for s in failed for v in s["violations"]), failed
    assert any(v["between"][1].startswith("obstacle_") for s in failed for v in s["violations"])
    # The collision is in transit, to an obstacle, and its group says so, the margin beside it.
    assert any(s["clearance"]["transit"]["obstacles"]["distance_m"] <= s["clearance"]["transit"]["obstacles"]
               ["required_m"] for s in failed)
    assert not (refused / "preview.html").exists()
    status, _, err = run_lfd(["execute", "--out", refused], capsys)
    assert status == 2 and "may not be executed" in err

    verified = tmp_path / "verified"
    status, out, err = run_lfd(["plan", "--db", db, "--out", verified], capsys)
    assert status == 0, err + out
    report = json.loads((verified / "verification.json").read_text())
    assert report["passed"] is True and all(s["min_clearance_m"] > 0 for s in report["subtasks"])
    assert all(min(s["min_clearance_by_sub_path_m"].values()) == s["min_clearance_m"] for s in report["subtasks"])
    assert report["format"] == "lfd-verification 3"
    assert report["checks"]["obstacle_padding_m"] == 0.005 and report["checks"]["min_singular_value_m_per_rad"] > 0
    for s in report["subtasks"]:
        groups = [*s["clearance"]["transit"].values(), *s["clearance"]["approach"].values()]
        assert set(s["clearance"]["transit"]) == {"obstacles", "other arm", "torso", "table", "parts"}
        # Every pair the headline saw is in one group: the nearest group is the headline.
        assert min(g["distance_m"] for g in groups if g["distance_m"] is not None) == s["min_clearance_m"]
        assert all(g["required_m"] == report["checks"]["min_clearance_m"] for g in groups)
        # In the default scene the headline is the held part over its place, an intended approach.
        assert s["clearance"]["approach"]["release"]["distance_m"] < s["clearance"]["transit"]["torso"]["distance_m"]
    page = (verified / "preview.html").read_text()
    assert "meshcat" in page.lower() and len(page) > 1_000_000  # the animation of the whole plan
    status, _, err = run_lfd(["execute", "--out", verified], capsys)
    assert status == 0, err
    placement = json.loads((verified / "verification.json").read_text())["execution"]["placement"]
    assert set(placement) == {"top_part", "black_part", "left_side_part", "right_side_part"}
    # Placed where the demos placed them (relative to the base part); the catalogue's goal
    # is farther: the demos themselves missed it by millimetres (docs/demonstrations.md).
    assert all(p["demonstrated_mm"] < 3 and p["demonstrated_deg"] < 2 for p in placement.values())
    assert all(p["position_mm"] < 8 for p in placement.values())
    assert "Executed in the simulator" in (verified / "report.html").read_text()


def test_each_joints_position_is_drawn_against_its_own_limits(black, cell):
    from types import SimpleNamespace

    from matplotlib.colors import to_rgb

    from verify.report import JOINT_NAMES, joint_position_figure

    _, kinematics = cell
    plant = kinematics["right"].plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    fig = joint_position_figure(SimpleNamespace(key="right_1", trajectory=black[2]), kinematics["right"])
    assert upper[2] == pytest.approx(math.pi) and upper[5] == pytest.approx(2 * math.pi)
    for j, ax in enumerate(fig.axes):
        assert ax.get_title().startswith(JOINT_NAMES[j])
        trace, *limits = [line for line in ax.get_lines() if len(line.get_xdata()) != 2 or
                          line.get_xdata()[0] != line.get_xdata()[1]]  # the trace, then its limits
        assert sorted(line.get_ydata()[0] for line in limits) == pytest.approx([lower[j], upper[j]])
        assert all(to_rgb(line.get_color()) == to_rgb("tab:red") for line in limits)
        assert to_rgb(trace.get_color()) != to_rgb("tab:red")
        assert ax.get_ylim()[0] < lower[j] and ax.get_ylim()[1] > upper[j]


def test_clearance_groups_read_back_and_an_older_file_reads_without_them():
    from verify.clearance_groups import ClearanceGroups, GroupClearance
    from verify.collision import Contact

    near = GroupClearance("torso", Contact(1.5, 0.0523, "upper_arm_link", "torso"), 0.0, "the torso")
    far = GroupClearance("other arm", None, 0.0, "the other arm")
    release = GroupClearance("release", Contact(9.4, 0.0039, "gripper_body", "base_part"), 0.0, "the parts")
    grasp = GroupClearance("grasp", None, 0.0, "the parts")
    groups = ClearanceGroups({"torso": near, "other arm": far}, {"grasp": grasp, "release": release}, 0.1, 0.15)
    assert ClearanceGroups.from_dict(groups.to_dict()) == groups
    assert groups.smallest_transit() is near
    assert near.describe(0.15) == "52.3 mm (required > 0 mm): upper_arm_link / torso at 1.50 s"
    assert far.describe(0.15) == "> 150 mm (required > 0 mm): nothing nearer"
    assert ClearanceGroups.from_dict(None) is None  # lfd-verification 2 has no "clearance"


def _parts_and_obstacles(scenario) -> tuple:
    """(parts by name, obstacles): ``scenario``'s objects as they stand in the simulator."""
    station = build_station(scenario)
    objects = {o.name: o for o in scene_objects(station, station.create_context())}
    parts = {n: o for n, o in objects.items() if n in scenario.parts}
    return parts, [o for n, o in objects.items() if n not in scenario.parts]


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
        parts, obstacles = _parts_and_obstacles(scenario)
        subtasks = model.task.subtasks
        try:
            adapted = [adapt_subtask(model[s.key], s, parts, obstacles=obstacles) for s in subtasks]
        except AdaptationError:
            continue
        plan = plan_scene(scenario, subtask_motions(model, adapted), parts=parts, obstacles=obstacles,
                          kinematics=kinematics)
        if not plan.passed:
            continue
        joint_plan, boundaries = execution_plan(plan)
        _every_motion_verified(plan, joint_plan, boundaries)
        executor = Executor(scenario, joint_plan)
        executor.run(settle=0.3)
        assert not executor.unintended_contacts([(pick, t0, t1) for _, pick, t0, t1 in boundaries]), seed
        assert executor.contacts  # the cups did touch their parts
        executed += 1
    assert executed >= 1


def _right_2_in(model, scenario):
    """(scenario, parts, obstacles, motions): the right arm's subtask right_2 adapted to
    ``scenario``'s parts and obstacles as they stand in the simulator."""
    parts, obstacles = _parts_and_obstacles(scenario)
    adapted = [adapt_subtask(model["right_2"], model.task.subtask("right_2"), parts, obstacles=obstacles)]
    return scenario, parts, obstacles, subtask_motions(model, adapted)


@pytest.fixture(scope="module")
def toolbox_scene(model, default_scenario):
    """A tall toolbox beside the right arm's way to the right side part, where the
    forearm comes down on the usual wrist branch: (scenario, parts, obstacles, motions)."""
    from dataclasses import replace as replaced

    from workcell.obstacle_shapes import BoxShape
    from workcell.scenario import ObjectPose, Obstacle

    scenario = replaced(default_scenario, obstacles=(
        Obstacle(name="toolbox", pose=ObjectPose(xy=(0.70, -0.20), yaw_deg=30), shape=BoxShape((0.12, 0.10, 0.25))),))
    return _right_2_in(model, scenario)


def test_the_contact_watch_sees_what_verification_refused(toolbox_scene, cell):
    """The tall box beside the right arm's path: on the usual wrist branch verification
    refuses the motion; forced through (the gate bypassed here, on purpose) the simulator
    shows the forearm hitting it."""
    from verify.plan import _joint_plan, verify_scene
    from workcell.execution import Executor

    scenario, parts, obstacles, motions = toolbox_scene
    kinematics = cell[1]
    motion = motions[0]
    usual = plan_arm_trajectory(motion.path, motion.ee_on, motion.ee_off, kinematics=kinematics["right"],
                                q_start=REST["right"])
    plan = verify_scene(scenario, motions, {motion.key: usual}, parts=parts, obstacles=obstacles, kinematics=kinematics)
    assert not plan.passed
    hit = plan.subtasks[0].verdict.violations[0]
    assert hit.kind == "collision" and hit.between == ("forearm_link", "obstacle_0")
    joint_plan, boundaries = _joint_plan(plan)  # the gate bypassed, for this test only
    executor = Executor(scenario, joint_plan)
    executor.run(settle=0.3)
    found = executor.unintended_contacts([(pick, t0, t1) for _, pick, t0, t1 in boundaries])
    assert found and any("toolbox" in (a, b) for _, a, b in found)
    first = min(t for t, a, b in found) - boundaries[0][2]
    assert abs(first - hit.time_s) < 0.5  # where verification said it would hit


def _back_at_rest_and_run_cleanly(scenario, plan, part: str) -> None:
    """A one-subtask plan of the right arm that passed on another branch: back at rest
    at its end, the TCP off the path only in the joint moves; run in the simulator,
    without a contact it did not intend, ``part`` fastened at its goal."""
    from verify.plan import execution_plan
    from workcell.execution import Executor

    trajectory = plan.subtasks[0].trajectory
    assert np.allclose(trajectory.trajectory.value(trajectory.end_time).ravel(), REST["right"], atol=1e-6)
    assert plan.subtasks[0].verdict.max_path_error_m < VerificationParameters().max_path_error
    joint_plan, boundaries = execution_plan(plan)
    executor = Executor(scenario, joint_plan)
    executor.run(settle=0.3)
    assert not executor.unintended_contacts([(pick, t0, t1) for _, pick, t0, t1 in boundaries])
    error = executor.fasten(part)  # raises when it lies too far from its goal
    assert error.position_m < 0.003 and error.angle_deg < 2.0


def test_the_forearm_clears_the_tall_box_on_the_other_wrist_branch(toolbox_scene, cell):
    """The same scene planned: the motion is planned again on the other wrist branch
    (joint moves into it and back at rest), verification passes it, and the simulator
    runs it without touching anything it should not, the part fastened at its goal."""
    from verify.plan import plan_scene

    scenario, parts, obstacles, motions = toolbox_scene
    kinematics = cell[1]
    plan = plan_scene(scenario, motions, parts=parts, obstacles=obstacles, kinematics=kinematics)
    assert plan.passed, plan.subtasks[0].violations
    trajectory = plan.subtasks[0].trajectory
    (in_start, in_end), (out_start, out_end) = trajectory.joint_moves
    assert in_start == 0.0 and in_end < trajectory.grasp_time < trajectory.release_time < out_start
    assert out_end == pytest.approx(trajectory.end_time)
    # Wrist 2 turned the other way along the path, and back at rest at the end.
    q_grasp = trajectory.trajectory.value(trajectory.grasp_time).ravel()
    assert math.sin(q_grasp[4]) * math.sin(REST["right"][4]) < 0
    _back_at_rest_and_run_cleanly(scenario, plan, "right_side_part")


@pytest.fixture(scope="module")
def tall_tool_scene(model, default_scenario):
    """A 30 cm tool 16 cm beside the right side part, on the side of the line from the
    right shoulder to the part where the UR10's upper arm and forearm pass (they are
    offset sideways from its pan axis): (scenario, parts, obstacles, motions)."""
    from dataclasses import replace as replaced

    from workcell.obstacle_shapes import BoxShape
    from workcell.scenario import ObjectPose, Obstacle

    parts = dict(default_scenario.parts)
    parts["right_side_part"] = ObjectPose(xy=(0.870, -0.323), yaw_deg=154.0)
    scenario = replaced(default_scenario, parts=parts, obstacles=(
        Obstacle(name="tool", pose=ObjectPose(xy=(0.819, -0.481), yaw_deg=-9.7),
                 shape=BoxShape((0.184, 0.118, 0.297))),))
    return _right_2_in(model, scenario)


@pytest.mark.long
def test_the_arm_clears_a_tall_tool_beside_the_part_on_the_other_shoulder_branch(tall_tool_scene, cell):
    """On either wrist branch the forearm comes down on the tool; planned on the other
    shoulder branch (the pan turned, the links on the tool's far side; joint moves in
    and out at rest), verification passes the motion, and the simulator runs it
    without touching anything it should not, the part fastened at its goal."""
    from verify.plan import plan_scene, verify_scene

    scenario, parts, obstacles, motions = tall_tool_scene
    kinematics = cell[1]
    motion = motions[0]
    pans = []
    for flip_wrist in (False, True):
        trajectory = plan_arm_trajectory(motion.path, motion.ee_on, motion.ee_off, kinematics=kinematics["right"],
                                         q_start=REST["right"], flip_wrist=flip_wrist)
        wrist_branch = verify_scene(scenario, motions, {motion.key: trajectory}, parts=parts, obstacles=obstacles,
                                    kinematics=kinematics)
        hits = {v.between for v in wrist_branch.subtasks[0].violations if v.kind == "collision"}
        assert ("forearm_link", "obstacle_0") in hits, (flip_wrist, hits)
        pans.append(trajectory.trajectory.value(trajectory.grasp_time).ravel()[0])
    plan = plan_scene(scenario, motions, parts=parts, obstacles=obstacles, kinematics=kinematics)
    assert plan.passed, plan.subtasks[0].violations
    trajectory = plan.subtasks[0].trajectory
    assert any("other shoulder branch" in note for note in trajectory.notes)
    pan = trajectory.trajectory.value(trajectory.grasp_time).ravel()[0]
    assert all(abs(math.remainder(pan - other, 2 * math.pi)) > 1.0 for other in pans)  # the pan's other solution
    _back_at_rest_and_run_cleanly(scenario, plan, "right_side_part")


# Hard scene 181 of ``lfd evaluate`` (seed 0): parts (x, y, yaw deg), tools ((x, y, yaw deg), size).
_SCENE_181 = ({"base_part": (0.8062831700, 0.1072542749, -131.3370934871),
               "top_part": (0.5023492356, 0.3421650576, -160.9494260461),
               "black_part": (0.4794222633, -0.3445556662, -73.4074474990),
               "left_side_part": (0.8306413651, 0.4834563667, 170.8351873124),
               "right_side_part": (0.9660757789, -0.2588453645, -15.1780024868)},
              [((0.7990179658, 0.3339458263, -29.3421764865), (0.1225043322, 0.0450900586, 0.1304671495)),
               ((0.8998735313, -0.0687581090, -47.5778454478), (0.1572396157, 0.0613335334, 0.2144640305)),
               ((0.6537083773, 0.2251794551, 56.0030846619), (0.0881939942, 0.0774676641, 0.0907479833))])


@pytest.mark.long
def test_an_arm_passing_a_tool_closer_than_the_padding_is_refused_and_planned_on_another_branch(
        model, cell, default_scenario):
    """Hard scene 181, its 21 cm tool set 2 mm farther from the carry: the black part's
    carry takes the right arm's wrist 0.75 mm past it (in the hard run, with the tool
    where it stood, 0.4 mm, and the simulator touched the tool; with the IK's waypoints
    on the path rather than up to 0.5 mm short of them, 0.76 mm into it, which
    verification refuses unpadded too). Against the tool grown by the padding the robot
    keeps from obstacles, verification refuses the motion, naming the wrist and the
    tool; planned, the subtask passes on another branch of the arm."""
    from dataclasses import replace as replaced

    from verify.collision import OBSTACLE_PADDING
    from verify.plan import plan_scene
    from workcell.obstacle_shapes import BoxShape
    from workcell.scenario import ObjectPose, Obstacle

    placed, tools = _SCENE_181
    (x, y, yaw), size = tools[1]
    tools = [tools[0], ((x, y - 0.002, yaw), size), tools[2]]
    scenario = replaced(default_scenario, parts={n: ObjectPose(xy=p[:2], yaw_deg=p[2]) for n, p in placed.items()},
                        obstacles=tuple(Obstacle(f"tool_{k}", ObjectPose(xy=pose[:2], yaw_deg=pose[2]), BoxShape(size))
                                        for k, (pose, size) in enumerate(tools)))
    parts, obstacles = _parts_and_obstacles(scenario)
    kinematics = cell[1]
    subtask = model.task.subtask("right_1")
    adapted = adapt_subtask(model["right_1"], subtask, parts, obstacles=obstacles,
                            shoulder=kinematics["right"].shoulder_position())
    # As it was planned when it touched (the cup within 0.5 degrees at the grasp and release too).
    loose = TrajectoryParameters(target_angle_tolerance=TrajectoryParameters().angle_tolerance)
    usual = plan_arm_trajectory(adapted.path, adapted.ee_on, adapted.ee_off, kinematics=kinematics["right"],
                                q_start=REST["right"], parameters=loose)
    poses = {name: upright_pose(obj) for name, obj in parts.items()}
    X_grasp = kinematics["right"].tcp_pose(usual.trajectory.value(usual.grasp_time).ravel())
    verdicts = {}
    for padding in (0.0, OBSTACLE_PADDING):
        checker = CellChecker.build(scenario, parts, obstacles, obstacle_padding=padding)
        verdicts[padding], _ = verify_subtask("right_1", usual, adapted.path, kinematics=kinematics["right"],
                                              cell=checker,
                                              other_q={"left": REST["left"]}, pick="black_part", place="base_part",
                                              X_TP=X_grasp.inverse() @ poses["black_part"],
                                              held_size=parts["black_part"].size, part_poses=poses)
    wrist = verdicts[0.0].body_clearance["wrist_1_link"]
    assert verdicts[0.0].passed and 0.0 < wrist.distance < OBSTACLE_PADDING  # the scene is what it says
    assert not verdicts[OBSTACLE_PADDING].passed
    hit = verdicts[OBSTACLE_PADDING].violations[0]
    assert hit.kind == "collision" and hit.between == ("wrist_1_link", wrist.other_body)
    assert wrist.other_body.startswith("obstacle_")
    plan = plan_scene(scenario, subtask_motions(model, [adapted]), parts=parts, obstacles=obstacles,
                      kinematics=kinematics)
    assert plan.passed and any("other" in note for note in plan.subtasks[0].trajectory.notes)  # another branch


@pytest.mark.long
def test_a_part_turned_a_quarter_turn_is_set_down_square(model, cell, default_scenario):
    """Hard scene 198: the left side part turned 86 degrees from the demos'. With the cup
    up to 0.5 degrees off at the grasp and the release (the IK's tolerance along the
    path) the simulator set it down 1.9 degrees from its goal, alone (2.2 in the whole
    scene; 2 is the tolerance); with the IK keeping 0.05 degrees there, 1.5; with the cup
    held still and the waypoints tight within 3 cm of the grasp and the release (the
    contact zone), under 0.7."""
    from dataclasses import replace as replaced

    from verify.plan import execution_plan, plan_scene
    from workcell.execution import Executor
    from workcell.scenario import ObjectPose

    placed = {"base_part": (0.8578292920, 0.0253498779, 146.8233781088),
              "top_part": (0.4922956435, 0.3782764650, -117.9500230275),
              "black_part": (0.7499083674, -0.3959255143, 21.6946376622),
              "left_side_part": (0.9886393717, 0.4283418805, -86.2899063609),
              "right_side_part": (1.0923922434, -0.3668850456, -61.5700356589)}
    scenario = replaced(default_scenario, parts={n: ObjectPose(xy=p[:2], yaw_deg=p[2]) for n, p in placed.items()})
    parts, _ = _parts_and_obstacles(scenario)
    kinematics = cell[1]
    subtask = model.task.subtask("left_2")
    adapted = adapt_subtask(model["left_2"], subtask, parts, obstacles=[],
                            shoulder=kinematics["left"].shoulder_position())
    plan = plan_scene(scenario, subtask_motions(model, [adapted]), parts=parts, obstacles=[], kinematics=kinematics)
    assert plan.passed
    joint_plan, boundaries = execution_plan(plan)
    executor = Executor(scenario, joint_plan)
    executor.run(settle=0.3)
    assert not executor.unintended_contacts([(pick, t0, t1) for _, pick, t0, t1 in boundaries])
    error = executor.fasten("left_side_part")
    assert error.position_m < 0.003 and error.angle_deg < 0.7, (error.position_m, error.angle_deg)


def test_the_descent_onto_a_part_the_demos_paused_above_stays_on_the_path(model, cell, default_scenario):
    """Hard scene 84: the demos paused above the top part before the grasp, which left two
    joint waypoints 1e-4 rad apart at the foot of the 3 cm descent. The timing spline
    through them swung the TCP 12 mm off the descent, and verification refused the scene
    (10 mm is the bound). With such near twins one knot, the scene passes, every subtask
    within 2 mm of its path up to the release (the descents and carries, among the parts)
    and within 3 mm after it (the timing spline's own bend on the retreat: 1.8-2.1 mm), and
    timed by Toppra (its default grid found a speed of zero on one of them, which the
    fallback timed at 23 s against Toppra's 4.4 on a denser grid)."""
    from lfd.evaluation import scene_jobs
    from lfd.online import OnlinePhase

    job = scene_jobs(default_scenario, model.task, n_scenes=200, seed=0, difficulty="hard", only=[84])[0]
    phase = OnlinePhase(job.scenario, list(cell[0].values()), model=model)  # the demos' scene's objects
    plan = phase.plan(phase.perceive(), list(job.order))
    assert plan.passed, [v.describe() for s in plan.subtasks for v in s.violations]
    for s in plan.subtasks:
        times, errors = np.array(s.verdict.path_error_curve).T
        up_to_release = times <= s.trajectory.release_time
        assert errors[up_to_release].max() < 0.002, (s.key, errors[up_to_release].max())
        assert s.verdict.max_path_error_m < 0.003, (s.key, s.verdict.max_path_error_m)
        assert s.trajectory.timing == "toppra", (s.key, s.trajectory.notes)


def test_a_carry_that_takes_wrist_3_to_its_limit_keeps_within_it(model, cell, default_scenario):
    """Hard scene 34: the right side part's carry turns wrist 3 to 0.2 mrad of its limit of
    two turns at the exact IK solution, and the spline through such waypoints swung 1.5
    mrad past it (verification refused the subtask). Near a limit the waypoint is solved
    by SNOPT, which stops where the orientation tolerance first allows: the scene passes,
    every joint within its limits all along, and the closed form did the other waypoints."""
    from lfd.evaluation import scene_jobs
    from lfd.online import OnlinePhase
    from verify.timing import joint_samples

    job = scene_jobs(default_scenario, model.task, n_scenes=200, seed=0, difficulty="hard", only=[34])[0]
    phase = OnlinePhase(job.scenario, list(cell[0].values()), model=model)
    plan = phase.plan(phase.perceive(), list(job.order))
    assert plan.passed, [v.describe() for s in plan.subtasks for v in s.violations]
    kin = cell[1]["right"]
    right_2 = next(s for s in plan.subtasks if s.key == "right_2")
    _, q, _, _ = joint_samples(right_2.trajectory.trajectory)
    assert np.all(q <= kin.upper) and np.all(q >= kin.lower) and q[:, 5].max() > kin.upper[5] - 0.1
    solves = right_2.trajectory.ik_solves
    assert solves["numerical"] > 0 and solves["closed form"] > 5 * solves["numerical"], solves


def test_the_other_wrist_branch_is_tried_with_wrist_2_turned_either_way(model, cell, default_scenario):
    """Hard scene 89: a tool stands under the left arm's forearm on the way to the left
    side part's goal, which the other wrist branch clears. Wrist 2 reaches that branch by
    half a turn either way from rest, equally far; the turn nearest by a hair sweeps wrist
    3 through the forearm, and verification refuses it. The other turn is planned too,
    and the scene passes on it."""
    from lfd.evaluation import scene_jobs
    from lfd.online import OnlinePhase

    job = scene_jobs(default_scenario, model.task, n_scenes=200, seed=0, difficulty="hard", only=[89])[0]
    phase = OnlinePhase(job.scenario, list(cell[0].values()), model=model)
    plan = phase.plan(phase.perceive(), list(job.order))
    assert plan.passed, [v.describe() for s in plan.subtasks for v in s.violations]
    left_2 = next(s for s in plan.subtasks if s.key == "left_2")
    assert any("other wrist branch" in note for note in left_2.trajectory.notes)
    q_path = left_2.trajectory.waypoint_q[0]
    turn = q_path[4] - REST["left"][4]
    assert abs(abs(turn) - math.pi) < 0.3  # half a turn of wrist 2 ...
    # ... the other way round than the nearest configuration of that branch.
    from verify.trajectory import TrajectoryParameters as Parameters
    from verify.branches import other_branch
    from verify.path_ik import PoseSolver

    nearest = other_branch(PoseSolver(cell[1]["left"], Parameters()), np.asarray(REST["left"], float), True, False)
    assert (nearest[4] - REST["left"][4]) * turn < 0


def test_the_other_wrist_branch_is_followed_with_wrist_3_wound_the_other_way_where_one_way_meets_its_limit(
        model, cell, default_scenario):
    """Cluttered scene 92 (seed 0): the right arm clears the right side part's grasp only
    on its other wrist branch. Into it from rest, wrist 3 turns half a turn, and the path
    before the grasp then drives it into its limit of two turns (6.27 rad at step 105:
    no solution on).  Half a turn the other way is as far from rest, and there the path
    is followed with every joint within its limits."""
    from lfd.evaluation import scene_jobs
    from lfd.online import OnlinePhase, subtask_motions
    from verify.branches import other_branch
    from verify.cup_orientation import contact_steps
    from verify.path_ik import PoseSolver, joint_waypoints
    from verify.timing import joint_samples
    from verify.trajectory import PlanningError, TrajectoryParameters

    job = scene_jobs(default_scenario, model.task, n_scenes=100, seed=0, difficulty="cluttered", only=[92])[0]
    phase = OnlinePhase(job.scenario, list(cell[0].values()), model=model)
    motion = next(m for m in subtask_motions(model, phase.adapt(phase.perceive(), list(job.order)))
                  if m.key == "right_2")
    kin = cell[1]["right"]
    parameters = TrajectoryParameters()
    nearest = other_branch(PoseSolver(kin, parameters), np.asarray(REST["right"], float), True, False)
    assert nearest[5] > 5.0  # wound towards the limit
    with pytest.raises(PlanningError, match="out of reach or past a joint limit"):
        joint_waypoints(motion.path, np.arange(0, motion.ee_on, 3), PoseSolver(kin, parameters), nearest,
                        contact_steps(motion.path, motion.ee_on, motion.ee_off, parameters.contact_zone))
    trajectory = plan_arm_trajectory(motion.path, motion.ee_on, motion.ee_off, kinematics=kin,
                                     q_start=REST["right"], flip_wrist=True)
    first = trajectory.waypoint_q[0]  # the path's first waypoint, solved from there
    assert abs(first[5] - (nearest[5] - 2 * math.pi)) < 0.1
    _, q, _, _ = joint_samples(trajectory.trajectory)
    assert np.all(q <= kin.upper) and np.all(q >= kin.lower)
    grasp = trajectory.trajectory.value(trajectory.grasp_time).ravel()
    assert math.sin(grasp[4]) * math.sin(REST["right"][4]) < 0  # on the other wrist branch


def test_a_spun_cup_carries_the_part_exactly_as_before():
    """Spinning the round cup about its own axis from the grasp to the release leaves the
    carry's every motion since the grasp, X(t) X(grasp)^-1 (so the held part's motion),
    unchanged, also where the cup is tilted; the ends, at rest, keep their orientation."""
    from pydrake.math import RollPitchYaw

    from verify.cup_orientation import spun_cup
    from workcell.poses import rows_from_poses

    rng = np.random.default_rng(3)
    poses = [RigidTransform(RollPitchYaw(math.pi + rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3),
                                         rng.uniform(-math.pi, math.pi)), rng.uniform(-1, 1, 3)) for _ in range(60)]
    path = np.c_[np.arange(60.0), rows_from_poses(poses)]
    spun = spun_cup(path, 20, 40, math.pi / 2)
    assert np.array_equal(spun[[0, -1]], path[[0, -1]]) and np.array_equal(spun[:, :4], path[:, :4])
    X, Y = [pose_from_row(r[1:]) for r in path], [pose_from_row(r[1:]) for r in spun]
    for k in range(20, 41):
        assert np.allclose((X[k] @ X[20].inverse()).GetAsMatrix4(), (Y[k] @ Y[20].inverse()).GetAsMatrix4(),
                           atol=1e-12)
        assert np.allclose((X[k].inverse() @ Y[k]).rotation().matrix(),
                           RotationMatrix.MakeZRotation(math.pi / 2).matrix(), atol=1e-12)


def test_a_carry_past_the_last_wrist_joints_limit_is_planned_with_the_cup_spun(cell):
    """A carry that turns the part far (from a pick on the right to the base, the part
    turned 85 degrees): on the path as adapted, the right arm's last joint would pass its
    limit of two turns; planned with the cup spun about its axis, the part still goes
    from the grasp to the release exactly as the path carries it."""
    from verify.trajectory import PlanningError
    from workcell.poses import rows_from_poses, tcp_yaw, turned_about_z

    kin = cell[1]["right"]
    rest = np.r_[0.0, rows_from_poses([kin.tcp_pose(REST["right"])])[0]]
    rest_yaw = float(tcp_yaw(rest[None, 1:])[0])
    # (x, y, z, TCP yaw deg): the pick, then the place (steps of a taught carry).
    keys = [(0.674, -0.512, 1.013, 5), (1.066, -0.387, 0.977, 6), (1.076, -0.383, 0.86, 7),
            (1.068, -0.378, 0.98, 5), (0.897, -0.22, 1.034, -32), (0.682, 0.009, 0.978, -75),
            (0.674, 0.011, 0.862, -78), (0.695, 0.007, 0.961, -69), (0.707, -0.392, 0.999, -42),
            (0.215, -0.802, 1.042, -19)]
    frames = [rest] + [np.r_[0.0, xyz, turned_about_z(rest, math.radians(yaw) - rest_yaw)[4:]]
                       for *xyz, yaw in keys] + [rest]
    rows, marks = [], []
    for a, b in zip(frames[:-1], frames[1:]):
        n = max(2, int(np.linalg.norm(b[1:4] - a[1:4]) / 0.005))
        for w in np.linspace(0, 1, n, endpoint=False):
            row = a + w * (b - a)
            row[4:] /= np.linalg.norm(row[4:])
            rows.append(row)
        marks.append(len(rows))
    rows.append(frames[-1])
    path = np.array(rows)
    path[:, 0] = np.arange(len(path))
    ee_on, ee_off = marks[2], marks[6]  # the pick and the place frames
    with pytest.raises(PlanningError, match="joint limit"):
        plan_arm_trajectory(path, ee_on, ee_off, kinematics=kin, q_start=REST["right"],
                            parameters=TrajectoryParameters(cup_spins=(0.0,)))
    trajectory = plan_arm_trajectory(path, ee_on, ee_off, kinematics=kin, q_start=REST["right"])
    assert trajectory.cup_spin != 0.0 and "spun" in trajectory.notes[-1]
    q = trajectory.trajectory.vector_values(np.linspace(0, trajectory.end_time, 2000)).T
    assert np.all(q >= kin.lower - 1e-9) and np.all(q <= kin.upper + 1e-9)
    X_grasp = kin.tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
    X_release = kin.tcp_pose(trajectory.trajectory.value(trajectory.release_time).ravel())
    # A part under the cup where the path grasps it lands where the path lets it go.
    X_pick, X_place = pose_from_row(path[ee_on, 1:]), pose_from_row(path[ee_off, 1:])
    landed = X_release @ X_grasp.inverse() @ X_pick
    assert np.linalg.norm(landed.translation() - X_place.translation()) < 0.002
    assert (landed.rotation().inverse() @ X_place.rotation()).ToAngleAxis().angle() < math.radians(1.0)
