"""The cups' couplings never reach the gimbal lock of Drake's roll-pitch-yaw bushing: a
wrist turned so that a cup's coupling to a part it does not hold stands at a pitch of 90
degrees simulates on, and a held part twisted on its cup past the peel angle falls off
instead of wrenching the coupling towards the lock."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RigidTransform, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial

from workcell import ArmKinematics, Executor, JointPlan, pick_and_place_plan
from workcell.scripted import goal_pick_place
from workcell.station import REST_CONFIGURATION

pytestmark = pytest.mark.slow

# The left wrist turned from rest so that the left cup's frame stands at a pitch of 90
# degrees to the top part's frame (found by minimising the rotation's R[2, 0]).
WRIST_AT_GIMBAL_LOCK = np.array([0.0, 0.0, 0.0, 1.56900012, 1.54020368, -1.63510321])


def _coupling_pitch_deg(station, context, cup: str, part: str) -> float:
    suction, plant = station.suction, station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    i = next(i for i, c in enumerate(suction.cups) if c.name == cup)
    k = next(k for k, p in enumerate(suction.parts) if p.name == part)
    seal, _ = suction._couplings[i][k]
    X_WT = plant.EvalBodyPoseInWorld(plant_context, plant.get_body(suction.cups[i].body_index)) @ suction.cups[i].X_BT
    return float(np.degrees(RollPitchYaw(X_WT.rotation().inverse() @ seal.CalcPoseInWorld(plant_context).rotation())
                            .pitch_angle()))


def test_a_cup_at_gimbal_lock_to_a_part_it_does_not_hold_simulates_on(default_scenario):
    q = np.array(REST_CONFIGURATION["left"], float) + WRIST_AT_GIMBAL_LOCK
    hold = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.column_stack([q, q]))
    executor = Executor(default_scenario, JointPlan(trajectories={"left": hold}, suction=[]))
    station, context = executor.station, executor.context
    assert abs(_coupling_pitch_deg(station, context, "left", "top_part")) == pytest.approx(90.0, abs=1e-4)
    before = {p: station.part_pose(context, p).translation() for p in station.part_bodies}
    assert executor.advance_to(0.5)  # Drake stopped here at the first step: "within 0.008 degrees of gimbal-lock"
    for part, p in before.items():
        assert np.linalg.norm(station.part_pose(context, part).translation() - p) < 1e-4, part
    assert abs(_coupling_pitch_deg(station, context, "left", "top_part")) < 30.0  # set back clear of the lock


def test_a_held_part_twisted_past_the_peel_angle_falls_off_the_cup(default_station):
    context = default_station.create_context()
    task = goal_pick_place(default_station, context, "black_part", "right")
    plan = pick_and_place_plan(ArmKinematics(default_station.scenario.models, "right"), task)
    executor = Executor(default_station.scenario, plan)
    station, suction = executor.station, executor.station.suction
    on, _ = (e.time for e in plan.suction)
    executor.advance_to(on + 1.0)  # gripped and lifted
    right = next(i for i, c in enumerate(suction.cups) if c.name == "right")
    black = next(k for k, p in enumerate(suction.parts) if p.name == "black_part")
    assert suction.held(executor.context)[right] == black
    lifted = station.part_pose(executor.context, "black_part").translation()[2]

    # The part twisted 50 degrees on the cup: the frame it is held at, turned about the cup's x.
    seal, _ = suction._couplings[right][black]
    plant_context = station.plant.GetMyMutableContextFromRoot(executor.context)
    X_PS = seal.CalcPoseInBodyFrame(plant_context)
    seal.SetPoseInParentFrame(plant_context, X_PS @ RigidTransform(RotationMatrix.MakeXRotation(np.radians(50.0))))
    suction.keep_clear_of_gimbal_lock(executor.context)
    assert suction.held(executor.context)[right] == -1
    executor.advance_to(executor.time + 1.0)
    assert station.part_pose(executor.context, "black_part").translation()[2] < lifted - 0.02  # it fell
