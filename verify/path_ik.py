"""The IK path solver: an arm's joints at the waypoints of a TCP path, on one branch.

:class:`PoseSolver` solves one TCP pose: Drake's ``InverseKinematics`` program (position
and orientation within the tolerances, the joint limits, a quadratic cost towards a
reference), answered by the UR10's closed form where that satisfies the program, else by
SNOPT. :func:`joint_waypoints` solves the waypoints in turn, each seeded with the one
before so that the arm stays on its branch, bridging a jump through the path steps
halfway and refusing one that remains (a branch flip, a full turn of a wrist);
:func:`densified` adds waypoints where the joint-space interpolation between two strays
from the path.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics, OrientationConstraint
from pydrake.solvers import ChooseBestSolver, MakeSolver

from verify.trajectory_parameters import PlanningError, TrajectoryParameters
from workcell.closed_form_ik import branch_solutions, flange_pose, nearest_solution
from workcell.poses import pose_from_row

__all__ = ["LIMIT_MARGIN_RAD", "SOLVED_LIMIT_MARGIN_RAD", "PoseSolver", "joint_waypoints", "densified"]

LIMIT_MARGIN_RAD = 0.05  # rad: a closed-form IK solution nearer a joint limit is solved by SNOPT instead
# rad: what SNOPT's solutions keep from a joint limit. One on the limit itself (wrist 3 at
# two turns, where a carry's turn ends) lets the spline through it overshoot the limit
# by a few hundredths of a milliradian, which verification refuses.
SOLVED_LIMIT_MARGIN_RAD = 0.01


class PoseSolver:
    """Drake ``InverseKinematics`` of one arm's TCP pose, the program made once and its
    target and reference changed per solve (a program and its context made for every
    waypoint would cost a fifth of the IK's time).

    The program, per solve: the TCP position within ``position_tolerance`` (each axis)
    and its orientation within ``angle_tolerance`` of the target, the joint limits (less
    :data:`SOLVED_LIMIT_MARGIN_RAD`), and a quadratic cost pulling the joints towards a reference. The reference is the UR10's
    closed-form solution of the target nearest to the seed (:mod:`workcell.closed_form_ik`,
    the same branch as the seed): that solution is the program's optimum (the cost is
    zero there), and once Drake's evaluators of the program's constraints find it
    satisfies all of them it is the answer without a numerical solve (SNOPT, started
    there, would return it after several times the closed form's and the check's
    time, all overhead). Where
    there is none (an arm the closed form does not describe, a pose at a wrist
    singularity, none within the limits, one within :data:`LIMIT_MARGIN_RAD` of them) the
    reference is the seed and SNOPT solves the program from it.
    """

    def __init__(self, kinematics, parameters: TrajectoryParameters):
        self.kinematics, self.parameters = kinematics, parameters
        plant = kinematics.plant
        self._context = plant.CreateDefaultContext()
        self._ik = InverseKinematics(plant, self._context)
        self._position = self._ik.AddPositionConstraint(kinematics.tcp, np.zeros(3), plant.world_frame(),  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                                                        -np.ones(3), np.ones(3))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        self._orientation = self._ik.AddOrientationConstraint(kinematics.tcp, RotationMatrix(), plant.world_frame(),
                                                              RotationMatrix(), parameters.angle_tolerance)
        self._cost = self._ik.prog().AddQuadraticErrorCost(np.eye(6), np.zeros(6), self._ik.q())  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        self._ik.prog().AddBoundingBoxConstraint(np.asarray(kinematics.lower) + SOLVED_LIMIT_MARGIN_RAD,
                                                 np.asarray(kinematics.upper) - SOLVED_LIMIT_MARGIN_RAD, self._ik.q())
        self._solver = MakeSolver(ChooseBestSolver(self._ik.prog()))  # what Solve() picks: SNOPT
        self._flange = _flange_map(kinematics)
        self.closed_form_solves = self.numerical_solves = 0

    def solve(self, X: RigidTransform, seed: np.ndarray, tight: bool = False) -> np.ndarray | None:
        """Joints, shape (6,), putting the TCP at ``X`` (world) near ``seed`` (6,), or None;
        ``tight``: within the contact zone's tolerances rather than the path's."""
        plant, prog, q, tolerance = self.kinematics.plant, self._ik.prog(), self._ik.q(), self.parameters
        p = np.asarray(X.translation(), float)
        position = tolerance.contact_position_tolerance if tight else tolerance.position_tolerance
        self._position.evaluator().set_bounds(p - position, p + position)  # type: ignore[attr-defined]  # pydrake's stub declares set_bounds on Constraint's subclasses only
        # Removed and added again, the orientation constraint stays after the position's,
        # as in a program made afresh (SNOPT sees the constraints in that order).
        prog.RemoveConstraint(self._orientation)
        self._orientation = prog.AddConstraint(
            OrientationConstraint(plant, self.kinematics.tcp, RotationMatrix(), plant.world_frame(), X.rotation(),
                                  tolerance.target_angle_tolerance if tight else tolerance.angle_tolerance,
                                  self._context), q)
        closed_form = self._closed_form(X, seed)
        if closed_form is not None and prog.CheckSatisfied(prog.GetAllConstraints(), closed_form, 1e-9):  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
            self.closed_form_solves += 1
            return closed_form
        prog.RemoveCost(self._cost)  # type: ignore[arg-type]  # pydrake's stub: a Binding[QuadraticCost] is a Binding[Cost]
        self._cost = prog.AddQuadraticErrorCost(np.eye(6), seed, q)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        self.numerical_solves += 1
        result = self._solver.Solve(prog, seed, None)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        return np.asarray(result.GetSolution(q), float) if result.is_success() else None

    def every_solution(self, X: RigidTransform) -> np.ndarray:
        """The UR10's closed-form joint solutions of the TCP pose ``X`` (world) within the
        joint limits, shape (k, 6): one per branch (up to eight); none (shape (0, 6)) for
        an arm the closed form does not describe."""
        solutions = self.branch_solutions(X)
        return solutions[~np.isnan(solutions[:, 0])]

    def branch_solutions(self, X: RigidTransform) -> np.ndarray:
        """The UR10's closed-form joint solution of the TCP pose ``X`` (world) on each of
        its eight branches (:func:`workcell.closed_form_ik.branch_solutions`'s rows),
        shape (8, 6): NaN where a branch does not reach it within the joint limits, and
        every row for an arm the closed form does not describe."""
        if self._flange is None:
            return np.full((8, 6), np.nan)
        X_base_inv, X_tcp_flange = self._flange
        solutions = branch_solutions((X_base_inv @ X @ X_tcp_flange).GetAsMatrix4())
        with np.errstate(invalid="ignore"):
            inside = np.all((solutions >= self.kinematics.lower) & (solutions <= self.kinematics.upper), axis=1)
        solutions[~inside] = np.nan
        return solutions

    def _closed_form(self, X: RigidTransform, seed: np.ndarray) -> np.ndarray | None:
        """The closed-form solution (6,) of the TCP pose ``X`` nearest to ``seed``, or None,
        also where it lies within :data:`LIMIT_MARGIN_RAD` of a joint limit.

        Nearer a limit, SNOPT solves instead: pulled towards the previous waypoint, it
        stops where the orientation tolerance first allows, which leaves the spline
        through the waypoints room to swing (an exact solution a fraction of a milliradian
        inside wrist 3's limit of two turns lets the spline through it swing past the
        limit)."""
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


def _bridged(solver: PoseSolver, path, *, previous: int, step: int, seed, depth: int = 4):
    """The joints at ``step`` reached from ``seed`` (the joints at ``previous``) through
    the path steps halfway, recursively, or None.

    From a seed a few centimetres away the solver now and then lands on the other wrist
    branch (wrist 2 flipped from -pi/2 to pi/2, say, for a 3 cm lift off a grasp); from
    a seed nearer it stays on the seed's branch."""
    parameters = solver.parameters
    if depth == 0 or step - previous < 2:
        return None
    middle = (previous + step) // 2
    q_middle = solver.solve(pose_from_row(path[middle, 1:]), seed)
    if q_middle is None or np.abs(q_middle - seed).max() > parameters.max_joint_step:
        q_middle = _bridged(solver, path, previous=previous, step=middle, seed=seed, depth=depth - 1)
        if q_middle is None:
            return None
    q = solver.solve(pose_from_row(path[step, 1:]), q_middle)
    if q is None or np.abs(q - q_middle).max() > parameters.max_joint_step:
        return _bridged(solver, path, previous=middle, step=step, seed=q_middle, depth=depth - 1)
    return q


def densified(path: np.ndarray, steps: np.ndarray, *, qs: np.ndarray, solver: PoseSolver, contact: np.ndarray,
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


def joint_waypoints(path: np.ndarray, steps: np.ndarray, solver: PoseSolver, q_start,
                    contact: np.ndarray) -> np.ndarray:
    """Joints at the waypoint ``steps``, shape (n_waypoints, 6), each solution seeded with
    (and pulled towards) the one before; a jump bridged through the path steps halfway.
    In the ``contact`` steps (mask, shape (n_steps,): near the grasp and the release),
    refined from there to within the contact zone's tolerances."""
    kinematics, parameters = solver.kinematics, solver.parameters
    seed = np.asarray(q_start, dtype=float)
    qs: list[np.ndarray] = []  # each shape (6,)
    for step in steps:
        X = pose_from_row(path[step, 1:])
        q = solver.solve(X, seed)
        if qs and (q is None or np.abs(q - seed).max() > parameters.max_joint_step):
            bridged = _bridged(solver, path, previous=int(steps[len(qs) - 1]), step=int(step), seed=seed)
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
