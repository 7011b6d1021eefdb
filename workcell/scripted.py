"""Scripted pick-and-place motions: TCP waypoints through Drake IK to a joint trajectory.

This is the cell's own "teach pendant": a fixed approach-grasp-carry-release-retreat
motion for one arm, used to exercise the simulator and as the backbone of the simulated
teachers. Learned and adapted paths are turned into trajectories elsewhere.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial

from workcell.execution import Executor, JointPlan, SuctionEvent
from workcell.kinematics import ArmKinematics, cup_down
from workcell.scenario import ScenarioError
from workcell.station import REST_CONFIGURATION, build_station

__all__ = ["PickPlace", "grasp_pose", "goal_pick_place", "pick_and_place_plan", "joint_trajectory",
           "simulate_pick_place"]


@dataclass(frozen=True)
class PickPlace:
    """One pick-and-place: TCP poses at the grasp and at the release."""

    arm: str
    X_W_grasp: RigidTransform
    X_W_release: RigidTransform
    approach_height: float = 0.12  # m above grasp/release for approach and retreat
    press: float = 0.001  # m the cup is pressed past the face to seal


def grasp_pose(X_WP: RigidTransform, part_height: float, *, face_centre=None) -> RigidTransform:
    """TCP pose with the cup on a part's grasp face, cup down, turned with the part: at
    ``face_centre`` (3,) in the part's frame (a mesh part's
    :attr:`~workcell.assembly.PartSpec.grasp_point`), or by default on the centre of its
    top face."""
    yaw = RotationMatrix(X_WP.rotation()).ToRollPitchYaw().yaw_angle()
    if face_centre is None:
        top = X_WP.translation() + [0.0, 0.0, part_height / 2]  # type: ignore[misc]  # pydrake's stub: its ndarray[float64[m, 1]] result is no array to numpy
    else:
        top = X_WP @ np.asarray(face_centre, dtype=float)
    return cup_down(top, yaw)


def goal_pick_place(station, context, part: str, arm: str, *, grasp_offset=(0.0, 0.0, 0.0),
                    release_height: float = 0.001) -> PickPlace:
    """Move ``part`` from where it lies to its goal on the base part, cup on its grasp
    face (a box's top face's centre, a mesh part's :attr:`~workcell.assembly.PartSpec.grasp_point`).

    ``grasp_offset`` (m, world frame) shifts where the cup lands (and so where it lets
    go); the part is let go ``release_height`` above its goal.
    """
    assembly = station.assembly
    spec = assembly.parts[part]
    height = spec.height
    face = None if spec.shape == "box" else spec.grasp_point
    X_goal = assembly.goal_pose(part, station.part_pose(context, assembly.base))
    offset = np.asarray(grasp_offset, dtype=float)
    X_grasp = grasp_pose(station.part_pose(context, part), height, face_centre=face)
    X_release = grasp_pose(RigidTransform(X_goal.rotation(), X_goal.translation() + [0, 0, release_height]),
                           height, face_centre=face)
    return PickPlace(arm, RigidTransform(X_grasp.rotation(), X_grasp.translation() + offset),
                     RigidTransform(X_release.rotation(), X_release.translation() + offset))


def joint_trajectory(waypoints: list, durations: list, t0: float = 0.0) -> PiecewisePolynomial:
    """Cubic segments, at rest at every waypoint; ``waypoints`` each shape (6,)."""
    times = t0 + np.concatenate([[0.0], np.cumsum(durations)])
    Q = np.array(waypoints).T
    return PiecewisePolynomial.CubicHermite(times, Q, np.zeros_like(Q))


def _duration(q0, q1, velocity_limits, speed: float, minimum: float = 0.3) -> float:
    """Time for a rest-to-rest cubic whose peak joint speed is ``speed`` x the limit."""
    # A rest-to-rest cubic over T has peak speed 1.5 * dq / T.
    return max(minimum, float(np.max(1.5 * np.abs(q1 - q0) / (speed * velocity_limits))))


def pick_and_place_plan(kinematics: ArmKinematics, task: PickPlace, *, t0: float = 0.0,
                        q_start=None, speed: float = 0.4, dwell: float = 0.4,
                        straight_steps: int = 4) -> JointPlan:
    """Rest, above grasp, grasp (suction On), above, above release, release (Off), above, rest.

    Vertical moves are solved at ``straight_steps`` intermediate poses so that the cup
    goes straight down and up. ``speed`` is the fraction of the joint velocity limits.
    """
    arm = task.arm
    q_rest = REST_CONFIGURATION[arm] if q_start is None else np.asarray(q_start)
    v_max = kinematics.plant.GetVelocityUpperLimits()
    up = np.array([0.0, 0.0, task.approach_height])
    press = np.array([0.0, 0.0, -task.press])

    def above(X, offset):
        return RigidTransform(X.rotation(), X.translation() + offset)

    waypoints, durations, suction = [q_rest], [], []
    t = t0

    def go(X, seed, slow=False):
        nonlocal t
        q = kinematics.solve(X, seed)
        d = _duration(waypoints[-1], q, v_max, speed / 3 if slow else speed, 0.15 if slow else 0.3)
        waypoints.append(q)
        durations.append(d)
        t += d
        return q

    def straight(X_from, X_to, seed, slow=True):
        q = seed
        for s in np.linspace(0, 1, straight_steps + 1)[1:]:
            p = (1 - s) * X_from.translation() + s * X_to.translation()
            q = go(RigidTransform(X_to.rotation(), p), q, slow)
        return q

    def dwell_here():
        nonlocal t
        waypoints.append(waypoints[-1])
        durations.append(dwell)
        t += dwell

    q = go(above(task.X_W_grasp, up), q_rest)
    q = straight(above(task.X_W_grasp, up), above(task.X_W_grasp, press), q)
    suction.append(SuctionEvent(t, arm, True))
    dwell_here()
    q = straight(above(task.X_W_grasp, press), above(task.X_W_grasp, up), q)
    q = go(above(task.X_W_release, up), q)
    q = straight(above(task.X_W_release, up), task.X_W_release, q)
    dwell_here()
    suction.append(SuctionEvent(t, arm, False))
    dwell_here()
    q = straight(task.X_W_release, above(task.X_W_release, up), q)
    waypoints.append(q_rest)
    durations.append(_duration(q, q_rest, v_max, speed))
    return JointPlan(trajectories={arm: joint_trajectory(waypoints, durations, t0)}, suction=suction)


def simulate_pick_place(scenario, part: str, meshcat=None) -> dict:
    """The demonstrated arm moves ``part`` to its goal by :func:`pick_and_place_plan` in
    the simulator (recorded in ``meshcat`` when given); what happened, JSON-able.

    Raises
    ------
    workcell.scenario.ScenarioError
        When ``part`` has no goal or it or the base part is not in the scene.
    """
    assembly = scenario.assembly
    if part not in assembly.goal:
        raise ScenarioError(f"--part {part}: not a part with a goal; choose one of {', '.join(assembly.goal)}")
    for name in (part, assembly.base):
        if name not in scenario.parts:
            raise ScenarioError(f"--part {part}: {name} is not in the scene {scenario.source}")
    arm = next(s.arm for s in assembly.demonstrated_sequence if s.part == part)
    station = build_station(scenario, cameras=False)
    plan = pick_and_place_plan(ArmKinematics(scenario.models, arm),
                               goal_pick_place(station, station.create_context(), part, arm))
    executor = Executor(scenario, plan, meshcat=meshcat)
    visualizer = executor.station.visualizer
    if visualizer is not None:
        visualizer.StartRecording(False)
    start = time.perf_counter()
    result = executor.run()
    wall = time.perf_counter() - start
    if visualizer is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
    error = result.placement[part]
    return {"part": part, "arm": arm, "motion_s": plan.end_time, "placement_error_mm": 1000 * error.position_m,
            "placement_error_deg": error.angle_deg, "simulated_s": float(result.times[-1]), "wall_s": wall,
            "real_time_factor": float(result.times[-1]) / wall}
