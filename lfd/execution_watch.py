"""What a live view of an execution is told while the simulator runs it.

:func:`lfd.online.OnlinePhase.execute` takes a ``watch`` (an :class:`ExecutionWatch`):
once, the plan's timeline (each subtask's actions and the human's fastening between them,
in simulated time); while the arms move, the simulated time and where the parts are; and
after each subtask, once the 3-D view shows it, where every part lies then (the fastened
part at its goal). The station's page is such a watch (:mod:`lfd.station.live`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

__all__ = ["ExecutionWatch", "PartPlace", "TimelineSegment", "execution_timeline", "part_places", "cup_places",
           "ACTIONS", "FASTENING"]

HALF_DWELL = 0.15  # s: the hold at a grasp or release around the suction switch, as the preview marks it
ACTIONS = ("approach", "grasp", "carry", "release", "retreat")
FASTENING = "fastening"  # the action between two subtasks: the human screws the placed part on


@dataclass(frozen=True)
class PartPlace:
    """Where a part lies in the world frame: its centre (m) and its turn about z (deg)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_deg: float


@dataclass(frozen=True)
class TimelineSegment:
    """One action of the execution, from ``start_s`` to ``end_s`` simulated seconds.

    ``action`` is one of :data:`ACTIONS` (``subtask``'s arm moving its ``part``) or
    :data:`FASTENING` (after ``subtask``, the human fastening ``part``)."""

    subtask: str
    action: str
    start_s: float
    end_s: float
    arm: str
    part: str


class ExecutionWatch(Protocol):
    """A live view of an execution (every method is called in the simulating thread)."""

    def started(self, timeline: list[TimelineSegment]) -> None:
        """The simulator is built, its first state shown; ``timeline`` is the whole plan's."""

    def advanced(self, simulated_s: float, places: dict[str, PartPlace]) -> None:
        """The simulation reached ``simulated_s`` (called some 30 times a wall second)."""

    def settled(self, subtask: str, places: dict[str, PartPlace], cups: dict[str, PartPlace]) -> None:
        """``subtask`` is done and its part fastened (or not), the view shows it: every
        part's place and each arm's cup now, before the collaborator is asked to go on."""

    def halted(self, subtask: str, places: dict[str, PartPlace], cups: dict[str, PartPlace],
               held: dict[str, str | None]) -> None:
        """A protective stop halted the cell during ``subtask``, the view shows it: the
        parts, the cups (``held``: arm -> the part its cup holds, or None; parts by what
        they were perceived as)."""


def execution_timeline(plan, boundaries: list) -> list[TimelineSegment]:
    """Each subtask's actions and the fastening after it (none after a regrasp's set-down),
    in simulated time.

    ``plan`` is a verified ``verify.plan.ScenePlan`` and ``boundaries`` its
    ``execution_plan``'s (key, pick, t0 s, t1 s) per subtask."""
    out: list[TimelineSegment] = []
    for k, ((key, pick, t0, t1), s) in enumerate(zip(boundaries, plan.subtasks)):
        grasp, release = t0 + s.trajectory.grasp_time, t0 + s.trajectory.release_time
        marks = [t0, grasp - HALF_DWELL, grasp + HALF_DWELL, release - HALF_DWELL, release + HALF_DWELL, t1]
        out += [TimelineSegment(key, action, float(a), float(b), s.arm, pick)
                for action, a, b in zip(ACTIONS, marks, marks[1:])]
        following = boundaries[k + 1][2] if k + 1 < len(boundaries) else t1 + 0.3
        if s.set_down:  # set down for a regrasp: nobody fastens it; the arm waits, retreated
            out[-1] = replace(out[-1], end_s=float(following))
        else:
            out.append(TimelineSegment(key, FASTENING, float(t1), float(following), s.arm, pick))
    return out


def _place_of(X) -> PartPlace:
    """A pose's (RigidTransform) place: its origin and its turn about z."""
    R = X.rotation().matrix()
    x, y, z = (float(v) for v in X.translation())
    return PartPlace(x, y, z, math.degrees(float(np.arctan2(R[1, 0], R[0, 0]))))


def part_places(station, context) -> dict[str, PartPlace]:
    """Every part's :class:`PartPlace` in ``station`` (a ``workcell.station.Station``) now,
    by the part each body was perceived as (``Station.identity``)."""
    return {station.identity[name]: _place_of(station.part_pose(context, name)) for name in station.part_bodies}


def cup_places(station, context) -> dict[str, PartPlace]:
    """Each arm's cup (its TCP) in ``station`` now, by arm name."""
    return {arm: _place_of(station.tcp_pose(context, arm)) for arm in station.arms}
