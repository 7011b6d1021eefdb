"""From an adapted TCP path to a timed joint trajectory of one arm
(:func:`plan_arm_trajectory`, which drives the steps below; the tolerances and limits are
:class:`verify.trajectory_parameters.TrajectoryParameters`).

1. Waypoints: the path's points that RDP keeps at ``waypoint_tolerance`` (in metres of
   TCP position plus ``lever`` x radians of orientation), never more than
   ``max_spacing`` apart, the grasp and release always among them.
2. Joint waypoints (:mod:`verify.path_ik`) by Drake's ``InverseKinematics`` (position
   and orientation within the given tolerances, joint limits), each seeded with the
   previous solution and pulled towards it by a quadratic cost, so that the arm stays on
   its branch; a waypoint whose solution jumps more than ``max_joint_step`` in a joint
   from the previous one (a branch flip, a full turn of a wrist) is refused.
   When the arm cannot follow the path so (in practice: the last wrist joint would pass
   its limit of two turns), the cup is spun about its own axis by a quarter or half turn
   while it holds the part (``parameters.cup_spins``: the gripper's spins that seal
   alike, :attr:`workcell.grippers.Gripper.spins`; :mod:`verify.cup_orientation`), and
   the path is tried again: a spin about the cup's axis at the grasp that stays until the
   release carries the part exactly as before (the spin blends in over the approach,
   and out after the release).
   With ``flip_wrist``, the path is followed on the other wrist branch (wrist 2 turned
   the other way, the forearm reaching the TCP from beyond it rather than from the robot's
   side: a tall tool beside a part can stand where the forearm would come down); with
   ``flip_shoulder``, on the other shoulder branch (the pan turned so that the upper arm
   and forearm, offset sideways from the pan axis, pass on the other side of the line
   from the shoulder to the wrist: a tall tool on the one side is then clear); each
   reached by a joint move from the rest configuration and left by one back to it
   (:mod:`verify.branches`).
3. Timing (:mod:`verify.timing`): each of the sub-paths a, b, c is a cubic spline
   through its joint waypoints (those within ``NEAR_TWIN_RAD`` of the one before taken
   as one knot), parameterised by Drake's Toppra within the joint velocity and
   acceleration limits, rest to rest (the suction switches while the arm is still), with
   ``dwell`` seconds of stillness at the grasp and the release. When Toppra fails (on its
   default grid and on a denser one), a fallback gives each segment between waypoints
   the time a rest-to-rest cubic needs within the limits and stretches the whole until
   the limits hold (reported). A joint move, timed in closed form (along its straight
   line in joint space, the trapezoidal speed profile within the limits: Toppra's answer,
   without its grid), leads from where the arm stands to the path's first waypoint and
   one from the last waypoint back: the trajectory starts and ends where the arm stands,
   and every motion the arm makes is in it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from pydrake.trajectories import Trajectory

from verify.branches import branch_words, other_branch
from verify.cup_orientation import contact_steps, spun_cup, steady_cup
from verify.path_ik import PoseSolver, densified, joint_waypoints
from verify.timing import Timing, timed
from verify.trajectory_parameters import PlanningError, TrajectoryParameters
from workcell.kinematics import ArmKinematics
from workcell.polyline import rdp_importance

__all__ = ["ArmTrajectory", "PlanningError", "TrajectoryParameters", "plan_arm_trajectory"]


@dataclass
class ArmTrajectory:
    """One subtask's motion of one arm.

    Attributes
    ----------
    trajectory : pydrake Trajectory
        Joint positions over time, 6 rows, from 0 to ``end_time``.
    grasp_time, release_time : float
        When the suction switches On and Off (s, from the trajectory's start).
    waypoint_steps : array of int
        Path steps of the waypoints.
    waypoint_q : array, shape (n_waypoints, 6)
    timing : Timing
        ``"toppra"`` or ``"fallback"``.
    joint_moves : tuple of (float, float)
        Time windows (s) of the two joint moves, from where the arm stands to the path's
        first point and from its last point back (into and out of another branch, see
        ``flip_wrist``), in which the TCP is off the path by design.
    detours : tuple of (float, float)
        Time windows (s) in which the TCP leaves the learned path by design: a stretch
        the whole-arm step replaced to keep the arm's links clear (:mod:`verify.whole_arm`);
        empty when the motion follows the path throughout.
    cup_spin : float
        rad, the cup's spin about its own axis from the grasp to the release (0: the path's
        orientation as adapted; see the module's step 2).
    seconds : dict
        Wall time of the stages: ``ik`` (waypoints and their joints), ``timing`` (Toppra).
    ik_solves : dict
        How the IK program's solutions were found: ``closed form`` (the UR10's, satisfying
        every constraint of the program) and ``numerical`` (SNOPT), counts.
    """

    arm: str
    trajectory: Trajectory
    grasp_time: float
    release_time: float
    waypoint_steps: NDArray[np.intp]
    waypoint_q: NDArray[np.float64]
    timing: Timing = "toppra"
    cup_spin: float = 0.0
    joint_moves: tuple[tuple[float, float], ...] = ()
    detours: tuple[tuple[float, float], ...] = ()
    notes: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    ik_solves: dict[str, int] = field(default_factory=dict)

    @property
    def end_time(self) -> float:
        return float(self.trajectory.end_time())


def _waypoints(path: np.ndarray, ee_on: int, ee_off: int, parameters: TrajectoryParameters) -> np.ndarray:
    """Path steps kept as waypoints, increasing (ends, grasp and release included)."""
    keep: set[int] = set()
    for lo, hi in ((0, ee_on), (ee_on, ee_off), (ee_off, len(path) - 1)):
        piece = path[lo: hi + 1]
        points = np.c_[piece[:, 1:4], parameters.lever * piece[:, 4:]]
        importance, _ = rdp_importance(points)
        chosen = np.flatnonzero(importance > parameters.waypoint_tolerance)
        steps = np.r_[0, chosen, len(piece) - 1]
        # No more than max_spacing of TCP travel between waypoints.
        travel = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(piece[:, 1:4], axis=0), axis=1))]
        steps = np.union1d(steps, np.searchsorted(travel, np.arange(0.0, travel[-1], parameters.max_spacing)))
        keep.update(int(lo + s) for s in steps)
    return np.array(sorted(keep))


def _other_winding(q: NDArray[np.float64], kinematics: ArmKinematics) -> list[NDArray[np.float64]]:
    """``q`` (6,) with wrist 3 a whole turn the other way round (the same pose), if that
    is within its limits: [that], or []."""
    other = np.array(q, dtype=float)
    other[5] -= math.copysign(2 * math.pi, other[5])
    return [other] if kinematics.lower[5] <= other[5] <= kinematics.upper[5] else []


def plan_arm_trajectory(path: NDArray[np.float64], ee_on: int, ee_off: int, *, kinematics: ArmKinematics,
                        q_start: NDArray[np.float64],
                        parameters: TrajectoryParameters | None = None, flip_wrist: bool = False,
                        flip_shoulder: bool = False, branch_rank: int = 0) -> ArmTrajectory:
    """Joint trajectory of one arm along an adapted path.

    Parameters
    ----------
    path : array, shape (n_steps, 8)
        ``[t, x, y, z, qx, qy, qz, qw]`` (t: path step).
    ee_on, ee_off : int
        Steps of the grasp and the release.
    kinematics : workcell.ArmKinematics
    q_start : array, shape (6,)
        The arm's joints now (the seed of the first waypoint), where the trajectory starts
        and ends: joint moves join it to the path's first and last points.
    flip_wrist, flip_shoulder : bool
        Follow the path on the other wrist branch, or the other shoulder branch, than
        ``q_start``'s (or both), with joint moves into it and back (see the module's
        step 2).

    Raises
    ------
    PlanningError
        A waypoint out of reach, or a branch flip.
    """
    parameters = parameters or TrajectoryParameters()
    start = time.perf_counter()
    solver = PoseSolver(kinematics, parameters)
    q_start = np.asarray(q_start, dtype=float)
    flipped = flip_wrist or flip_shoulder
    q_path = other_branch(solver, q_start, flip_wrist, flip_shoulder, branch_rank) if flipped else q_start
    # Into another branch, wrist 3 turns half a turn either way, equally far; the path
    # may then drive it past its limit one way and not the other.
    starts = [q_path, *_other_winding(q_path, kinematics)] if flipped else [q_path]
    first_error: PlanningError | None = None
    contact = contact_steps(path, ee_on, ee_off, parameters.contact_zone)
    steadied = steady_cup(path, ee_on, ee_off, contact)
    for q_first, spin in ((q, spin) for q in starts for spin in parameters.cup_spins):
        spun = spun_cup(steadied, ee_on, ee_off, spin)  # a spin, blended in before the zone, turns it as a whole
        steps = _waypoints(spun, ee_on, ee_off, parameters)
        try:
            qs = joint_waypoints(spun, steps, solver, q_first, contact)
            break
        except PlanningError as err:
            first_error = first_error or err
    else:
        assert first_error is not None  # the loop tries at least once
        raise first_error
    steps, qs = densified(spun, steps, qs=qs, solver=solver, contact=contact)
    solved = time.perf_counter()
    # The trajectory starts and ends at q_start, where the arm stands: the path's first
    # and last points are near it but not at it (the learned Gaussians' means), and the
    # joint moves that join them are timed and verified with the rest.
    trajectory, marks, timing, moves = timed(qs, steps, ee_on=ee_on, ee_off=ee_off, kinematics=kinematics,
                                             parameters=parameters, q_rest=q_start)
    notes = [] if timing == "toppra" else ["Toppra failed on a segment: timed by the minimum-jerk fallback"]
    if flipped:
        notes.append(f"on the other {branch_words(flip_wrist, flip_shoulder)}, with joint moves into it and back "
                     f"at rest")
    if spin:
        notes.append(f"the cup spun {math.degrees(spin):+.0f} deg about its axis while it holds the part: "
                     f"as adapted, the wrist could not follow ({first_error})")
    return ArmTrajectory(arm=kinematics.arm_name, trajectory=trajectory, grasp_time=marks[0],
                         release_time=marks[1], waypoint_steps=steps, waypoint_q=qs, timing=timing, cup_spin=spin,
                         joint_moves=moves, notes=notes, seconds={"ik": solved - start, "timing": time.perf_counter() - solved},
                         ik_solves={"closed form": solver.closed_form_solves, "numerical": solver.numerical_solves})
