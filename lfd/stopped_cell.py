"""A simulated cell that a stop left, kept as it is, and its way back to rest.

When the collaborator stops the robot (Stop pressed during a subtask, or a go-ahead
refused between two), :meth:`lfd.online.OnlinePhase.execute` keeps the cell: its
simulator, the parts where they lie, the fastened ones welded, a part still on its cup.
From there (:class:`StoppedCell`):

- :func:`come_back`: an arm stopped during its subtask comes back to rest along the
  verified motion it was making (:func:`verify.way_back.way_back`): a part it holds is
  put back where it was taken; one it had just placed is left there and the arm retreats
  as planned;
- then the subtasks not done can be planned again from here (the scene as perceived,
  the parts already fastened at their goals, the part put back where it lies) and
  executed on in the same cell (:meth:`lfd.online.OnlinePhase.execute` with
  ``carry_on``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from lfd.execution_watch import TimelineSegment
from lfd.regrasp import subtask_of
from verify.plan import ScenePlan
from verify.way_back import WayBack, way_back
from workcell.execution import Executor, FasteningError, JointPlan, SuctionEvent

__all__ = ["StoppedCell", "WayBackOutcome", "come_back", "SETTLE_S"]

SETTLE_S = 0.5  # s the parts are given to settle once the arm is back at rest


@dataclass(kw_only=True)
class StoppedCell:
    """The cell as a stop left it.

    Attributes
    ----------
    executor : workcell.execution.Executor
        Its simulator, at the moment it stopped.
    plan : verify.plan.ScenePlan
        The plan it was running.
    subtask : str or None
        The subtask it stopped during; None: between subtasks, both arms at rest and no
        cup holding a part (or back at rest since).
    stopped_at : float
        s into that subtask's trajectory.
    poses_before : dict of str -> RigidTransform
        The parts' bodies where that subtask found them (the simulator's truth), by body.
    done : list of str
        The subtasks whose parts were placed (fastened or not), in order.
    fastened : dict of str -> array, shape (3,)
        The parts the human fastened (by the plan's names, in order): where each lies.
    way : WayBack or None
        The way back, once :meth:`way_back` worked it out (the page's offer, the
        timeline and :func:`come_back` all read it).
    stranded : bool
        A stop halted the way back too: the arm is neither where it stopped nor at rest,
        and no way back from there was verified.
    """

    executor: Executor
    plan: ScenePlan
    subtask: str | None
    stopped_at: float
    poses_before: dict
    done: list = field(default_factory=list)
    fastened: dict = field(default_factory=dict)
    way: WayBack | None = None
    stranded: bool = False

    @property
    def at_rest(self) -> bool:
        """Both arms at rest and nothing on a cup: the rest of the order may be planned."""
        return self.subtask is None

    @property
    def regrasps_not_done(self) -> list[str]:
        """The subtasks not done whose plan sets their part down on the table for a
        regrasp: the part may lie there now, where no picture of the scene shows it."""
        not_done = set(self.not_done)
        return [subtask_of(s.key) for s in self.plan.subtasks if s.set_down and subtask_of(s.key) in not_done]

    @property
    def not_done(self) -> list[str]:
        """The subtasks not done, in order (a regrasp's set-down is part of its subtask)."""
        return [s.key for s in self.plan.subtasks if not s.set_down and s.key not in self.done]

    def planned(self):
        """The stopped subtask's verify.plan.PlannedSubtask."""
        return next(s for s in self.plan.subtasks if s.key == self.subtask)

    def way_back(self) -> WayBack:
        """The stopped arm's way back to rest (:func:`verify.way_back.way_back`), worked
        out once."""
        if self.way is None:
            planned = self.planned()
            assert self.plan.scene is not None and planned.trajectory is not None  # an executed plan has both
            plant = self.plan.scene.kinematics[planned.arm].plant
            self.way = way_back(planned.trajectory, self.stopped_at,
                                v_limit=np.asarray(plant.GetVelocityUpperLimits(), float),
                                a_limit=np.asarray(plant.GetAccelerationUpperLimits(), float))
        return self.way


@dataclass(frozen=True, kw_only=True)
class WayBackOutcome:
    """What the way back did.

    Attributes
    ----------
    kind : verify.way_back.WayBackKind
    subtask, arm, part : str
    completed : bool
        False when a stop halted it on the way.
    put_back_mm, put_back_deg : float or None
        With ``kind`` "put back": how far from where it was taken the part lies now.
    collisions : list of (time s, body, body)
        Contacts on the way that it did not intend.
    fastened : str or None
        With ``kind`` "retreat": "" when the human fastened the placed part, else why not.
    """

    kind: str
    subtask: str
    arm: str
    part: str
    completed: bool
    put_back_mm: float | None
    put_back_deg: float | None
    collisions: list
    fastened: str | None = None

    def line(self) -> str:
        """What the page and the terminal say of it."""
        if not self.completed:
            return f"the {self.arm} arm's way back from {self.subtask} was stopped on the way"
        if self.kind == "put back":
            return (f"{self.part} is put back where the {self.arm} arm took it ({self.put_back_mm:.1f} mm and "
                    f"{self.put_back_deg:.1f} deg from there); the arm is back at rest")
        if self.kind == "retreat":
            fastening = "fastened to the base" if self.fastened == "" else f"not fastened: {self.fastened}"
            return f"{self.part} stays where it was placed ({fastening}); the {self.arm} arm retreated to rest as planned"
        return f"the {self.arm} arm went back along its approach to rest; it holds nothing"


def come_back(cell: StoppedCell, *, halt, realtime_rate: float, on_advance=None) -> WayBackOutcome:
    """The stopped arm back to rest along its way back (:meth:`StoppedCell.way_back`),
    in the kept simulator from where it stands; ``halt`` may stop it again.

    The cup lets go where the way says (at the grasp, putting the part back), and the
    parts are given ``SETTLE_S`` to settle. ``cell.subtask`` is None afterwards when it
    completed."""
    if cell.subtask is None:
        raise RuntimeError("come_back: the cell stopped between subtasks; both arms are at rest already")
    executor = cell.executor
    planned = cell.planned()
    way = cell.way_back()
    now = executor.time
    trajectory = way.starting_at(now)
    suction = [] if way.release_time is None else [SuctionEvent(now + way.release_time, planned.arm, False)]
    executor.halt, executor.realtime_rate, executor.on_advance = halt, realtime_rate, on_advance
    contacts_before = len(executor.contacts)
    executor.continue_with(JointPlan(trajectories={planned.arm: trajectory}, suction=suction))
    completed = executor.advance_to(now + way.end_time + SETTLE_S)
    executor.show_now()
    body = executor.station.body_of(planned.pick)  # the body perceived as the part
    # The cup may touch the part it puts back, as a subtask's cup its part, and the one it
    # placed as it retreats.
    handled = {"put back": [(body, now, now + way.end_time)], "retreat": [(body, now, now)]}.get(way.kind, [])
    new_contacts = executor.contacts[contacts_before:]
    collisions = [c for c in executor.unintended_contacts(handled) if c in new_contacts]
    put_back_mm = put_back_deg = None
    if way.kind == "put back":
        station = executor.station
        X_now = station.part_pose(executor.context, body)
        X_then: RigidTransform = cell.poses_before[body]
        put_back_mm = 1000 * float(np.linalg.norm(np.asarray(X_now.translation()) - np.asarray(X_then.translation())))
        put_back_deg = math.degrees((X_then.rotation().inverse() @ X_now.rotation()).ToAngleAxis().angle())
    fastened = None
    cell.stranded = not completed
    if completed:
        # The part was placed: the human fastens it, as after any subtask; one set down for
        # a regrasp waits on the table, its subtask not done.
        if way.kind == "retreat" and not planned.set_down:
            try:
                executor.fasten(body)
                fastened = ""
                cell.fastened[planned.pick] = executor.station.part_pose(executor.context, body).translation()
            except FasteningError as err:
                fastened = str(err)
            executor.show_now()
            cell.done.append(planned.key)
        cell.subtask = None
    return WayBackOutcome(kind=way.kind, subtask=planned.key, arm=planned.arm, part=planned.pick, completed=completed,
                          put_back_mm=put_back_mm, put_back_deg=put_back_deg, collisions=collisions, fastened=fastened)


def way_back_timeline(cell: StoppedCell) -> list[TimelineSegment]:
    """The way back as the live view's timeline: one segment, in the executor's time."""
    planned = cell.planned()
    way = cell.way_back()
    now = cell.executor.time
    return [TimelineSegment(planned.key, "way back", now, now + way.end_time + SETTLE_S, planned.arm, planned.pick)]
