"""From an adapted TCP path to a timed joint trajectory of one arm.

1. Waypoints: the path's points that RDP keeps at ``waypoint_tolerance`` (in metres of
   TCP position plus ``lever`` x radians of orientation), never more than
   ``max_spacing`` apart, the grasp and release always among them.
2. Joint waypoints by Drake's ``InverseKinematics`` (position and orientation within the
   given tolerances, joint limits), each seeded with the previous solution and pulled
   towards it by a quadratic cost, so that the arm stays on its branch; a waypoint whose
   solution jumps more than ``max_joint_step`` in a joint from the previous one (a
   branch flip, a full turn of a wrist) is refused.
   When the arm cannot follow the path so (in practice: the last wrist joint would pass
   its limit of two turns), the cup is spun about its own axis by a quarter or half turn
   while it holds the part, and the path is tried again: the cup is round, and a spin
   about its axis at the grasp that stays until the release carries the part exactly as
   before (the spin blends in over the approach, and out after the release).
   With ``flip_wrist``, the path is followed on the other wrist branch (wrist 2 turned
   the other way, the forearm reaching the TCP from beyond it rather than from the robot's
   side: a tall tool beside a part can stand where the forearm would come down); with
   ``flip_shoulder``, on the other shoulder branch (the pan turned so that the upper arm
   and forearm, offset sideways from the pan axis, pass on the other side of the line
   from the shoulder to the wrist: a tall tool on the one side is then clear); each
   reached by a joint move from the rest configuration and left by one back to it.
3. Timing: each of the sub-paths a, b, c is a cubic spline through its joint waypoints
   (those within ``NEAR_TWIN_RAD`` of the one before taken as one knot), parameterised by
   Drake's Toppra within the joint velocity and acceleration limits, rest to rest (the
   suction switches while the arm is still), with ``dwell`` seconds of stillness at the
   grasp and the release. When Toppra fails (on its default grid and on a denser one), a fallback stretches a
   minimum-jerk timing of the spline until the limits hold (reported). A joint move, timed
   in closed form (along its straight line in joint space, the trapezoidal speed profile
   within the limits: Toppra's answer, without its grid), leads from where the arm stands
   to the path's first waypoint and one from
   the last waypoint back: the trajectory starts and ends where the arm stands, and
   every motion the arm makes is in it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics, OrientationConstraint
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.solvers import ChooseBestSolver, MakeSolver
from pydrake.trajectories import PathParameterizedTrajectory, PiecewisePolynomial

from workcell.closed_form_ik import flange_pose, nearest_solution
from workcell.errors import UserError
from workcell.polyline import rdp_importance
from workcell.poses import pose_from_row, quaternion_about_z, quaternion_product

__all__ = ["joint_samples", "TrajectoryParameters", "ArmTrajectory", "PlanningError", "plan_arm_trajectory",
           "spun_cup", "steady_cup", "contact_steps", "other_branch", "CUP_SPINS"]


_LONGEST_SEGMENT_S = 120.0  # s: a Toppra timing longer than this is taken as failed
_UR10_D4 = 0.163941  # m: the sideways offset of the UR10's wrist from its pan axis (DH d4)
_UR10_D6 = 0.0922  # m: from the wrist centre to the flange (DH d6)
SEAM_MARGIN = 0.9  # of the UR10's joint limits: the most a whole subtask's motion may use
NEAR_TWIN_RAD = 1e-3  # rad: joint waypoints closer than this are one knot of the timing spline
LIMIT_MARGIN_RAD = 0.05  # rad: a closed-form IK solution nearer a joint limit is solved by SNOPT instead
TOPPRA_GRID_ERRORS = (1e-3, 1e-4)  # Toppra's grids tried in turn: Drake's default, then a denser one
# Spins of the cup about its axis (rad) tried in turn when the arm cannot follow the path.
CUP_SPINS = (0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi)


class PlanningError(UserError):
    """A path that cannot become a joint trajectory; the message says where and why."""


@dataclass(frozen=True)
class TrajectoryParameters:
    """Tolerances and limits of the path-to-trajectory step, with their defaults.

    position_tolerance : m, IK's TCP position tolerance (default 0.5 mm).
    angle_tolerance : rad, IK's orientation tolerance (default 0.5 deg).
    target_angle_tolerance : rad, the same at the grasp and the release and within
        ``contact_zone`` of them (default 0.05 deg): a cup tilted 0.5 deg there set a side
        part down 2.2 deg turned.
    contact_zone : m of TCP travel along the path before and after the grasp and the
        release (3 cm): where the cup comes down onto the part and lifts off it, and the
        held part onto its support. There, the cup keeps the grasp's (or the release's)
        orientation (:func:`steady_cup`) and the waypoints are solved within
        ``contact_position_tolerance`` (0.1 mm) and ``target_angle_tolerance``: a cup
        that came down 0.5 deg tilted and wandering a millimetre sideways turned a side
        part 2.4 deg as it touched it. (Waypoints added there to hold the TCP closer
        between them made the timing slow the motion down by up to 2x: knots that close
        make the joint spline ring.)
    waypoint_tolerance : m, how far the path may be from its waypoints' polyline (1 mm).
    joint_path_tolerance : m, how far the TCP may stray from the path between two joint
        waypoints (their joint-space interpolation; 3 mm): where it strays farther, the
        path step halfway becomes a waypoint too.
    max_spacing : m, the most TCP travel between two waypoints (3 cm).
    max_joint_step : rad, the most a joint may turn between two waypoints (0.6 rad).
    velocity_scale, acceleration_scale : fractions of the UR10's limits to plan to.
    dwell : s, stillness at the grasp and the release.
    carry_acceleration : m/s^2, the most the TCP accelerates (each world axis) while it
        carries a part, or None (no limit but the joints'): keeps a heavy part's swing on
        the cup within bounds (set per part by :func:`verify.plan.plan_scene`).
    """

    position_tolerance: float = 0.0005
    angle_tolerance: float = math.radians(0.5)
    target_angle_tolerance: float = math.radians(0.05)
    contact_zone: float = 0.03
    contact_position_tolerance: float = 0.0001
    waypoint_tolerance: float = 0.001
    joint_path_tolerance: float = 0.003
    max_spacing: float = 0.03
    max_joint_step: float = 0.6
    velocity_scale: float = 0.5
    acceleration_scale: float = 0.5
    dwell: float = 0.3
    lever: float = 0.1
    carry_acceleration: float | None = None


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
    timing : str
        ``"toppra"`` or ``"fallback"``.
    joint_moves : tuple of (float, float)
        Time windows (s) of the two joint moves, from where the arm stands to the path's
        first point and from its last point back (into and out of another branch, see
        ``flip_wrist``), in which the TCP is off the path by design.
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
    trajectory: object
    grasp_time: float
    release_time: float
    waypoint_steps: np.ndarray
    waypoint_q: np.ndarray
    timing: str = "toppra"
    cup_spin: float = 0.0
    joint_moves: tuple = ()
    notes: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    ik_solves: dict = field(default_factory=dict)

    @property
    def end_time(self) -> float:
        return float(self.trajectory.end_time())


def contact_steps(path: np.ndarray, ee_on: int, ee_off: int, zone: float) -> np.ndarray:
    """Boolean mask, shape (n_steps,): the path steps within ``zone`` (m) of TCP travel
    along ``path`` (n_steps, 8) before or after the grasp step ``ee_on`` or the release
    step ``ee_off``."""
    travel = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path[:, 1:4], axis=0), axis=1))]
    return (np.abs(travel - travel[ee_on]) <= zone) | (np.abs(travel - travel[ee_off]) <= zone)


def _waypoints(path: np.ndarray, ee_on: int, ee_off: int, parameters: TrajectoryParameters) -> np.ndarray:
    """Path steps kept as waypoints, increasing (ends, grasp and release included)."""
    keep = set()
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


class _PoseSolver:
    """Drake ``InverseKinematics`` of one arm's TCP pose, the program made once and its
    target and reference changed per solve (making a program and its context for every
    waypoint took a fifth of the IK's time).

    The program, per solve: the TCP position within ``position_tolerance`` (each axis)
    and its orientation within ``angle_tolerance`` of the target, the joint limits, and
    a quadratic cost pulling the joints towards a reference. The reference is the UR10's
    closed-form solution of the target nearest to the seed (:mod:`workcell.closed_form_ik`,
    the same branch as the seed): that solution is the program's optimum (the cost is
    zero there), and once Drake's evaluators of the program's constraints find it
    satisfies all of them it is the answer without a numerical solve (a SNOPT solve
    from it took 0.4 ms, all overhead; the closed form and the check, 0.07 ms). Where
    there is none (an arm the closed form does not describe, a pose at a wrist
    singularity, none within the limits, one within :data:`LIMIT_MARGIN_RAD` of them) the
    reference is the seed and SNOPT solves the program from it.
    """

    def __init__(self, kinematics, parameters: TrajectoryParameters):
        self.kinematics, self.parameters = kinematics, parameters
        plant = kinematics.plant
        self._context = plant.CreateDefaultContext()
        self._ik = InverseKinematics(plant, self._context)
        self._position = self._ik.AddPositionConstraint(kinematics.tcp, np.zeros(3), plant.world_frame(),
                                                        -np.ones(3), np.ones(3))
        self._orientation = self._ik.AddOrientationConstraint(kinematics.tcp, RotationMatrix(), plant.world_frame(),
                                                              RotationMatrix(), parameters.angle_tolerance)
        self._cost = self._ik.prog().AddQuadraticErrorCost(np.eye(6), np.zeros(6), self._ik.q())
        self._solver = MakeSolver(ChooseBestSolver(self._ik.prog()))  # what Solve() picks: SNOPT
        self._flange = _flange_map(kinematics)
        self.closed_form_solves = self.numerical_solves = 0

    def solve(self, X: RigidTransform, seed: np.ndarray, tight: bool = False) -> np.ndarray | None:
        """Joints, shape (6,), putting the TCP at ``X`` (world) near ``seed`` (6,), or None;
        ``tight``: within the contact zone's tolerances rather than the path's."""
        plant, prog, q, tolerance = self.kinematics.plant, self._ik.prog(), self._ik.q(), self.parameters
        p = X.translation()
        position = tolerance.contact_position_tolerance if tight else tolerance.position_tolerance
        self._position.evaluator().set_bounds(p - position, p + position)
        # Removed and added again, the orientation constraint stays after the position's,
        # as in a program made afresh (SNOPT sees the constraints in that order).
        prog.RemoveConstraint(self._orientation)
        self._orientation = prog.AddConstraint(
            OrientationConstraint(plant, self.kinematics.tcp, RotationMatrix(), plant.world_frame(), X.rotation(),
                                  tolerance.target_angle_tolerance if tight else tolerance.angle_tolerance,
                                  self._context), q)
        closed_form = self._closed_form(X, seed)
        if closed_form is not None and prog.CheckSatisfied(prog.GetAllConstraints(), closed_form, 1e-9):
            self.closed_form_solves += 1
            return closed_form
        prog.RemoveCost(self._cost)
        self._cost = prog.AddQuadraticErrorCost(np.eye(6), seed, q)
        self.numerical_solves += 1
        result = self._solver.Solve(prog, seed, None)
        return result.GetSolution(q) if result.is_success() else None

    def _closed_form(self, X: RigidTransform, seed: np.ndarray) -> np.ndarray | None:
        """The closed-form solution (6,) of the TCP pose ``X`` nearest to ``seed``, or None,
        also where it lies within :data:`LIMIT_MARGIN_RAD` of a joint limit.

        Nearer a limit, SNOPT solves instead: pulled towards the previous waypoint, it
        stops where the orientation tolerance first allows, which leaves the spline
        through the waypoints room to swing (seen: hard scene 34, wrist 3 at 0.2 mrad
        from its limit of two turns at the exact solution, and the spline 1.5 mrad past
        it)."""
        if self._flange is None:
            return None
        X_base_inv, X_tcp_flange = self._flange
        T = (X_base_inv @ X @ X_tcp_flange).GetAsMatrix4()
        return nearest_solution(T, seed, self.kinematics.lower + LIMIT_MARGIN_RAD,
                                self.kinematics.upper - LIMIT_MARGIN_RAD)


def _flange_map(kinematics, samples: int = 4, tolerance: float = 1e-9):
    """(base_link's pose in the world, inverted; the flange in the TCP frame) when the
    arm's ``base_link``-to-``tool0`` chain is the UR10 of :mod:`workcell.closed_form_ik`
    (checked against Drake's kinematics at a few configurations), else None."""
    plant, context = kinematics.plant, kinematics.plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for q in rng.uniform(-math.pi, math.pi, (samples, 6)):
        plant.SetPositions(context, q)
        X = kinematics.base.CalcPoseInWorld(context).inverse() @ kinematics.tool0.CalcPoseInWorld(context)
        if np.abs(X.GetAsMatrix4() - flange_pose(q)).max() > tolerance:
            return None
    X_tcp_flange = kinematics.tcp.CalcPoseInWorld(context).inverse() @ kinematics.tool0.CalcPoseInWorld(context)
    return kinematics.base.CalcPoseInWorld(context).inverse(), X_tcp_flange


def _bridged(solver: _PoseSolver, path, previous: int, step: int, seed, depth: int = 4):
    """The joints at ``step`` reached from ``seed`` (the joints at ``previous``) through
    the path steps halfway, recursively, or None.

    From a seed a few centimetres away the solver now and then lands on the other wrist
    branch (seen: wrist 2 flipped from -pi/2 to pi/2 for a 3 cm lift off a grasp); from
    a seed nearer it stays on the seed's branch."""
    parameters = solver.parameters
    if depth == 0 or step - previous < 2:
        return None
    middle = (previous + step) // 2
    q_middle = solver.solve(pose_from_row(path[middle, 1:]), seed)
    if q_middle is None or np.abs(q_middle - seed).max() > parameters.max_joint_step:
        q_middle = _bridged(solver, path, previous, middle, seed, depth - 1)
        if q_middle is None:
            return None
    q = solver.solve(pose_from_row(path[step, 1:]), q_middle)
    if q is None or np.abs(q - q_middle).max() > parameters.max_joint_step:
        return _bridged(solver, path, middle, step, q_middle, depth - 1)
    return q


def _time_segment(q: np.ndarray, kinematics, v_max: np.ndarray, a_max: np.ndarray,
                  tcp_acceleration: float | None = None):
    """A rest-to-rest timed spline through joint waypoints (n, 6): (trajectory, timing);
    with ``tcp_acceleration`` (m/s^2), the TCP's translational acceleration bounded too."""
    q = _without_near_twins(q)
    distance = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
    if distance[-1] < 1e-9:
        return _still(q[0])
    s = distance / distance[-1]
    s = s + 1e-9 * np.arange(len(s))  # strictly increasing knots
    path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(s, q.T, np.zeros(6), np.zeros(6))
    # Toppra on its default grid can find a speed of zero inside the path where the
    # spline bends hard between grid points (seen: hard scene 84); a grid of about three
    # times the points then times it (4.39 s, against 23 s by the fallback).
    for max_err in TOPPRA_GRID_ERRORS:
        s_of_t = _toppra(path, kinematics, v_max, a_max, tcp_acceleration, max_err)
        if s_of_t is not None:
            return _within_limits(PathParameterizedTrajectory(path, s_of_t), s_of_t, path, v_max, a_max), "toppra"
    return _fallback_timing(q, v_max, a_max), "fallback"


def _still(q: np.ndarray):
    """A segment that does not move: the arm held at ``q`` (6,) for a millisecond.
    Returns (trajectory, "still")."""
    return PiecewisePolynomial.ZeroOrderHold([0.0, 1e-3], np.c_[q, q]), "still"


def _straight_move(q0: np.ndarray, q1: np.ndarray, v_max: np.ndarray, a_max: np.ndarray):
    """The time-optimal rest-to-rest motion along the straight joint-space line from
    ``q0`` to ``q1`` (6,) within the joint limits: the trapezoidal (or triangular) speed
    profile, exactly what Toppra finds on that path, in closed form (Toppra took 10-20 ms
    on its 129 grid points for it). Returns (trajectory, "trapezoid")."""
    delta = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    moving = np.abs(delta) > 0
    if not moving.any():
        return _still(q0)
    speed = float(np.min(v_max[moving] / np.abs(delta[moving])))  # of the line's parameter u in [0, 1]
    acceleration = float(np.min(a_max[moving] / np.abs(delta[moving])))
    t_ramp = speed / acceleration
    if speed * t_ramp >= 1.0:  # triangular: the top speed is never reached
        t_ramp = math.sqrt(1.0 / acceleration)
        speed, t_cruise = acceleration * t_ramp, 0.0
    else:
        t_cruise = (1.0 - speed * t_ramp) / speed
    breaks = [0.0, t_ramp, t_ramp + t_cruise, 2 * t_ramp + t_cruise]
    u = [0.0, 0.5 * speed * t_ramp, 1.0 - 0.5 * speed * t_ramp, 1.0]
    du = [0.0, speed, speed, 0.0]
    keep = np.r_[True, np.diff(breaks) > 1e-12]  # no cruise: the two middle breaks are one
    breaks, u, du = np.array(breaks)[keep], np.array(u)[keep], np.array(du)[keep]
    # Each piece is a quadratic in t, which a cubic Hermite through its ends reproduces.
    return PiecewisePolynomial.CubicHermite(breaks, np.outer(delta, u) + q0[:, None], np.outer(delta, du)), "trapezoid"


def _toppra(path, kinematics, v_max: np.ndarray, a_max: np.ndarray, tcp_acceleration: float | None,
            max_err: float):
    """Toppra's time scaling s(t) of the joint ``path`` within the limits, on a grid of
    ``max_err`` (CalcGridPointsOptions), or None where it fails."""
    options = CalcGridPointsOptions()
    options.max_err = max_err
    try:
        toppra = Toppra(path, kinematics.plant, Toppra.CalcGridPoints(path, options))
        toppra.AddJointVelocityLimit(-v_max, v_max)
        toppra.AddJointAccelerationLimit(-a_max, a_max)
        if tcp_acceleration is not None:
            limit = np.r_[np.full(3, 1e3), np.full(3, tcp_acceleration)]  # [angular, translational]
            toppra.AddFrameAccelerationLimit(kinematics.tcp, -limit, limit)
        s_of_t = toppra.SolvePathParameterization()
    except RuntimeError:
        return None
    if s_of_t is None or not 0.0 < s_of_t.end_time() < _LONGEST_SEGMENT_S:
        return None  # failed, or a degenerate solution (a speed of zero inside the path)
    return s_of_t


def _without_near_twins(q: np.ndarray, within: float = NEAR_TWIN_RAD) -> np.ndarray:
    """The joint waypoints (n, 6) without those ``within`` rad (joint-space norm) of the
    one kept before them; the last waypoint is kept, in place of its near twin before it.

    Where the arm stands almost still on the path (the demos paused before the grasp:
    0.05 mm of TCP travel over 27 path steps), two waypoints lie 1e-4 rad apart. The C2
    spline through them must turn within that hair of an interval, and swings the curve
    off the path over the waypoints before it (seen: 12 mm in the 3 cm descent to a
    part, hard scene 84)."""
    keep = [0]
    for k in range(1, len(q)):
        if np.linalg.norm(q[k] - q[keep[-1]]) >= within:
            keep.append(k)
        elif k == len(q) - 1 and keep[-1] != 0:
            keep[-1] = k
    if keep[-1] != len(q) - 1:
        keep.append(len(q) - 1)
    return q[keep]


def _fallback_timing(q: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, slack: float = 1.5):
    """When Toppra fails: a shape-preserving cubic through the joint waypoints (n, 6), each
    segment given the time a rest-to-rest cubic needs within the limits (peak speed
    1.5 dq / T, peak acceleration 6 dq / T^2), the whole stretched until it keeps
    ``slack`` x the limits. (A minimum-jerk timing of the path spline took 87 s and once
    12 800 s: the spline's derivatives explode between waypoints a hair apart.)"""
    keep = np.r_[True, np.linalg.norm(np.diff(q, axis=0), axis=1) > 1e-9]
    q = q[keep]
    if len(q) < 2:
        return PiecewisePolynomial.ZeroOrderHold([0.0, 1e-3], np.c_[q[0], q[0]])
    step = np.abs(np.diff(q, axis=0))
    durations = np.maximum(0.02, np.maximum(np.max(1.5 * step / v_max, axis=1), np.sqrt(np.max(6 * step / a_max, axis=1))))
    times = np.r_[0.0, np.cumsum(durations)]
    for _ in range(5):
        trajectory = PiecewisePolynomial.CubicShapePreserving(times, q.T, zero_end_point_derivatives=True)
        k = _stretch_factor(trajectory, v_max, a_max, slack)
        if k <= 1.0 + 1e-6:
            break
        times = times * k
    return trajectory


def joint_samples(trajectory, dt: float = 0.005) -> tuple:
    """(times (n,), q, v, a (n, 6) each): ``trajectory`` sampled every ``dt`` from 0 to its
    end, velocity and acceleration by central differences; ``a`` lacks the two samples at
    either end, where the differences are one-sided (shape (n - 4, 6))."""
    times = np.arange(0.0, trajectory.end_time() + dt / 2, dt)
    q = trajectory.vector_values(times).T
    v = np.gradient(q, dt, axis=0)
    return times, q, v, np.gradient(v, dt, axis=0)[2:-2]


def _stretch_factor(trajectory, v_max: np.ndarray, a_max: np.ndarray, slack: float, dt: float = 0.005) -> float:
    """The time stretch ``k`` >= 1 (velocity / k, acceleration / k^2) that brings
    ``trajectory``, sampled every ``dt``, within ``slack`` x the limits."""
    _, _, v, a = joint_samples(trajectory, dt)
    return max(1.0, float(np.max(np.abs(v) / v_max)) / slack, float(np.sqrt(np.max(np.abs(a) / a_max) / slack)))


def _within_limits(trajectory, s_of_t, path, v_max: np.ndarray, a_max: np.ndarray, slack: float = 1.5,
                   dt: float = 0.005):
    """``trajectory`` slowed down uniformly where it overshoots ``slack`` x the limits.

    Toppra keeps the limits at its grid points; between them the spline's curvature can
    raise the joint acceleration above them (seen: 2.4x at a sharp bend). Verification
    checks every 5 ms, so the same check here decides a time stretch ``k`` (velocity
    / k, acceleration / k^2) instead of a refusal.
    """
    if trajectory.end_time() < 3.5 * dt:  # fewer than five samples: no central differences
        return trajectory
    k = _stretch_factor(trajectory, v_max, a_max, slack, dt)
    if k <= 1.0:
        return trajectory
    knots = np.linspace(s_of_t.start_time(), s_of_t.end_time(), max(20, int(s_of_t.end_time() / 0.02)))
    values = np.array([s_of_t.value(t).ravel() for t in knots]).T
    rates = np.array([s_of_t.EvalDerivative(t, 1).ravel() for t in knots]).T / k
    stretched = PiecewisePolynomial.CubicHermite(k * knots, values, rates)
    return PathParameterizedTrajectory(path, stretched)


def plan_arm_trajectory(path: np.ndarray, ee_on: int, ee_off: int, kinematics, q_start: np.ndarray,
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
    solver = _PoseSolver(kinematics, parameters)
    q_start = np.asarray(q_start, dtype=float)
    flipped = flip_wrist or flip_shoulder
    q_path = other_branch(solver, q_start, flip_wrist, flip_shoulder, branch_rank) if flipped else q_start
    first_error = None
    contact = contact_steps(path, ee_on, ee_off, parameters.contact_zone)
    steadied = steady_cup(path, ee_on, ee_off, contact)
    for spin in CUP_SPINS:
        spun = spun_cup(steadied, ee_on, ee_off, spin)  # a spin, blended in before the zone, turns it as a whole
        steps = _waypoints(spun, ee_on, ee_off, parameters)
        try:
            qs = _joint_waypoints(spun, steps, solver, q_path, contact)
            break
        except PlanningError as err:
            first_error = first_error or err
    else:
        raise first_error
    steps, qs = _densified(spun, steps, qs, solver, contact)
    solved = time.perf_counter()
    # The trajectory starts and ends at q_start, where the arm stands: the path's first
    # and last points are near it but not at it (the learned Gaussians' means), and the
    # joint moves that join them are timed and verified with the rest.
    trajectory, marks, timing, moves = _timed(qs, steps, ee_on, ee_off, kinematics, parameters, q_start)
    notes = [] if timing == "toppra" else ["Toppra failed on a segment: timed by the minimum-jerk fallback"]
    if flipped:
        notes.append(f"on the other {_branch_words(flip_wrist, flip_shoulder)}, with joint moves into it and back "
                     f"at rest")
    if spin:
        notes.append(f"the cup spun {math.degrees(spin):+.0f} deg about its axis while it holds the part: "
                     f"as adapted, the wrist could not follow ({first_error})")
    return ArmTrajectory(arm=kinematics.arm_name, trajectory=trajectory, grasp_time=marks[0],
                         release_time=marks[1], waypoint_steps=steps, waypoint_q=qs, timing=timing, cup_spin=spin,
                         joint_moves=moves, notes=notes, seconds={"ik": solved - start, "timing": time.perf_counter() - solved},
                         ik_solves={"closed form": solver.closed_form_solves, "numerical": solver.numerical_solves})


def _branch_words(flip_wrist: bool, flip_shoulder: bool) -> str:
    wrist, shoulder = "wrist branch (wrist 2 turned the other way)", "shoulder branch (the pan turned, the arm's " \
        "links on the other side)"
    return " and ".join(words for flip, words in ((flip_shoulder, shoulder), (flip_wrist, wrist)) if flip)


def other_branch(solver: _PoseSolver, q: np.ndarray, flip_wrist: bool, flip_shoulder: bool,
                 rank: int = 0) -> np.ndarray:
    """The joints, shape (6,), that put the TCP where ``q`` (6,) puts it on another
    branch, the nearest such to ``q``: with ``flip_wrist``, the sign of sin(wrist 2)
    changed; with ``flip_shoulder``, the pan on its other solution (the links from the
    shoulder to the wrist, offset sideways from the pan axis, on the other side);
    either or both.

    Seeds: for the wrist, ``q`` with wrist 2 and wrist 3 turned half a turn and wrist 1
    by none or half a turn; for the shoulder, the pan turned by either way by the angle
    between its two solutions, 2 acos(d4 / r) (r the wrist centre's distance from the
    pan axis, d4 the UR10's sideways offset), and the lift, elbow and wrist 1 mirrored.

    ``rank``: the nearest such (0), or (1) the nearest with wrist 2 turned the other way
    round than to that one (for the wrist, as far from ``q``: which of the two joint
    moves clears the arm only verification can tell).

    Raises PlanningError when no seed converges within the joint limits."""
    kinematics = solver.kinematics
    X = kinematics.tcp_pose(q)
    seeds = []
    if flip_shoulder:
        X0 = kinematics.tool0.CalcPoseInWorld(kinematics.context)  # at q, which tcp_pose set
        wrist = X0.translation() - _UR10_D6 * X0.rotation().col(2)  # the wrist centre, above the flange
        axis = kinematics.shoulder_position()
        reach = max(float(np.hypot(*(wrist - axis)[:2])), _UR10_D4 + 1e-3)
        turn = 2.0 * math.acos(_UR10_D4 / reach)
        for pan in (q[0] + turn, q[0] - turn, q[0] + turn - 2 * math.pi, q[0] - turn + 2 * math.pi):
            for d4 in (0.0, math.pi, -math.pi):
                seeds.append([pan, -math.pi - q[1], -q[2], -math.pi - q[3] + d4, q[4], q[5]])
    else:
        for d4 in (0.0, math.pi, -math.pi):
            for d5 in (math.pi, -math.pi):
                for d6 in (math.pi, -math.pi):
                    seeds.append(q + [0.0, 0.0, 0.0, d4, d5, d6])
    found = []
    for seed in np.array(seeds):
        if np.any(seed < kinematics.lower) or np.any(seed > kinematics.upper):
            continue
        solution = solver.solve(X, seed)
        if solution is None:
            continue
        wrist_flipped = math.sin(solution[4]) * math.sin(q[4]) < 0
        shoulder_flipped = abs(math.remainder(solution[0] - q[0], 2 * math.pi)) > 0.5
        if wrist_flipped == flip_wrist and shoulder_flipped == flip_shoulder:
            found.append(solution)
    if not found:
        raise PlanningError(f"{kinematics.arm_name} arm: no configuration on the other "
                            f"{_branch_words(flip_wrist, flip_shoulder)} at rest within the joint limits")
    found.sort(key=lambda s: float(np.abs(s - q).sum()))
    if rank == 0:
        return found[0]
    # Wrist 2 turned the other way round than to the nearest.
    other_way = [s for s in found if (s[4] - q[4]) * (found[0][4] - q[4]) < 0]
    if not other_way:
        raise PlanningError(f"{kinematics.arm_name} arm: no configuration on the other "
                            f"{_branch_words(flip_wrist, flip_shoulder)} with wrist 2 turned the other way "
                            f"within the joint limits")
    return other_way[0]


def steady_cup(path: np.ndarray, ee_on: int, ee_off: int, contact: np.ndarray) -> np.ndarray:
    """``path`` (n, 8) with the cup's orientation in the ``contact`` steps (mask, shape
    (n,)) held at the grasp's (the steps nearer the grasp) or the release's: the cup comes
    down onto the part, and sets it down, without turning. The learned orientation wobbles
    by tenths of a degree there, which IK within the contact zone's tolerance would follow
    with the wrist, and the timing would slow down for."""
    out = path.copy()
    steps = np.flatnonzero(contact)
    nearer_grasp = steps < (ee_on + ee_off) / 2
    out[steps[nearer_grasp], 4:] = path[ee_on, 4:]
    out[steps[~nearer_grasp], 4:] = path[ee_off, 4:]
    return out


def spun_cup(path: np.ndarray, ee_on: int, ee_off: int, spin: float, blend: float = 0.8) -> np.ndarray:
    """``path`` (n, 8) with the cup spun by ``spin`` (rad) about its own z axis from the
    grasp step ``ee_on`` to the release step ``ee_off``, blended in smoothly over the
    first ``blend`` of the steps before the grasp and out over the last ``blend`` of
    those after the release (the ends, the arm at rest, keep their orientation).

    A turn about the TCP's own axis (the quaternion multiplied on the right) leaves the
    held part's motion exactly as it was: X_WT(t) Rz X_WT(grasp)^-1 Rz^-1 is X_WT(t)
    X_WT(grasp)^-1 for any path orientation, not only for a cup pointing straight down.
    """
    if spin == 0.0:
        return path
    n = len(path)
    steps = np.arange(n, dtype=float)
    rise = np.clip(steps / max(blend * ee_on, 1.0), 0.0, 1.0)
    fall = np.clip((n - 1 - steps) / max(blend * (n - 1 - ee_off), 1.0), 0.0, 1.0)
    share = np.where(steps <= ee_on, rise, np.where(steps >= ee_off, fall, 1.0))
    share = share * share * (3 - 2 * share)  # smoothstep: no jolt where the spin starts
    out = path.copy()
    for k in np.flatnonzero(share > 0):
        out[k, 4:] = quaternion_product(path[k, 4:], quaternion_about_z(spin * share[k]))
    return out


def _densified(path: np.ndarray, steps: np.ndarray, qs: np.ndarray, solver: _PoseSolver, contact: np.ndarray,
               rounds: int = 4) -> tuple:
    """(steps, qs) with a waypoint added halfway wherever the TCP, half way between two
    waypoints' joints, strays more than ``joint_path_tolerance`` from the path step
    halfway (a big wrist turn between two waypoints swings the TCP off the path); one in
    the ``contact`` steps (mask, shape (n_steps,)) solved within the contact zone's
    tolerances."""
    kinematics, parameters = solver.kinematics, solver.parameters
    for _ in range(rounds):
        added = []
        for i in range(len(steps) - 1):
            a, b = int(steps[i]), int(steps[i + 1])
            if b - a < 2:
                continue
            middle = (a + b) // 2
            w = (path[middle, 0] - path[a, 0]) / max(path[b, 0] - path[a, 0], 1e-12)
            q_mid = (1 - w) * qs[i] + w * qs[i + 1]
            if np.linalg.norm(kinematics.tcp_pose(q_mid).translation() - path[middle, 1:4]) <= \
                    parameters.joint_path_tolerance:
                continue
            q = solver.solve(pose_from_row(path[middle, 1:]), q_mid, tight=bool(contact[middle]))
            if q is not None and max(np.abs(q - qs[i]).max(), np.abs(q - qs[i + 1]).max()) <= parameters.max_joint_step:
                added.append((i + 1, middle, q))
        if not added:
            break
        for index, step, q in reversed(added):
            steps = np.insert(steps, index, step)
            qs = np.insert(qs, index, q, axis=0)
    return steps, qs


def _joint_waypoints(path: np.ndarray, steps: np.ndarray, solver: _PoseSolver, q_start,
                     contact: np.ndarray) -> np.ndarray:
    """Joints at the waypoint ``steps``, shape (n_waypoints, 6), each solution seeded with
    (and pulled towards) the one before; a jump bridged through the path steps halfway.
    In the ``contact`` steps (mask, shape (n_steps,): near the grasp and the release),
    refined from there to within the contact zone's tolerances."""
    kinematics, parameters = solver.kinematics, solver.parameters
    seed = np.asarray(q_start, dtype=float)
    qs = []
    for step in steps:
        X = pose_from_row(path[step, 1:])
        q = solver.solve(X, seed)
        if qs and (q is None or np.abs(q - seed).max() > parameters.max_joint_step):
            bridged = _bridged(solver, path, int(steps[len(qs) - 1]), int(step), seed)
            q = q if bridged is None else bridged
        if q is None:
            raise PlanningError(f"{kinematics.arm_name} arm: no joint solution for path step {step} "
                                f"(TCP at {np.round(X.translation(), 3).tolist()}) within "
                                f"{1000 * parameters.position_tolerance:g} mm and "
                                f"{math.degrees(parameters.angle_tolerance):g} deg near the previous "
                                f"configuration: out of reach or past a joint limit")
        if contact[step]:
            refined = solver.solve(X, q, tight=True)
            q = q if refined is None else refined
        jump = np.abs(q - seed)
        if qs and jump.max() > parameters.max_joint_step:
            joint = int(np.argmax(jump))
            raise PlanningError(f"{kinematics.arm_name} arm: joint {joint + 1} would turn {jump[joint]:.2f} rad "
                                f"between path steps {steps[len(qs) - 1]} and {step} (at most "
                                f"{parameters.max_joint_step} rad): a branch flip or a full wrist turn")
        qs.append(q)
        seed = q
    return np.array(qs)


def _timed(qs: np.ndarray, steps: np.ndarray, ee_on: int, ee_off: int, kinematics, parameters,
           q_rest: np.ndarray) -> tuple:
    """(trajectory, (grasp time, release time), "toppra" or "fallback", joint moves):
    sub-paths a, b, c timed rest to rest, with ``dwell`` seconds still at the grasp and
    the release; a joint move from ``q_rest`` to the first waypoint before them and one
    from the last back to it after, each rest to rest (their time windows, s, are the
    joint moves; a move of no length is a still moment of 1 ms)."""
    # The UR10's limits, as its model states them (drake:acceleration in the URDF).
    v_limit, a_limit = kinematics.plant.GetVelocityUpperLimits(), kinematics.plant.GetAccelerationUpperLimits()
    velocity, acceleration = v_limit * parameters.velocity_scale, a_limit * parameters.acceleration_scale
    i_on, i_off = int(np.searchsorted(steps, ee_on)), int(np.searchsorted(steps, ee_off))
    segments = [(np.array([q_rest, qs[0]]), False), (qs[0: i_on + 1], False), (qs[i_on: i_off + 1], True),
                (qs[i_off:], False), (np.array([qs[-1], q_rest]), False)]
    dwell_after = {1, 2}  # a dwell after sub-paths a and b
    pieces, timings = [], []
    for k, (q, carrying) in enumerate(segments):
        if k in (0, len(segments) - 1):  # the joint moves
            trajectory, timing = _straight_move(q[0], q[1], velocity, acceleration)
        else:
            trajectory, timing = _time_segment(q, kinematics, velocity, acceleration,
                                               parameters.carry_acceleration if carrying else None)
        pieces.append(trajectory)
        timings.append(timing)
    # One trajectory: move in, a, dwell, b, dwell, c, move out, as dense samples
    # through a shape-preserving cubic.
    times, values, offset, marks = [], [], 0.0, []
    for k, piece in enumerate(pieces):
        local = np.linspace(0.0, piece.end_time(), max(2, int(piece.end_time() / 0.01) + 1))
        times.append(offset + local)
        values.append(piece.vector_values(local).T)
        offset += piece.end_time()
        if k in dwell_after:
            marks.append(offset + parameters.dwell / 2)
            times.append(np.array([offset + parameters.dwell]))
            values.append(values[-1][-1:])
            offset += parameters.dwell
    times, values = np.concatenate(times), np.vstack(values)
    keep = np.r_[True, np.diff(times) > 1e-6]
    times, values = times[keep], values[keep]
    trajectory = PiecewisePolynomial.CubicShapePreserving(times, values.T, zero_end_point_derivatives=True)
    # The spline through the pieces' samples can overshoot where a piece starts from
    # rest (seen: 1.02 x the UR10's joint acceleration limit just after a release, the
    # pieces themselves within 0.75 x): then the whole is slowed, uniformly, to keep
    # within SEAM_MARGIN of the UR10's limits.
    # Sampled anew once stretched, a sharp bend can read higher than before (seen: 0.9 x
    # the limit become 1.001 x): checked again until it holds.
    stretch = 1.0
    for _ in range(4):
        k = _stretch_factor(trajectory, v_limit, a_limit, slack=SEAM_MARGIN)
        if k <= 1.0:
            break
        stretch *= k
        times, offset, marks = k * times, k * offset, [k * m for m in marks]
        trajectory = PiecewisePolynomial.CubicShapePreserving(times, values.T, zero_end_point_derivatives=True)
    timing = "toppra" if all(t in ("toppra", "still", "trapezoid") for t in timings) else "fallback"
    moves = ((0.0, stretch * pieces[0].end_time()), (offset - stretch * pieces[-1].end_time(), offset))
    return trajectory, marks, timing, moves
