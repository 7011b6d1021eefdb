"""Where a part can be set down for a regrasp (:func:`set_down_spots`).

Beside tall tools, an arm may reach a part's grasp only on some of its eight branches
(pan, wrist 2 and elbow each on one of two solutions) and where the part goes only on
others: no single motion does the subtask, and while it holds the part the arm cannot
change branch (through a wrist or shoulder singularity the cup would tilt the part or
leave its reach). A regrasp splits the subtask: the arm sets the part down on a clear
spot of the table, and picks it up again there, on a branch (or with the other arm)
that reaches the goal.

A spot is offered when, for the arm that sets the part down, a branch clear at the grasp
is clear at the spot too, and for the arm that picks it up again, a branch clear at the
spot is clear at the release: each "clear" the arm's configuration touching nothing
there and 3 and 8 cm above (its straight approach), as verification tests it
(:class:`verify.arm_space.ArmSpace` with no margin). The motions between are left to
planning and verification, like every other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from verify.arm_space import ArmSpace, Phase
from verify.collision import OBSTACLE_PADDING, CellChecker
from verify.path_ik import PoseSolver
from verify.plan import ScenePlan, poses_before
from verify.trajectory import TrajectoryParameters
from workcell.arm_poses import REST
from workcell.assembly import ARMS
from workcell.objects import footprint_corners
from workcell.polygons import footprints_gap
from workcell.poses import pose_from_row

__all__ = ["SetDownSpot", "SetDownParameters", "set_down_spots", "clear_branches"]


@dataclass(frozen=True)
class SetDownSpot:
    """A spot of the table to set a part down on and pick it up again from.

    Attributes
    ----------
    xy : tuple of 2 floats
        m, world: where the part's centre is set down (its yaw kept).
    arms : tuple of 2 str
        The arm that sets it down, the arm that picks it up again.
    branches : tuple of 2 tuples of int
        The branch rows (:meth:`verify.path_ik.PoseSolver.branch_solutions`) on which
        each of them is clear both at the spot and at its own end (the grasp, the release).
    travel : float
        m: from the part to the spot and on to where it goes, in the plane.
    """

    xy: tuple[float, float]
    arms: tuple[str, str]
    branches: tuple[tuple[int, ...], tuple[int, ...]]
    travel: float


@dataclass(frozen=True)
class SetDownParameters:
    """spacing : m between the spots tried (a grid over the table); tool_gap : m the part's
    footprint keeps from a tool's (grown as verification grows it); part_gap : m from
    another part's; goal_gap : m from the base's footprint, beyond the longest part (the
    goals of the parts still to come lie around it); edge : m from the table's edge;
    rises : m above each end at which the arm must be clear too (its straight approach);
    most : the spots returned, at most."""

    spacing: float = 0.04
    tool_gap: float = 0.06
    part_gap: float = 0.03
    goal_gap: float = 0.05
    edge: float = 0.03
    rises: tuple[float, ...] = (0.0, 0.03, 0.08)
    most: int = 3


def clear_branches(space: ArmSpace, solver: PoseSolver, X: RigidTransform, phase: Phase,
                   rises: tuple[float, ...]) -> frozenset[int]:
    """The branch rows on which the arm's configuration at the TCP pose ``X``, and at
    ``X`` raised by each of ``rises`` (m), touches nothing in ``phase``."""
    clear: set[int] | None = None
    for rise in rises:
        raised = RigidTransform(X.rotation(), np.asarray(X.translation(), float) + np.array([0.0, 0.0, rise]))
        solutions = solver.branch_solutions(raised)
        here = {row for row, q in enumerate(solutions)
                if not np.isnan(q[0]) and space.nearest_blocking(q, phase, margin=0.0, tool_margin=0.0) is None}
        clear = here if clear is None else clear & here
        if not clear:
            return frozenset()
    return frozenset(clear or ())


def set_down_spots(plan: ScenePlan, key: str, *, arms: tuple[str, str],
                   parameters: SetDownParameters | None = None) -> list[SetDownSpot]:
    """The spots (nearest travel first, at most ``parameters.most``) where subtask ``key``
    of ``plan`` (planned, its arm's links refused) can set its part down with
    ``arms[0]`` and pick it up again with ``arms[1]`` (see the module); none when the
    first cannot reach the grasp clear on any branch, or the second the release."""
    parameters = parameters or SetDownParameters()
    assert plan.scene is not None  # a plan made by plan_scene
    scene = plan.scene
    k = plan.order.index(key)
    motion, planned = scene.motions[k], plan.subtasks[k]
    if planned.trajectory is None:
        return []
    trajectories = {s.key: s.trajectory if s.trajectory is not None else (s.error or "no trajectory")
                    for s in plan.subtasks}
    table_z = scene.scenario.table.top_z
    poses, X_TP = poses_before(scene.motions, trajectories, k, parts=scene.parts, kinematics=scene.kinematics,
                               table_z=table_z)
    X_grasp = pose_from_row(motion.path[motion.ee_on, 1:])
    X_release = pose_from_row(motion.path[motion.ee_off, 1:])
    part = scene.parts[motion.pick]
    cell = CellChecker.build(scene.scenario, scene.parts, scene.obstacles)
    parameters_ik = TrajectoryParameters()

    def space(arm: str, part_poses: dict) -> ArmSpace:
        return ArmSpace(cell, arm, other_q={a: REST[a] for a in ARMS if a != arm}, part_poses=part_poses,
                        pick=motion.pick, X_TP=X_TP, held_size=part.size, placed=poses[motion.pick], margin=0.0)

    setting, picking = arms
    solvers = {arm: PoseSolver(scene.kinematics[arm], parameters_ik) for arm in set(arms)}
    setting_space = space(setting, poses)  # the part on the table before the grasp, held after it
    at_grasp = clear_branches(setting_space, solvers[setting], X_grasp, "before", parameters.rises)
    at_release = clear_branches(space(picking, poses), solvers[picking], X_release, "held", parameters.rises)
    if not at_grasp or not at_release:
        cell.release()
        return []
    found = []
    for xy, travel in _candidates(plan, k, poses, parameters):
        X_part = RigidTransform(poses[motion.pick].rotation(),
                                np.array([xy[0], xy[1], table_z + part.size[2] / 2], float))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        X_tcp = X_part @ X_TP.inverse()
        setting_clear = at_grasp & clear_branches(setting_space, solvers[setting], X_tcp, "held", parameters.rises)
        if not setting_clear:
            continue
        picking_space = space(picking, {**poses, motion.pick: X_part})
        picking_clear = at_release & clear_branches(picking_space, solvers[picking], X_tcp, "before",
                                                    parameters.rises)
        if picking_clear:
            found.append(SetDownSpot((float(xy[0]), float(xy[1])), arms,
                                     (tuple(sorted(setting_clear)), tuple(sorted(picking_clear))), travel))
            if len(found) == parameters.most:
                break
    cell.release()
    return found


def _candidates(plan: ScenePlan, k: int, poses: dict, parameters: SetDownParameters):
    """(xy (2,), travel m) of the grid's spots a part of subtask ``k`` may be set down on
    (clear of tools, parts, the base and the table's edge by the parameters' gaps), the
    nearest travel first."""
    assert plan.scene is not None
    scene = plan.scene
    motion = scene.motions[k]
    part = scene.parts[motion.pick]
    table = scene.scenario.table
    base = scene.scenario.assembly.base
    half = float(np.hypot(part.size[0], part.size[1])) / 2
    lo = np.asarray(table.center_xy) - np.asarray(table.size_xy) / 2 + half + parameters.edge
    hi = np.asarray(table.center_xy) + np.asarray(table.size_xy) / 2 - half - parameters.edge
    xs = np.arange(lo[0], hi[0] + 1e-9, parameters.spacing)
    ys = np.arange(lo[1], hi[1] + 1e-9, parameters.spacing)
    yaw_deg = math.degrees(_yaw(poses[motion.pick]))
    tools = [[footprint_corners(o.position[:2], math.degrees(o.yaw), np.asarray(o.size) + 2 * OBSTACLE_PADDING)]
             for o in scene.obstacles]
    others = [[footprint_corners(X.translation()[:2], math.degrees(_yaw(X)), scene.parts[name].size)]
              for name, X in poses.items() if name != motion.pick]
    longest = max(float(max(p.size[0], p.size[1])) for p in scene.parts.values())
    base_pose = poses.get(base)
    base_outline = None if base_pose is None else \
        [footprint_corners(base_pose.translation()[:2], math.degrees(_yaw(base_pose)), scene.parts[base].size)]
    start = poses[motion.pick].translation()[:2]
    goal = pose_from_row(motion.path[motion.ee_off, 1:]).translation()[:2]
    spots = []
    for x in xs:
        for y in ys:
            xy = np.array([x, y])
            if np.linalg.norm(xy - start) < 2 * half + parameters.part_gap:
                continue  # where it is already: the same branches
            outline = [footprint_corners(xy, yaw_deg, part.size)]
            if any(footprints_gap(outline, t) < parameters.tool_gap for t in tools):
                continue
            if any(footprints_gap(outline, o) < parameters.part_gap for o in others):
                continue
            if base_outline is not None and footprints_gap(outline, base_outline) < longest + parameters.goal_gap:
                continue
            spots.append((xy, float(np.linalg.norm(xy - start) + np.linalg.norm(goal - xy))))
    spots.sort(key=lambda s: s[1])
    return spots


def _yaw(X: RigidTransform) -> float:
    R = X.rotation().matrix()
    return float(math.atan2(R[1, 0], R[0, 0]))

