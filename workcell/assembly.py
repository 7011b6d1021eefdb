"""The gripper-assembly catalogue: part boxes, the assembled goal and the demonstrated order."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from workcell._checks import ScenarioError, check_keys, existing_file, name, number, sequence, vector
from workcell.errors import clip, cut
from workcell.objects import footprint_corners, footprints_overlap
from workcell.yaml_files import read_yaml

DEFAULT_ASSEMBLY = "package://lfd_models/assembly/assembly.yaml"
ARMS = ("left", "right")


@dataclass(frozen=True)
class PartSpec:
    """One box-shaped part.

    Attributes
    ----------
    name : str
    size : array, shape (3,)
        Length (x), width (y), height (z) in metres; the frame is at the box centre.
    mass : float
        kg.
    color : tuple of 4 floats
        RGBA.
    """

    name: str
    size: np.ndarray
    mass: float
    color: tuple

    @property
    def height(self) -> float:
        return float(self.size[2])


@dataclass(frozen=True)
class SubtaskSpec:
    """One demonstrated pick-and-place: which arm moves which part onto/next to the base."""

    part: str
    arm: str


@dataclass(frozen=True)
class Assembly:
    """The parts, the base part, the goal pose of every other part relative to the base."""

    parts: dict[str, PartSpec]
    base: str
    goal: dict[str, RigidTransform]
    demonstrated_sequence: tuple[SubtaskSpec, ...]

    def goal_pose(self, part: str, X_WBase: RigidTransform) -> RigidTransform:
        """World pose of ``part`` in the assembly whose base part is at ``X_WBase``."""
        return X_WBase @ self.goal[part]


def pose_from_xyz_yaw(xyz, yaw_deg: float) -> RigidTransform:
    return RigidTransform(RotationMatrix.MakeZRotation(math.radians(yaw_deg)), np.asarray(xyz))


def load_assembly(url: str = DEFAULT_ASSEMBLY) -> Assembly:
    """Read the catalogue (see ``models/assembly/assembly.yaml`` for its format).

    Raises
    ------
    ScenarioError
        Naming the file and the field: a part without a positive size or mass, a colour
        outside [0, 1], a base or goal that is not a part, a demonstrated step with a part
        that has no goal (or that comes twice) or an arm the cell does not have.
    """
    path = existing_file("models.assembly", url)
    where = str(path)
    data = check_keys(where, read_yaml(path, "assembly catalogue"),
                      {"base", "parts", "goal", "demonstrated_sequence"}, set())
    parts = _parts(where, data["parts"])
    base = data["base"]
    if not isinstance(base, str) or base not in parts:
        raise ScenarioError(f"{where}: base: {cut(base)} is not one of the parts ({', '.join(parts)})")
    goal = _goal(where, data["goal"], parts, base)
    sequence_data = sequence(f"{where}: demonstrated_sequence", data["demonstrated_sequence"])
    if not sequence_data:
        raise ScenarioError(f"{where}: demonstrated_sequence: empty; list the demonstrated steps "
                            f"({{part: ..., arm: ...}}) in their order")
    steps = []
    for i, step in enumerate(sequence_data):
        at = f"{where}: demonstrated_sequence[{i}]"
        check_keys(at, step, {"part", "arm"}, set())
        if not isinstance(step["part"], str) or step["part"] not in goal:
            raise ScenarioError(f"{at}.part: {cut(step['part'])} has no goal pose")
        if step["part"] in [s.part for s in steps]:
            raise ScenarioError(f"{at}.part: {step['part']!r} is demonstrated twice; each part is placed once")
        if step["arm"] not in ARMS:
            raise ScenarioError(f"{at}.arm: must be one of {ARMS}, got {cut(step['arm'])}")
        steps.append(SubtaskSpec(part=step["part"], arm=step["arm"]))
    return Assembly(parts=parts, base=base, goal=goal, demonstrated_sequence=tuple(steps))


def _parts(where: str, data) -> dict:
    """The catalogue's parts by name, each with a positive size and mass and an RGBA colour."""
    parts = {}
    for part, spec in check_keys(f"{where}: parts", data, set(), set(data) if isinstance(data, dict) else set()).items():
        at = f"{where}: parts.{clip(part)}"
        name(at, part)
        check_keys(at, spec, {"size", "mass", "color"}, set())
        color = vector(f"{at}.color", spec["color"], 4)
        if not all(0.0 <= c <= 1.0 for c in color):
            raise ScenarioError(f"{at}.color: RGBA values are in [0, 1], got {list(color)}")
        parts[part] = PartSpec(name=part, size=np.array(vector(f"{at}.size", spec["size"], 3, positive=True)),
                               mass=number(f"{at}.mass", spec["mass"], positive=True), color=color)
    if len(parts) < 2:
        raise ScenarioError(f"{where}: parts: an assembly needs a base part and at least one other")
    return parts


def _goal(where: str, data, parts: dict, base: str) -> dict:
    """Each non-base part's pose relative to the base part."""
    goal = {}
    for part, pose in check_keys(f"{where}: goal", data, set(), set(data) if isinstance(data, dict) else set()).items():
        at = f"{where}: goal.{clip(part)}"
        if part not in parts or part == base:
            raise ScenarioError(f"{at}: not a part other than the base")
        check_keys(at, pose, {"xyz", "yaw_deg"}, set())
        goal[part] = pose_from_xyz_yaw(vector(f"{at}.xyz", pose["xyz"], 3), number(f"{at}.yaw_deg", pose["yaw_deg"]))
    _refuse_intersecting_goals(where, goal, parts, base)
    return goal


_GOAL_CONTACT_TOLERANCE = 1e-3  # m: assembled parts may touch (and press) this much, no more


def _refuse_intersecting_goals(where: str, goal: dict, parts: dict, base: str) -> None:
    """Refuse an assembled product in which two parts' boxes intersect (a goal inside the
    base, two parts at one place): no placement could reach it."""
    placed = [(base, RigidTransform())] + list(goal.items())
    boxes = []
    for part, X_BP in placed:
        size = parts[part].size
        yaw = math.degrees(math.atan2(X_BP.rotation().matrix()[1, 0], X_BP.rotation().matrix()[0, 0]))
        centre = X_BP.translation()
        boxes.append((part, footprint_corners(centre[:2], yaw, size), (centre[2] - size[2] / 2, centre[2] + size[2] / 2)))
    for i, (part, corners, (low, high)) in enumerate(boxes):
        for other, other_corners, (other_low, other_high) in boxes[:i]:
            z_overlap = min(high, other_high) - max(low, other_low)
            if z_overlap > _GOAL_CONTACT_TOLERANCE and footprints_overlap(corners, other_corners,
                                                                          _GOAL_CONTACT_TOLERANCE):
                raise ScenarioError(f"{where}: goal.{part}: the assembled {part} intersects {other}; "
                                    f"give goal poses where the parts' boxes at most touch")
