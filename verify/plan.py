"""A whole scene planned and verified: every subtask in the chosen order.

For each subtask (a :class:`SubtaskMotion`: who moves what where, along which TCP path):
the path becomes a joint trajectory (:mod:`verify.trajectory`) that starts where the arm
is (at rest) and ends at rest; the other arm holds still; verification
(:mod:`verify.verification`) runs on the cell as it will be then, with the parts placed
by the earlier subtasks where their releases put them. The plan passes when every
subtask passes; only a passed plan may be executed (:func:`execution_plan` refuses the
others).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydrake.math import RigidTransform
from pydrake.trajectories import PiecewisePolynomial

from verify.arm_space import ARM_LINKS, ArmSpace
from verify.collision import CellChecker
from verify.seal import seal_at_grasp
from verify.trajectory import ArmTrajectory, PlanningError, TrajectoryParameters, plan_arm_trajectory
from verify.unseen import hidden_volume
from verify.verification import SubtaskVerdict, VerificationParameters, Violation, verify_subtask
from verify.whole_arm import Cleared, WholeArmParameters, clear_whole_arm
from workcell.arm_poses import REST
from workcell.assembly import ARMS
from workcell.errors import UserError
from workcell.execution import JointPlan, SuctionEvent
from workcell.kinematics import ArmKinematics
from workcell.objects import PlacedBox, rest_height, upright_pose
from workcell.scenario import Scenario
from workcell.suction import SuctionParams, swing_per_acceleration

__all__ = ["SubtaskMotion", "PlanScene", "ScenePlan", "PlannedSubtask", "plan_scene", "verify_scene", "execution_plan",
           "carry_acceleration", "whole_arm_motion", "NotVerifiedError", "SWING_TOLERANCE_DEG", "ARM_LINKS",
           "arm_link_collides", "arm_blocked", "poses_before"]

# The most a held part may tilt on the cup while it is carried (degrees): the placement
# tolerance (bench/bench_swing.py measures the tilt against the carry's acceleration).
SWING_TOLERANCE_DEG = 2.0

# progress(label, done, total): told after each step of a long job.
Progress = Callable[[str, int, int], None]


class NotVerifiedError(UserError):
    """A plan that verification did not pass was sent to execution."""


@dataclass(frozen=True)
class SubtaskMotion:
    """What planning and verification need of one subtask.

    Attributes
    ----------
    key, arm : str
        The subtask (``left_1``) and the arm that does it.
    pick, place : str
        The part it moves and the object it goes on (``relation`` "on") or beside.
    path : array, shape (n_steps, 8)
        The TCP path ``[t, x, y, z, qx, qy, qz, qw]`` (:mod:`workcell.poses`).
    ee_on, ee_off : int
        Path steps of the grasp and the release.
    placement : tuple (x, y, z, yaw)
        The demonstrated placement of the part in the place object's frame (m, rad), or
        empty; it travels with the plan to measure the executed placement against.
    set_down : bool
        The first half of a regrasp: the part is set down on the table (at
        ``placement``, in the place object's frame) for the next motion to pick it up
        again on another branch or arm; it is not fastened (:mod:`verify.set_down`).
    """

    key: str
    arm: str
    pick: str
    place: str
    relation: str
    path: NDArray[np.float64]
    ee_on: int
    ee_off: int
    placement: tuple[float, ...] = ()
    set_down: bool = False


@dataclass
class PlannedSubtask:
    """One subtask of a plan: its joint trajectory and what verification found.

    Attributes
    ----------
    key, arm, pick, place : str
        The subtask (:class:`SubtaskMotion`'s).
    trajectory : ArmTrajectory or None
        None where planning found none (``error`` says why).
    verdict : SubtaskVerdict or None
        None where it was not verified.
    error : str or None
        Why planning found no trajectory.
    seconds : dict of stage -> float
        Wall time (s): ``ik_and_timing``, ``verification`` and the trajectory's own (``ik``, ``timing``).
    placement : tuple of 4 floats, or empty
        The demonstrated placement (x, y, z, yaw) in the place object's frame (m, rad).
    set_down : bool
        The part is set down on the table for a regrasp, not placed (:class:`SubtaskMotion`'s).
    """

    key: str
    arm: str
    pick: str
    place: str
    trajectory: ArmTrajectory | None  # None: planning failed (``error`` says why)
    verdict: SubtaskVerdict | None  # None: not verified
    error: str | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    placement: tuple[float, ...] = ()  # the demonstrated placement (x, y, z, yaw) in the place object's frame
    set_down: bool = False

    @property
    def passed(self) -> bool:
        return self.error is None and self.verdict is not None and self.verdict.passed

    @property
    def violations(self) -> list[Violation]:
        """What kept it from passing (:class:`verify.verification.Violation`)."""
        if self.error is not None:
            return [Violation("planning", message=self.error)]
        return list(self.verdict.violations) if self.verdict is not None else []

    def to_dict(self) -> dict[str, Any]:
        entry: dict[str, Any] = {"key": self.key, "arm": self.arm, "pick": self.pick, "place": self.place,
                                 "set_down": self.set_down, "passed": self.passed,
                 "seconds": self.seconds}
        if self.error or self.verdict is None or self.trajectory is None:
            entry.update(min_clearance_m=None, violations=[v.to_dict() for v in self.violations])
            return entry
        entry.update(self.verdict.to_dict())
        entry.update(passed=self.passed, duration_s=self.trajectory.end_time, grasp_time_s=self.trajectory.grasp_time,
                     release_time_s=self.trajectory.release_time, timing=self.trajectory.timing,
                     cup_spin_deg=math.degrees(self.trajectory.cup_spin),
                     joint_moves_s=[list(w) for w in self.trajectory.joint_moves], notes=list(self.trajectory.notes))
        return entry


@dataclass(frozen=True)
class PlanScene:
    """The scene a plan was made and verified in: what writing the plan, verifying it
    again, exporting and executing it need besides its trajectories.

    Attributes
    ----------
    scenario : workcell.scenario.Scenario
        The cell and its catalogue.
    kinematics : dict of arm name -> workcell.kinematics.ArmKinematics
        The arms' kinematics the trajectories were planned and checked with.
    motions : list of SubtaskMotion
        Who moves what where, in the plan's order.
    parts : dict of name -> object with position, yaw, size
        The parts as perceived (or as stored, for a plan read back).
    obstacles : list of objects with position, yaw, size
    """

    scenario: Scenario
    kinematics: Mapping[str, ArmKinematics]
    motions: list[SubtaskMotion]
    parts: Mapping[str, PlacedBox]
    obstacles: list[PlacedBox]


@dataclass
class ScenePlan:
    """Every subtask of an order planned and verified.

    Attributes
    ----------
    order : list of str
        The subtask keys, in order.
    subtasks : list of PlannedSubtask
    seconds : dict of stage -> float
    scene : PlanScene or None
        What it was planned and verified in (None for a plan put together by hand).
    """

    order: list[str]
    subtasks: list[PlannedSubtask]
    seconds: dict[str, float]
    scene: PlanScene | None = None

    @property
    def passed(self) -> bool:
        return all(s.passed for s in self.subtasks)

    @property
    def failures(self) -> int:
        """How many subtasks did not pass."""
        return sum(not s.passed for s in self.subtasks)

    def subtask(self, key: str) -> PlannedSubtask:
        """The planned subtask ``key``."""
        return next(s for s in self.subtasks if s.key == key)

    def first_failure(self) -> tuple[PlannedSubtask, Violation | None] | None:
        """(PlannedSubtask, Violation or None) of the first subtask that did not pass, or None."""
        for s in self.subtasks:
            if not s.passed:
                return s, next(iter(s.violations), None)
        return None

    def hidden_space(self) -> dict[str, list[str]]:
        """The perceived tools behind which a motion goes where the camera cannot see
        (:mod:`verify.unseen`), each with the subtasks that do, in order: the space the
        collaborator, who sees the cell, must confirm clear before the plan runs."""
        out: dict[str, list[str]] = {}
        for s in self.subtasks:
            for tool in ({} if s.verdict is None else s.verdict.hidden_space):
                out.setdefault(tool, []).append(s.key)
        return out

    def hidden_solids(self) -> dict:
        """For each tool of :meth:`hidden_space` (``obstacle_k``, the k-th of the scene's
        obstacles): (the tool, the corners of the solid it and what it hides from the
        camera fill, shape (12, 3), world frame; their hull is the solid,
        :func:`verify.unseen.hidden_volume`). Empty for a plan without its scene."""
        if self.scene is None:
            return {}
        hidden = self.hidden_space()
        seen = [(k, obj, getattr(obj, "seen_from", None)) for k, obj in enumerate(self.scene.obstacles)]
        return {f"obstacle_{k}": (obj, hidden_volume(obj, camera)) for k, obj, camera in seen
                if f"obstacle_{k}" in hidden and camera is not None}

    def to_dict(self) -> dict[str, Any]:
        return {"passed": self.passed, "order": list(self.order), "seconds": self.seconds,
                "subtasks": [s.to_dict() for s in self.subtasks]}


def plan_scene(scenario: Scenario, motions: Sequence[SubtaskMotion], *, parts: Mapping[str, PlacedBox],
               obstacles: Sequence[PlacedBox], kinematics: Mapping[str, ArmKinematics],
               trajectory_parameters: TrajectoryParameters | None = None,
               verification_parameters: VerificationParameters | None = None, progress: Progress | None = None,
               swing_tolerance_deg: float | None = SWING_TOLERANCE_DEG) -> ScenePlan:
    """Plan and verify ``motions`` (:class:`SubtaskMotion`, in order) in the scene of
    ``parts`` (name -> object with position, yaw, size) and ``obstacles``: each path to a
    joint trajectory (Drake IK, Toppra), then :func:`verify_scene`;
    ``progress(label, done, total)`` after each subtask planned and each verified.

    A subtask whose arm links (not the gripper) collide is planned again on the arm's
    other branches in turn (:data:`OTHER_BRANCHES`: the other wrist branch, the other
    shoulder branch, both; :func:`verify.trajectory.plan_arm_trajectory`), the scene
    verified again each time, until it passes; a plan is kept when fewer subtasks fail.
    When every branch fails, the stretch of its path where the arm comes too near
    something is replaced and the rest kept (:func:`whole_arm_motion`,
    :mod:`verify.whole_arm`), the scene verified again; where that cannot be done, or the
    new motion does not pass, the subtask's first violation says why (the link, what it
    meets, and why no such motion was found).

    With ``swing_tolerance_deg``, each carry is timed so that the held part's steady
    tilt on the cup stays within it (:func:`carry_acceleration`); None: joint limits only."""
    start = time.perf_counter()
    trajectories, timings = {}, {}
    total = 2 * len(motions)
    base_parameters = trajectory_parameters or TrajectoryParameters()
    catalogue = scenario.assembly.parts  # read from its file on each access

    def parameters_of(motion):
        parameters = replace(base_parameters, cup_spins=scenario.gripper.spins)
        if swing_tolerance_deg is not None and base_parameters.carry_acceleration is None:
            parameters = replace(base_parameters, carry_acceleration=carry_acceleration(
                catalogue[motion.pick], scenario.time_step, swing_tolerance_deg,
                params=scenario.gripper.suction_params()))
        return parameters

    def planned(motion, flip_wrist=False, flip_shoulder=False, rank=0):
        try:
            return plan_arm_trajectory(motion.path, motion.ee_on, motion.ee_off, kinematics=kinematics[motion.arm],
                                       q_start=REST[motion.arm], parameters=parameters_of(motion),
                                       flip_wrist=flip_wrist,
                                       flip_shoulder=flip_shoulder, branch_rank=rank)
        except PlanningError as err:
            return str(err)

    for k, motion in enumerate(motions):
        t0 = time.perf_counter()
        trajectories[motion.key] = planned(motion)
        timings[motion.key] = time.perf_counter() - t0
        if progress is not None:
            progress(f"planned {motion.key} (IK, timing)", k + 1, total)
    verified = None if progress is None else (lambda label, done, _: progress(label, len(motions) + done, total))
    plan = verify_scene(scenario, motions, trajectories, parts=parts, obstacles=obstacles, kinematics=kinematics,
                        parameters=verification_parameters, progress=verified)
    # An arm link (not the gripper or the held part) in collision: the adaptation keeps
    # the TCP and the part clear, not the forearm; another branch of the arm may.
    verification_s = plan.seconds["verification"]
    branches: dict[str, list[ArmTrajectory]] = {}  # key -> each branch's trajectory, the usual first
    for k, motion in enumerate(motions):
        if plan.subtasks[k].trajectory is None or not arm_link_collides(plan.subtasks[k]):
            continue
        usual = trajectories[motion.key]
        branches[motion.key] = [usual] if isinstance(usual, ArmTrajectory) else []
        for flip_wrist, flip_shoulder, rank in OTHER_BRANCHES:
            t0 = time.perf_counter()
            trajectory = planned(motion, flip_wrist, flip_shoulder, rank)
            timings[motion.key] += time.perf_counter() - t0
            if isinstance(trajectory, str):
                continue
            branches[motion.key].append(trajectory)
            again = verify_scene(scenario, motions, {**trajectories, motion.key: trajectory}, parts=parts,
                                 obstacles=obstacles,
                                 kinematics=kinematics, parameters=verification_parameters, progress=verified)
            verification_s += again.seconds["verification"]
            if again.failures < plan.failures:
                trajectories[motion.key], plan = trajectory, again
            if plan.subtasks[k].passed:
                break
    # Every branch failed: on each branch in turn (the kept one first), the stretch where
    # the arm's links meet something replaced (verify.whole_arm), the rest of the path
    # kept; the first that passes is taken. Why not, when none can be: the kept branch's reason.
    refusals: dict[str, Violation] = {}
    for k, motion in enumerate(motions):
        subtask = plan.subtasks[k]
        if subtask.passed or subtask.trajectory is None or not arm_link_collides(subtask):
            continue
        met = next(v for v in subtask.violations if v.kind == "collision" and v.between[0] in ARM_LINKS)
        kept = trajectories[motion.key]
        assert isinstance(kept, ArmTrajectory)  # its subtask has a trajectory
        why_not = ""
        for branch in [kept, *(b for b in branches.get(motion.key, []) if b is not kept)]:
            t0 = time.perf_counter()
            cleared = whole_arm_motion(scenario, motions, {**trajectories, motion.key: branch}, k, parts=parts,
                                       obstacles=obstacles, kinematics=kinematics,
                                       trajectory_parameters=parameters_of(motion))
            timings[motion.key] += time.perf_counter() - t0
            if cleared.trajectory is None:
                why_not = why_not or cleared.reason
                continue
            again = verify_scene(scenario, motions, {**trajectories, motion.key: cleared.trajectory}, parts=parts,
                                 obstacles=obstacles, kinematics=kinematics, parameters=verification_parameters,
                                 progress=verified)
            verification_s += again.seconds["verification"]
            if again.subtasks[k].passed and again.failures < plan.failures:
                trajectories[motion.key], plan = cleared.trajectory, again
                break
            failed = next(iter(again.subtasks[k].violations), None)
            why_not = why_not or (f"the motion with path steps {cleared.stretch[0]} to {cleared.stretch[1]} "
                                  f"replaced did not pass verification{'' if failed is None else ': ' + failed.describe()}")
        else:
            refusals[motion.key] = replace(met, message=f"no whole-arm clearance: {why_not}")
    for s in plan.subtasks:
        if s.key in refusals and not s.passed and s.verdict is not None:
            s.verdict.violations.insert(0, refusals[s.key])
    plan.seconds["verification"] = verification_s
    for s in plan.subtasks:
        s.seconds["ik_and_timing"] = timings[s.key]
        if s.trajectory is not None:
            s.seconds.update(s.trajectory.seconds)
    plan.seconds["total"] = time.perf_counter() - start
    return plan


# The branches a subtask whose arm links collide is planned on again, in turn, as
# (flip_wrist, flip_shoulder, branch_rank) of verify.trajectory.plan_arm_trajectory: the
# other wrist branch reached by wrist 2's half turn either way (equally far from rest;
# hard scene 89 clears the forearm one way only), the other shoulder branch, both.
OTHER_BRANCHES = ((True, False, 0), (True, False, 1), (False, True, 0), (True, True, 0))


def arm_link_collides(subtask: PlannedSubtask) -> bool:
    """Whether a link of ``subtask``'s arm (not the gripper or a held part) collides."""
    return any(v.kind == "collision" and v.between and v.between[0] in ARM_LINKS for v in subtask.violations)


def arm_blocked(subtask: PlannedSubtask) -> bool:
    """Whether ``subtask`` failed on its arm's links on every branch and with its
    stretches replaced (:func:`plan_scene`'s last resort): another arm may do it."""
    return not subtask.passed and subtask.trajectory is not None and arm_link_collides(subtask)


def whole_arm_motion(scenario: Scenario, motions: Sequence[SubtaskMotion],
                     trajectories: Mapping[str, ArmTrajectory | str], k: int, *, parts: Mapping[str, PlacedBox],
                     obstacles: Sequence[PlacedBox], kinematics: Mapping[str, ArmKinematics],
                     trajectory_parameters: TrajectoryParameters,
                     parameters: WholeArmParameters | None = None) -> Cleared:
    """Subtask ``k``'s trajectory with the stretch where its arm meets something replaced
    (:func:`verify.whole_arm.clear_whole_arm`), in the cell as verification sees it then:
    the other arm at rest, the parts where the earlier subtasks' releases leave them."""
    motion, trajectory = motions[k], trajectories[motions[k].key]
    assert not isinstance(trajectory, str)  # a subtask with a trajectory that collided
    cell = CellChecker.build(scenario, parts, obstacles)
    poses, X_TP = poses_before(motions, trajectories, k, parts=parts, kinematics=kinematics,
                                table_z=scenario.table.top_z)
    arm = motion.arm
    X_release = kinematics[arm].tcp_pose(trajectory.trajectory.value(trajectory.release_time).ravel())
    space = ArmSpace(cell, arm, other_q={a: REST[a] for a in ARMS if a != arm}, part_poses=poses, pick=motion.pick,
                     X_TP=X_TP, held_size=parts[motion.pick].size, placed=X_release @ X_TP,
                     margin=(parameters or WholeArmParameters()).margin)
    return clear_whole_arm(trajectory, motion.path, motion.ee_on, motion.ee_off, kinematics=kinematics[arm],
                           space=space, trajectory_parameters=trajectory_parameters, q_rest=REST[arm],
                           parameters=parameters)


def poses_before(motions: Sequence[SubtaskMotion], trajectories: Mapping[str, ArmTrajectory | str], k: int, *,
                  parts: Mapping[str, PlacedBox], kinematics: Mapping[str, ArmKinematics],
                  table_z: float) -> tuple[dict[str, RigidTransform], RigidTransform]:
    """(the parts' poses as subtask ``k`` finds them, its pick part in the TCP frame once
    grasped), as :func:`verify_scene` follows them from subtask to subtask."""
    poses = {name: upright_pose(obj) for name, obj in parts.items()}
    for j, motion in enumerate(motions[: k + 1]):
        trajectory = trajectories[motion.key]
        if isinstance(trajectory, str):
            continue
        arm = kinematics[motion.arm]
        X_TP = arm.tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel()).inverse() @ poses[motion.pick]
        if j == k:
            return poses, X_TP
        placed = arm.tcp_pose(trajectory.trajectory.value(trajectory.release_time).ravel()) @ X_TP
        poses[motion.pick] = _settled(placed, poses[motion.place], parts, motion, table_z=table_z)
    raise AssertionError("subtask k has a trajectory")


def carry_acceleration(spec, time_step: float, swing_tolerance_deg: float = SWING_TOLERANCE_DEG, *,
                       params: SuctionParams | None = None) -> float:
    """m/s^2: the TCP acceleration at which the part of ``spec``, held on its top face,
    tilts ``swing_tolerance_deg`` on the cup (:func:`workcell.suction.swing_per_acceleration`;
    ``params``: the gripper's, by default the round cup's)."""
    return math.radians(swing_tolerance_deg) / swing_per_acceleration(spec, time_step, params)


def verify_scene(scenario: Scenario, motions: Sequence[SubtaskMotion], trajectories: Mapping[str, ArmTrajectory | str],
                 *, parts: Mapping[str, PlacedBox], obstacles: Sequence[PlacedBox],
                 kinematics: Mapping[str, ArmKinematics],
                 parameters: VerificationParameters | None = None, progress: Progress | None = None) -> ScenePlan:
    """Verify the joint trajectories of ``motions`` (key -> ArmTrajectory, or the reason
    none was found) on the whole cell, subtask after subtask: the other arm at rest, the
    parts placed by the earlier subtasks where their releases leave them.

    What planning verifies before the plan is shown, and what execution verifies again,
    on the trajectories it is about to run and the scene it sees then;
    ``progress(label, done, total)`` after each subtask."""
    start = time.perf_counter()
    cell = CellChecker.build(scenario, parts, obstacles)
    seconds = {"build_checker": time.perf_counter() - start}
    poses = {name: upright_pose(obj) for name, obj in parts.items()}
    catalogue = scenario.assembly.parts
    planned: list[PlannedSubtask] = []
    for motion in motions:
        if progress is not None and planned:
            progress(f"verified {planned[-1].key}", len(planned), len(motions))
        arm, trajectory = motion.arm, trajectories[motion.key]
        if isinstance(trajectory, str):
            planned.append(PlannedSubtask(motion.key, arm, motion.pick, motion.place, None, None, trajectory,
                                          placement=tuple(motion.placement), set_down=motion.set_down))
            continue
        X_grasp = kinematics[arm].tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
        X_TP = X_grasp.inverse() @ poses[motion.pick]
        t0 = time.perf_counter()
        others = {a: REST[a] for a in ARMS if a != arm}
        verdict, placed = verify_subtask(motion.key, trajectory, motion.path, kinematics=kinematics[arm], cell=cell,
                                         other_q=others, pick=motion.pick, place=motion.place, X_TP=X_TP,
                                         held_size=parts[motion.pick].size, part_poses=poses, parameters=parameters)
        no_seal = seal_at_grasp(X_TP, catalogue[motion.pick], parts[motion.pick].size,
                                scenario.gripper, time_s=trajectory.grasp_time, part=motion.pick)
        if no_seal is not None:
            verdict.violations.insert(0, no_seal)
            verdict.passed = False
        poses[motion.pick] = _settled(placed, poses[motion.place], parts, motion, table_z=scenario.table.top_z)
        planned.append(PlannedSubtask(motion.key, arm, motion.pick, motion.place, trajectory, verdict,
                                      seconds={"verification": time.perf_counter() - t0},
                                      placement=tuple(motion.placement), set_down=motion.set_down))
    seconds["verification"] = time.perf_counter() - start
    if progress is not None and planned:
        progress(f"verified {planned[-1].key}", len(planned), len(motions))
    scene = PlanScene(scenario=scenario, kinematics=kinematics, motions=list(motions), parts=parts,
                      obstacles=list(obstacles))
    return ScenePlan(order=[m.key for m in motions], subtasks=planned, seconds=seconds, scene=scene)


def _settled(placed: RigidTransform, place_pose: RigidTransform, parts: Mapping[str, PlacedBox],
             motion: SubtaskMotion, *, table_z: float) -> RigidTransform:
    """Where a released part comes to rest: let go a little above its support (the
    table at ``table_z``, m, for a part set down), it drops."""
    p = placed.translation().copy()
    if motion.set_down:
        p[2] = table_z + parts[motion.pick].size[2] / 2
    else:
        p[2] = place_pose.translation()[2] + rest_height(motion.relation, parts[motion.place].size,
                                                         parts[motion.pick].size)
    return RigidTransform(placed.rotation(), p)


def execution_plan(plan: ScenePlan, *, start: float = 0.0):
    """The simulator's joint plan of a verified scene plan: subtasks one after another,
    each arm resting while the other works, from ``start`` (s: the executor's time when a
    cell that stopped goes on) with both arms at rest. Refuses a plan that did not pass."""
    if not plan.passed:
        failed = [s.key for s in plan.subtasks if not s.passed]
        raise NotVerifiedError(f"verification did not pass {', '.join(failed)}: the plan may not be executed")
    for s in plan.subtasks:
        # Between subtasks an arm stands at rest; a trajectory that does not start and end
        # there would be joined to it by a move nobody verified.
        trajectory = s.trajectory.trajectory  # type: ignore[union-attr]  # a plan that passed has every trajectory
        for when, t in (("starts", trajectory.start_time()), ("ends", trajectory.end_time())):
            off = float(np.abs(trajectory.value(t).ravel() - REST[s.arm]).max())
            if off > 1e-6:
                raise NotVerifiedError(f"{s.key}'s trajectory {when} {off:.3f} rad from the {s.arm} arm's rest "
                                       f"configuration, and the move from rest to it is not verified: plan the "
                                       f"scene again (lfd plan) before executing it")
    return _joint_plan(plan, start=start)


def _joint_plan(plan, *, start: float = 0.0):
    """(JointPlan, [(key, pick, start s, end s)]) of ``plan``'s trajectories from
    ``start``, unchecked."""
    samples = {arm: ([start], [REST[arm]]) for arm in ARMS}
    suction, offset, boundaries = [], start + 0.5, []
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
    for arm, (arm_times, arm_values) in samples.items():
        t_all, q_all = np.array(arm_times + [offset]), np.array(arm_values + [arm_values[-1]])
        keep = np.r_[True, np.diff(t_all) > 1e-6]
        trajectories[arm] = PiecewisePolynomial.FirstOrderHold(t_all[keep], q_all[keep].T)
    return JointPlan(trajectories=trajectories, suction=suction), boundaries
