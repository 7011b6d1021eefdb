"""The simulated cell doing real work: a scripted pick-and-place through IK and suction."""

from dataclasses import replace

import numpy as np
import pytest

from workcell import (
    ArmKinematics,
    Executor,
    FasteningError,
    JointPlan,
    pick_and_place_plan,
)
from workcell.scripted import goal_pick_place

pytestmark = pytest.mark.slow


def black_part_task(station, context, grasp_offset=(0.0, 0.0, 0.0)):
    """The right arm's move of the black part to its goal against the base part."""
    task = goal_pick_place(station, context, "black_part", "right", grasp_offset=grasp_offset)
    X_goal = station.assembly.goal_pose("black_part", station.part_pose(context, "base_part"))
    return task, station.part_pose(context, "black_part"), X_goal


@pytest.fixture(scope="module")
def right_kinematics(default_scenario):
    return ArmKinematics(default_scenario.models, "right")


def test_pick_and_place_puts_the_black_part_at_its_goal(default_station, right_kinematics):
    context = default_station.create_context()
    task, X_W_start, X_goal = black_part_task(default_station, context)
    plan = pick_and_place_plan(right_kinematics, task)
    executor = Executor(default_station.scenario, plan)
    result = executor.run()

    # Logged as the UR10 controller logs, at 125 Hz to the end, whatever the plant's step
    # (3 ms: the executor resamples its every-step log).
    assert default_station.scenario.time_step == pytest.approx(0.003)
    assert np.allclose(np.diff(result.times), 0.008, rtol=0, atol=1e-9) and result.times[0] == 0.0
    assert 0.0 <= executor.time - result.times[-1] < 0.008
    # Both arms are position-controlled: the right one tracks its trajectory, the left rests.
    trajectory = plan.trajectories["right"]
    commanded = np.array([trajectory.value(t).ravel() for t in result.times])
    assert np.max(np.abs(result.q["right"] - commanded)) < 0.005
    tcp_error = [np.linalg.norm(right_kinematics.tcp_pose(q).translation()
                                - right_kinematics.tcp_pose(c).translation())
                 for q, c in zip(result.q["right"], commanded)]
    assert max(tcp_error) < 0.003
    assert np.max(np.abs(result.q["left"] - result.q["left"][0])) < 1e-4

    (part, t_on, t_off), = result.attach_intervals("right")
    assert part == "black_part"
    on, off = (e.time for e in plan.suction)
    assert abs(t_on - on) < 0.02 and abs(t_off - off) < 0.02
    assert result.attach_intervals("left") == []

    error = result.placement["black_part"]
    assert error.position_m < 0.003
    assert error.angle_deg < 2.0
    X_final = result.final_part_poses["black_part"]
    assert np.linalg.norm(X_final.translation() - X_goal.translation()) < 0.003
    # The other parts were not disturbed.
    for name in ("top_part", "left_side_part", "right_side_part", "base_part"):
        start = default_station.part_pose(default_station.create_context(), name)
        moved = np.linalg.norm(result.final_part_poses[name].translation() - start.translation())
        assert moved < 0.001, name

    # The human fastens it; from then on it moves with the base.
    measured = executor.fasten("black_part")
    assert measured.position_m == pytest.approx(error.position_m, abs=1e-4)
    executor.advance_to(executor.time + 0.5)
    assert executor.placement_error("black_part").position_m < 0.0005


def test_with_suction_off_the_part_stays_put(default_station, right_kinematics):
    context = default_station.create_context()
    task, X_W_start, _ = black_part_task(default_station, context)
    plan = pick_and_place_plan(right_kinematics, task)
    plan = JointPlan(trajectories=plan.trajectories, suction=[])
    result = Executor(default_station.scenario, plan).run()
    assert result.attach_intervals("right") == []
    moved = result.final_part_poses["black_part"].translation() - X_W_start.translation()
    assert np.linalg.norm(moved) < 0.001


def test_a_cup_two_centimetres_above_attaches_nothing(default_station, right_kinematics):
    context = default_station.create_context()
    task, X_W_start, _ = black_part_task(default_station, context, grasp_offset=(0, 0, 0.02))
    plan = pick_and_place_plan(right_kinematics, task)
    assert len(plan.suction) == 2  # suction is switched On above the part
    result = Executor(default_station.scenario, plan).run()
    assert result.attach_intervals("right") == []
    moved = result.final_part_poses["black_part"].translation() - X_W_start.translation()
    assert np.linalg.norm(moved) < 0.001


def test_a_heavy_part_held_off_centre_swings(default_station, right_kinematics):
    """The 1 kg black part held 3 cm off its centre hangs tilted, yet stays held."""
    context = default_station.create_context()
    task, _, _ = black_part_task(default_station, context, grasp_offset=(0.03, 0, 0))
    plan = pick_and_place_plan(right_kinematics, task)
    executor = Executor(default_station.scenario, plan)
    on, off = (e.time for e in plan.suction)
    executor.advance_to((on + off) / 2)  # carrying
    X_WP = executor.station.part_pose(executor.context, "black_part")
    X_WT = executor.station.tcp_pose(executor.context, "right")
    tilt = np.degrees(np.arccos(np.clip(X_WP.rotation().col(2) @ -X_WT.rotation().col(2), -1, 1)))
    assert 0.3 < tilt < 5.0
    assert X_WP.translation()[2] > default_station.table_top_z + 0.05  # lifted
    result = executor.run()
    (part, _, _), = result.attach_intervals("right")
    assert part == "black_part"


def test_a_part_heavier_than_the_cup_holds_is_torn_off_as_it_is_lifted(default_station, right_kinematics):
    """A cup that holds 5 N, not 88, seals on the 1 kg black part (9.8 N) and loses it as
    the arm lifts: the part drops back near where it lay, and the cup, still On, does not
    take it again."""
    context = default_station.create_context()
    task, X_W_start, _ = black_part_task(default_station, context)
    plan = pick_and_place_plan(right_kinematics, task)
    executor = Executor(default_station.scenario, plan)
    executor.station.suction.params = replace(executor.station.suction.params, max_force=5.0)
    result = executor.run()
    (part, t_attach, t_torn), = result.attach_intervals("right")
    on, off = (e.time for e in plan.suction)
    assert part == "black_part" and abs(t_attach - on) < 0.02
    assert t_torn < off - 1.0  # long before the suction switches Off
    moved = result.final_part_poses["black_part"].translation() - X_W_start.translation()
    assert np.linalg.norm(moved[:2]) < 0.02 and abs(moved[2]) < 0.005  # back on the table where it lay
    assert result.placement["black_part"].position_m > 0.05  # not at its goal


def test_fastening_refuses_a_part_far_from_its_goal(default_station):
    plan = JointPlan(trajectories={}, suction=[])
    executor = Executor(default_station.scenario, plan)
    executor.advance_to(0.1)
    with pytest.raises(FasteningError, match="black_part: cannot be fastened, it lies"):
        executor.fasten("black_part")


def test_a_square_part_turned_90_degrees_is_fastened_as_it_lies(default_scenario):
    """The black part is square: turned by 90 degrees it fits its goal; the screws hold it
    there (the weld of that symmetric twin) instead of wrenching it round."""
    from dataclasses import replace

    from workcell.scenario import ObjectPose

    parts = dict(default_scenario.parts)
    parts["black_part"] = ObjectPose(xy=(0.942, 0.0), yaw_deg=90.0)
    scenario = replace(default_scenario, parts=parts)
    executor = Executor(scenario, JointPlan(trajectories={}, suction=[]))
    executor.advance_to(0.1)
    station = executor.station
    before = {p: station.part_pose(executor.context, p) for p in ("base_part", "black_part")}
    error = executor.fasten("black_part")
    assert error.position_m < 0.001 and error.angle_deg < 0.5
    executor.advance_to(1.0)
    for part, X in before.items():
        X_now = station.part_pose(executor.context, part)
        assert np.linalg.norm(X_now.translation() - X.translation()) < 0.001, part
        assert (X.rotation().inverse() @ X_now.rotation()).ToAngleAxis().angle() < np.radians(0.5), part


def test_fastening_a_part_a_few_millimetres_off_moves_the_part_never_the_base(default_scenario):
    """The human holds the base and pushes the part onto its goal as the screws go in: the
    base stays where it was (a weld pulling the part in from where it lay dragged the base
    along, and a part later placed on an earlier one missed it)."""
    from dataclasses import replace

    from workcell.scenario import ObjectPose

    parts = dict(default_scenario.parts)
    parts["black_part"] = ObjectPose(xy=(0.942 + 0.004, 0.003), yaw_deg=1.5)  # 5 mm, 1.5 deg off its goal
    executor = Executor(replace(default_scenario, parts=parts), JointPlan(trajectories={}, suction=[]))
    executor.advance_to(0.1)
    station = executor.station
    X_base = station.part_pose(executor.context, "base_part")
    error = executor.fasten("black_part")
    assert error.position_m == pytest.approx(0.005, abs=5e-4) and error.angle_deg == pytest.approx(1.5, abs=0.1)
    executor.advance_to(1.0)
    moved = station.part_pose(executor.context, "base_part").translation() - X_base.translation()
    assert np.linalg.norm(moved) < 5e-5, moved
    assert executor.placement_error("black_part").position_m < 2e-4
    assert executor.placement_error("black_part").angle_deg < 0.05


def test_a_part_at_the_other_end_of_the_base_is_fastened_there(default_scenario):
    """The base part is a box: turned half a turn it looks the same, and a part put at its
    other end fits the goal there. The screws hold it where it was put."""
    from dataclasses import replace

    from workcell.scenario import ObjectPose

    parts = dict(default_scenario.parts)
    parts["black_part"] = ObjectPose(xy=(0.8 - 0.142, 0.0), yaw_deg=0.0)  # the goal is at +0.142
    executor = Executor(replace(default_scenario, parts=parts), JointPlan(trajectories={}, suction=[]))
    executor.advance_to(0.1)
    station = executor.station
    X_before = station.part_pose(executor.context, "black_part")
    error = executor.fasten("black_part")
    assert error.position_m < 0.001 and error.angle_deg < 0.5
    executor.advance_to(1.0)
    X_now = station.part_pose(executor.context, "black_part")
    assert np.linalg.norm(X_now.translation() - X_before.translation()) < 0.001
    assert executor.fastened == ["black_part"] and executor.placement_error("black_part").position_m < 0.001


def test_holding_resting_bodies_still_changes_no_placement(default_station, right_kinematics):
    """What rests is held still (workcell.resting): the parts the arm never comes near and
    the idle left arm sleep through the carry, and every part ends where it ends when
    every body is simulated at every step."""
    context = default_station.create_context()
    task, _, _ = black_part_task(default_station, context)
    plan = pick_and_place_plan(right_kinematics, task)
    on, off = (e.time for e in plan.suction)
    results = {}
    for rest in (False, True):
        executor = Executor(default_station.scenario, plan, rest_bodies=rest)
        executor.advance_to((on + off) / 2)
        if rest:
            assert {"left", "top_part", "left_side_part"} <= executor.resting
            assert "black_part" not in executor.resting and "right" not in executor.resting
        results[rest] = executor.run()
    full, resting = results[False], results[True]
    assert resting.attach_intervals("right") == full.attach_intervals("right")
    for part, X in full.final_part_poses.items():
        assert np.linalg.norm(resting.final_part_poses[part].translation() - X.translation()) < 5e-5, part
    assert abs(resting.placement["black_part"].position_m - full.placement["black_part"].position_m) < 5e-5


def test_a_cup_pushed_into_a_resting_part_touches_it(default_station, right_kinematics):
    """A collision is never hidden by holding resting bodies still: the cup driven 2 cm
    into the top part (suction off) touches it, with or without."""
    context = default_station.create_context()
    task = goal_pick_place(default_station, context, "top_part", "right", grasp_offset=(0.0, 0.0, -0.02))
    plan = pick_and_place_plan(right_kinematics, task)
    touched = {}
    for rest in (False, True):
        executor = Executor(default_station.scenario, JointPlan(trajectories=plan.trajectories), rest_bodies=rest)
        executor.run()
        touched[rest] = {b for _, a, b2 in executor.contacts for b in (a, b2)}
    assert "top_part" in touched[True] and "top_part" in touched[False]
