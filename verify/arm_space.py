"""The cell at one moment of a subtask as a test of the moving arm's configurations
(:class:`ArmSpace`): the whole-arm step (:mod:`verify.whole_arm`) asks it which
configurations bring the arm too near something.

The scene is verification's (:mod:`verify.verification`): the other arm at rest, the
parts where the earlier subtasks left them, the pick part on the table before the grasp,
a shape of the gripper while it is held (its free body parked), at its release pose
after. Obstacles are grown as the checker grows them (:data:`verify.collision.OBSTACLE_PADDING`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydrake.math import RigidTransform

from verify.collision import CellChecker, park
from workcell.poses import FloatVector

__all__ = ["ARM_LINKS", "ArmSpace", "Phase", "Nearness", "phase_of_step"]

# The links of a UR10 arm (the gripper and a held part are kept clear by the adaptation).
ARM_LINKS = ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")

# The links whose place the arm's branch sets. Wrist 3, the gripper on it and a held part
# turn about the tool's axis: the path's poses put them where they are on every branch.
_BRANCH_LINKS = ARM_LINKS[:-1]

# Where in the subtask a configuration is: before the grasp, holding the part, after the release.
Phase = Literal["before", "held", "after"]

# What the gripper and a held part are kept from by the step (the table and the parts
# they approach by design are the adaptation's): body kinds of CellChecker.body_kinds.
_KEPT_FROM = ("obstacle", "torso", "left", "right")


def phase_of_step(step: int, ee_on: int, ee_off: int) -> Phase:
    """The phase of path step ``step`` of a subtask that grasps at ``ee_on`` and releases at ``ee_off``."""
    return "before" if step < ee_on else "held" if step < ee_off else "after"


@dataclass(frozen=True)
class Nearness:
    """A pair nearer than the margin: the distance (m), the robot body, the other body."""

    distance: float
    robot_body: str
    other_body: str


class ArmSpace:
    """The moving arm's configurations tested against the cell of one subtask.

    Parameters
    ----------
    cell : CellChecker
        The scene's checker.
    arm : str
        The moving arm.
    other_q : dict of arm -> array, shape (6,)
        The arms that hold still.
    part_poses : dict of name -> RigidTransform
        Where the parts are when the subtask starts.
    pick : str
        The part the subtask moves.
    X_TP : RigidTransform
        The pick part in the TCP frame while held.
    held_size : array, shape (3,)
    placed : RigidTransform
        Where the part stands after the release.
    margin : float
        m: what an arm link keeps from anything, and the gripper and the held part from an
        obstacle, the torso or the other arm.
    """

    def __init__(self, cell: CellChecker, arm: str, *, other_q: Mapping[str, NDArray[np.float64]],
                 part_poses: Mapping[str, RigidTransform], pick: str, X_TP: RigidTransform, held_size: FloatVector,
                 placed: RigidTransform, margin: float):
        self.cell, self.arm, self.margin = cell, arm, margin
        self.pick, self.X_TP, self.held_size = pick, X_TP, held_size
        poses = dict(part_poses)
        self._bases: dict[Phase, NDArray[np.float64]] = {
            "before": cell.configuration(dict(other_q), poses),
            "held": cell.configuration(dict(other_q), {**poses, pick: park()}),
            "after": cell.configuration(dict(other_q), {**poses, pick: placed})}
        self._holding: bool | None = None
        kinds = cell.body_kinds()
        names = cell.body_names
        bodies = cell.arm_bodies[arm]
        self._link = np.array([names[b] in _BRANCH_LINKS for b in bodies])
        self._kept = np.array([kinds[i] in _KEPT_FROM and kinds[i] != arm for i in range(len(names))])
        self.queries = 0

    def nearest_blocking(self, q: NDArray[np.float64], phase: Phase, *, everything: bool = False,
                         margin: float | None = None, tool_margin: float | None = None) -> Nearness | None:
        """The nearest pair too near at arm joints ``q`` (6,) in ``phase``: an arm link up
        to wrist 2 within the margin (or ``margin``, m) of anything, the tool (wrist 3, the
        gripper, the held part) within it (or ``tool_margin``) of an obstacle, the torso or the other arm (with
        ``everything``, of anything: away from the grasp and the release, where a new
        motion goes), or any of the arm's bodies touching another of them; None when
        there is none.

        ``tool_margin`` 0 tests the tool as verification does (touching), for the path's
        own poses: the adaptation sets where the tool goes, as near a tool beside the
        target as its straight approach needs."""
        holding = phase == "held"
        if holding != self._holding:
            self.cell.release()
            if holding:
                self.cell.hold(self.arm, self.pick, self.X_TP, self.held_size)
            self._holding = holding
        self.queries += 1
        clearance = self.cell.clearance(self.cell.configuration({self.arm: q}, base=self._bases[phase]), (), self.arm)
        names, bodies = self.cell.body_names, clearance.bodies
        d, body, other = clearance.across_distance, clearance.across_body, clearance.across_other
        link_margin = self.margin if margin is None else margin
        tool = ~self._link[body] & (everything | self._kept[other])
        blocking = (self._link[body] & (d < link_margin)) | \
            (tool & (d < (link_margin if tool_margin is None else tool_margin)))
        if blocking.any():
            k = int(np.flatnonzero(blocking)[np.argmin(d[blocking])])
            return Nearness(float(d[k]), names[bodies[body[k]]], names[other[k]])
        if clearance.own.min() <= 0.0:
            i, j = np.unravel_index(int(np.argmin(clearance.own)), clearance.own.shape)
            return Nearness(float(clearance.own[i, j]), names[bodies[i]], names[bodies[j]])
        return None

    def free(self, phase: Phase, *, everything: bool = False, margin: float | None = None,
             tool_margin: float | None = None) -> Callable[[NDArray[np.float64]], bool]:
        """The test ``free(q)`` of ``phase``: no pair too near (:meth:`nearest_blocking`)."""
        return lambda q: self.nearest_blocking(q, phase, everything=everything, margin=margin,
                                               tool_margin=tool_margin) is None

    def done(self) -> None:
        """Take a held part's shape off the gripper (the checker is verification's too)."""
        self.cell.release()
        self._holding = None
