"""A subtask's clearance sorted by what the moving arm passes.

Setting a part down millimetres from its base is the point of the motion; passing a tool
by millimetres is not. So one headline number mixes the two, and it is nearly always the
held part over its base at the release. Here the moving arm's pairs (its links, its
gripper and the part it holds, against everything not of the arm) are sorted into:

- **in transit**: the obstacles, the other arm, the torso, and the table and the parts
  away from the grasp and the release;
- **the approach at the grasp** and **at the release**: the table and the parts while the
  TCP is within ``approach_zone`` of where it grasps (before the release) or releases
  (after the grasp).

Each group keeps its smallest distance over the samples verification checked and the
margin verification required of it. Nothing here decides a verdict: the checks of
:mod:`verify.verification` hold every pair to the same margin; this says which pair is
which.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from verify.collision import CellChecker, Contact

__all__ = ["GroupClearance", "ClearanceGroups", "group_clearances", "TRANSIT_GROUPS", "APPROACH_GROUPS"]

TRANSIT_GROUPS = ("obstacles", "other arm", "torso", "table", "parts")
APPROACH_GROUPS = ("grasp", "release")
_GROUP_OF_KIND = {"obstacle": 0, "torso": 2, "table": 3, "part": 4, "world": 3}  # the arms: "other arm"


@dataclass(frozen=True)
class GroupClearance:
    """The smallest clearance of one group of pairs over a subtask's motion.

    Attributes
    ----------
    group : str
        One of :data:`TRANSIT_GROUPS` or :data:`APPROACH_GROUPS`.
    closest : Contact or None
        The nearest pair (robot body, other body, when, distance m); None when nothing of
        the group came within the checker's influence distance.
    required_m : float
        The clearance verification requires of these pairs (m).
    measured_to : str
        What the distance is measured to, in words.
    """

    group: str
    closest: Contact | None
    required_m: float
    measured_to: str

    def to_dict(self) -> dict[str, Any]:
        c = self.closest
        return {"distance_m": None if c is None else c.distance, "required_m": self.required_m,
                "robot_body": None if c is None else c.robot_body, "other_body": None if c is None else c.other_body,
                "time_s": None if c is None else c.time, "measured_to": self.measured_to}

    def describe(self, influence_m: float) -> str:
        """One line: the distance in mm with its required margin beside it, the pair and when."""
        required = f"required > {1000 * self.required_m:g} mm"
        if self.closest is None:
            return f"> {1000 * influence_m:g} mm ({required}): nothing nearer"
        c = self.closest
        return f"{1000 * c.distance:.1f} mm ({required}): {c.robot_body} / {c.other_body} at {c.time:.2f} s"

    @staticmethod
    def from_dict(group: str, data: dict[str, Any]) -> "GroupClearance":
        closest = None if data.get("distance_m") is None else Contact(
            float(data["time_s"]), float(data["distance_m"]), str(data["robot_body"]), str(data["other_body"]))
        return GroupClearance(group, closest, float(data["required_m"]), str(data.get("measured_to", "")))


@dataclass(frozen=True)
class ClearanceGroups:
    """A subtask's clearance in transit and at the approaches (:func:`group_clearances`).

    Attributes
    ----------
    transit : dict of group -> GroupClearance
        :data:`TRANSIT_GROUPS`, in that order.
    approach : dict of group -> GroupClearance
        ``grasp`` and ``release``.
    approach_zone_m : float
        How near the grasp or the release (the TCP, m) the table and the parts count as approached.
    influence_m : float
        The distance beyond which the checker measures nothing (m): a group with no
        ``closest`` kept at least that.
    """

    transit: dict[str, GroupClearance]
    approach: dict[str, GroupClearance]
    approach_zone_m: float
    influence_m: float

    def smallest_transit(self) -> GroupClearance:
        """The transit group that came nearest (the first when none came within the influence distance)."""
        groups = list(self.transit.values())
        return min(groups, key=lambda g: self.influence_m if g.closest is None else g.closest.distance)

    def to_dict(self) -> dict[str, Any]:
        return {"transit": {name: g.to_dict() for name, g in self.transit.items()},
                "approach": {name: g.to_dict() for name, g in self.approach.items()},
                "approach_zone_m": self.approach_zone_m, "influence_m": self.influence_m}

    @staticmethod
    def from_dict(data: dict[str, Any] | None) -> "ClearanceGroups | None":
        """The groups of a subtask's ``clearance`` in verification.json; None for a file
        written before they were recorded (``lfd-verification 2``), which has the headline only."""
        if not isinstance(data, dict):
            return None
        return ClearanceGroups({k: GroupClearance.from_dict(k, v) for k, v in data["transit"].items()},
                               {k: GroupClearance.from_dict(k, v) for k, v in data["approach"].items()},
                               float(data["approach_zone_m"]), float(data["influence_m"]))


def group_clearances(seen: list, tcp: list, *, cell: CellChecker, arm: str, pick: str, grasp_time: float,
                     release_time: float, grasp_point, release_point, approach_zone: float,
                     required: float, contact_zone: float) -> ClearanceGroups:
    """Sort the moving arm's pairs of every checked sample into the groups.

    Parameters
    ----------
    seen : list of (t, (ArmClearance, joints))
        The samples verification checked, in time.
    tcp : list of array, shape (3,)
        The TCP's position (m) at each of them.
    grasp_point, release_point : array, shape (3,)
        The TCP's position at the grasp and the release.
    approach_zone : float
        m, see :class:`ClearanceGroups`.
    required : float
        The clearance verification requires (m, ``VerificationParameters.min_clearance``).
    contact_zone : float
        m around the grasp and the release where the expected contacts are exempt.
    """
    kinds = cell.body_kinds()
    code = np.array([1 if kind in ("left", "right") else _GROUP_OF_KIND.get(kind, 3) for kind in kinds])
    approachable = np.array([kind in ("part", "table", "world") for kind in kinds])
    gripper = {int(b.index()) for b in cell.gripper_bodies[arm]}
    n_transit = len(TRANSIT_GROUPS)
    best: list[tuple[float, float, int, int] | None] = [None] * (n_transit + len(APPROACH_GROUPS))
    # each: (distance, t, robot body index, other body index)
    grasp_point, release_point = np.asarray(grasp_point), np.asarray(release_point)
    for (t, (clearance, _)), p in zip(seen, tcp):
        if not len(clearance.across_distance):
            continue
        group = code[clearance.across_other].copy()
        to_grasp, to_release = np.linalg.norm(p - grasp_point), np.linalg.norm(p - release_point)
        near_grasp = t < release_time and to_grasp < approach_zone
        near_release = t >= grasp_time and to_release < approach_zone
        if near_grasp or near_release:
            at = n_transit + (1 if near_release and (not near_grasp or to_release <= to_grasp) else 0)
            group[approachable[clearance.across_other]] = at
        for g in np.unique(group):
            inside = np.flatnonzero(group == g)
            k = inside[np.argmin(clearance.across_distance[inside])]
            distance = float(clearance.across_distance[k])
            kept = best[g]
            if kept is None or distance < kept[0]:
                best[g] = (distance, t, int(clearance.bodies[clearance.across_body[k]]),
                           int(clearance.across_other[k]))
    names, held = cell.body_names, (lambda t: grasp_time <= t < release_time)

    def contact(entry) -> Contact | None:
        if entry is None:
            return None
        distance, t, robot, other = entry
        robot_name = f"{names[robot]} + {pick} (held)" if robot in gripper and held(t) else names[robot]
        other_name = (f"{kinds[other]} arm {names[other]}" if kinds[other] in ("left", "right") else
                      f"{cell.obstacle_names.get(names[other], names[other])} (obstacle)" if kinds[other] == "obstacle"
                      else names[other])
        return Contact(t, distance, robot_name, other_name)

    padding = 1000 * cell.obstacle_padding
    measured = {"obstacles": f"the obstacle's box grown by {padding:g} mm on every side",
                "other arm": "the other arm's links and gripper, at rest", "torso": "the torso",
                "table": f"the table, farther than {1000 * approach_zone:g} mm from the grasp and the release",
                "parts": f"the parts (on the table, or where placed), farther than {1000 * approach_zone:g} mm from "
                         "the grasp and the release",
                "grasp": f"the table and the parts; the cup on its part is intended within {1000 * contact_zone:g} mm "
                         "of the grasp",
                "release": f"the table and the parts; the held part on its place is intended within "
                           f"{1000 * contact_zone:g} mm of the release"}
    transit = {name: GroupClearance(name, contact(best[k]), required, measured[name])
               for k, name in enumerate(TRANSIT_GROUPS)}
    approach = {name: GroupClearance(name, contact(best[n_transit + k]), required, measured[name])
                for k, name in enumerate(APPROACH_GROUPS)}
    return ClearanceGroups(transit, approach, approach_zone, cell.influence)
