"""A whole scene planned and verified: every subtask in the chosen order.

For each subtask: its adapted path (:mod:`lfd.adaptation`) becomes a joint trajectory
(:mod:`verify.trajectory`) that starts where the arm is (at rest) and ends at rest; the
other arm holds still; verification (:mod:`verify.verification`) runs on the cell as it
will be then, with the parts placed by the earlier subtasks where their releases put
them. The plan passes when every subtask passes; only a passed plan may be executed
(:func:`execution_plan` refuses the others).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from lfd.labeling import rest_height
from verify.collision import CellChecker
from verify.trajectory import PlanningError, TrajectoryParameters, plan_arm_trajectory
from verify.verification import VerificationParameters, verify_subtask
from workcell.arm_poses import REST
from workcell.assembly import ARMS
from workcell.objects import upright_pose

__all__ = ["ScenePlan", "PlannedSubtask", "plan_scene", "execution_plan", "placement_against_demos",
           "NotVerifiedError"]


class NotVerifiedError(RuntimeError):
    """A plan that verification did not pass was sent to execution."""


@dataclass
class PlannedSubtask:
    key: str
    arm: str
    pick: str
    place: str
    trajectory: object  # verify.trajectory.ArmTrajectory, or None if planning failed
    verdict: object  # verify.verification.SubtaskVerdict, or None
    error: str | None = None
    seconds: dict = field(default_factory=dict)
    verified: bool | None = None  # the verdict of a plan read back from a file
    placement: tuple = ()  # the demonstrated placement (x, y, z, yaw) in the place object's frame

    @property
    def passed(self) -> bool:
        if self.verified is not None:
            return self.verified
        return self.error is None and self.verdict is not None and self.verdict.passed


@dataclass
class ScenePlan:
    order: list
    subtasks: list
    seconds: dict

    @property
    def passed(self) -> bool:
        return all(s.passed for s in self.subtasks)

    def to_dict(self) -> dict:
        out = {"passed": self.passed, "order": list(self.order), "seconds": self.seconds, "subtasks": []}
        for s in self.subtasks:
            entry = {"key": s.key, "arm": s.arm, "pick": s.pick, "place": s.place, "passed": s.passed,
                     "seconds": s.seconds}
            if s.error:
                entry.update(min_clearance_m=None, violations=[{"kind": "planning", "message": s.error}])
            else:
                entry.update(s.verdict.to_dict())
                entry["passed"] = s.passed
                entry["duration_s"] = s.trajectory.end_time
                entry["grasp_time_s"] = s.trajectory.grasp_time
                entry["release_time_s"] = s.trajectory.release_time
                entry["timing"] = s.trajectory.timing
            out["subtasks"].append(entry)
        return out


def plan_scene(scenario, adapted: list, subtasks: list, parts: dict, obstacles: list, kinematics: dict,
               trajectory_parameters: TrajectoryParameters | None = None,
               verification_parameters: VerificationParameters | None = None,
               placements: dict | None = None) -> ScenePlan:
    """Plan and verify ``adapted`` (AdaptedSubtask list, in order) for ``subtasks``
    (TaskSubtask list, same order) in the scene of ``parts`` and ``obstacles``;
    ``placements`` (key -> the model's demonstrated placement) travel with the plan."""
    start = time.perf_counter()
    cell = CellChecker.build(scenario, parts, obstacles)
    seconds = {"build_checker": time.perf_counter() - start}
    poses = {name: upright_pose(obj) for name, obj in parts.items()}
    planned = []
    for subtask, path in zip(subtasks, adapted):
        arm = subtask.arm
        timings = {}
        t0 = time.perf_counter()
        try:
            trajectory = plan_arm_trajectory(path.path, path.ee_on, path.ee_off, kinematics[arm], REST[arm],
                                             trajectory_parameters)
        except PlanningError as err:
            planned.append(PlannedSubtask(subtask.key, arm, subtask.pick, subtask.place, None, None, str(err)))
            continue
        timings["ik_and_timing"] = time.perf_counter() - t0
        X_grasp = kinematics[arm].tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
        X_TP = X_grasp.inverse() @ poses[subtask.pick]
        t0 = time.perf_counter()
        others = {a: REST[a] for a in ARMS if a != arm}
        verdict, placed = verify_subtask(subtask.key, trajectory, path.path, kinematics[arm], cell, others,
                                         subtask.pick, subtask.place, X_TP, parts[subtask.pick].size, poses,
                                         verification_parameters)
        timings["verification"] = time.perf_counter() - t0
        poses[subtask.pick] = _settled(placed, poses[subtask.place], parts, subtask)
        planned.append(PlannedSubtask(subtask.key, arm, subtask.pick, subtask.place, trajectory, verdict,
                                      seconds=timings, placement=tuple((placements or {}).get(subtask.key, ()))))
    seconds["total"] = time.perf_counter() - start
    return ScenePlan(order=[s.key for s in subtasks], subtasks=planned, seconds=seconds)


def _settled(placed: RigidTransform, place_pose: RigidTransform, parts: dict, subtask) -> RigidTransform:
    """Where a released part comes to rest: let go a little above its support, it drops."""
    p = placed.translation().copy()
    p[2] = place_pose.translation()[2] + rest_height(subtask.relation, parts[subtask.place].size,
                                                     parts[subtask.pick].size)
    return RigidTransform(placed.rotation(), p)


def placement_against_demos(X_place: RigidTransform, X_part: RigidTransform, placement: tuple, size) -> tuple:
    """(mm, deg): a part's pose relative to its place object against the demonstrated one."""
    from workcell.objects import symmetric_angle

    X_rel = X_place.inverse() @ X_part
    position = 1000 * float(np.linalg.norm(X_rel.translation() - np.asarray(placement[:3])))
    return position, float(np.degrees(symmetric_angle(X_rel.rotation(), size, placement[3])))


def execution_plan(plan: ScenePlan):
    """The simulator's joint plan of a verified scene plan: subtasks one after another,
    each arm resting while the other works. Refuses a plan that did not pass."""
    if not plan.passed:
        failed = [s.key for s in plan.subtasks if not s.passed]
        raise NotVerifiedError(f"verification did not pass {', '.join(failed)}: the plan may not be executed")
    from pydrake.trajectories import PiecewisePolynomial

    from workcell.execution import JointPlan, SuctionEvent

    samples = {arm: ([0.0], [REST[arm]]) for arm in ARMS}
    suction, offset, boundaries = [], 0.5, []
    for s in plan.subtasks:
        trajectory = s.trajectory
        local = np.linspace(0.0, trajectory.end_time, max(2, int(trajectory.end_time / 0.01) + 1))
        q = np.array([trajectory.trajectory.value(t).ravel() for t in local])
        for arm in ARMS:
            times, values = samples[arm]
            if arm == s.arm:
                times += list(offset + local)
                values += list(q)
            else:
                times += [offset, offset + trajectory.end_time]
                values += [values[-1], values[-1]]
        suction += [SuctionEvent(offset + trajectory.grasp_time, s.arm, True),
                    SuctionEvent(offset + trajectory.release_time, s.arm, False)]
        boundaries.append((s.key, s.pick, offset, offset + trajectory.end_time))
        offset += trajectory.end_time + 0.5
    trajectories = {}
    for arm, (times, values) in samples.items():
        times, values = np.array(times + [offset]), np.array(values + [values[-1]])
        keep = np.r_[True, np.diff(times) > 1e-6]
        trajectories[arm] = PiecewisePolynomial.FirstOrderHold(times[keep], values[keep].T)
    return JointPlan(trajectories=trajectories, suction=suction), boundaries
