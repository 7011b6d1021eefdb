"""The gripper-assembly catalogue: part boxes, the assembled goal and the demonstrated order."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.math import RigidTransform, RotationMatrix

from models import resolve
from workcell._checks import ScenarioError, check_keys, number, vector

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
    """Read the catalogue (see ``models/assembly/assembly.yaml`` for its format)."""
    path = resolve(url)
    where = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ScenarioError(f"{where}: cannot read the assembly catalogue: {err}") from err
    check_keys(where, data, {"base", "parts", "goal", "demonstrated_sequence"}, set())
    parts = {}
    for name, spec in check_keys(f"{where}: parts", data["parts"], set(), set(data["parts"] or {})).items():
        at = f"{where}: parts.{name}"
        check_keys(at, spec, {"size", "mass", "color"}, set())
        parts[name] = PartSpec(
            name=name,
            size=np.array(vector(f"{at}.size", spec["size"], 3, positive=True)),
            mass=number(f"{at}.mass", spec["mass"], positive=True),
            color=vector(f"{at}.color", spec["color"], 4),
        )
    base = data["base"]
    if base not in parts:
        raise ScenarioError(f"{where}: base: {base!r} is not one of the parts")
    goal = {}
    for name, pose in (data["goal"] or {}).items():
        at = f"{where}: goal.{name}"
        if name not in parts or name == base:
            raise ScenarioError(f"{at}: not a part other than the base")
        check_keys(at, pose, {"xyz", "yaw_deg"}, set())
        goal[name] = pose_from_xyz_yaw(
            vector(f"{at}.xyz", pose["xyz"], 3), number(f"{at}.yaw_deg", pose["yaw_deg"])
        )
    sequence = []
    for i, step in enumerate(data["demonstrated_sequence"] or []):
        at = f"{where}: demonstrated_sequence[{i}]"
        check_keys(at, step, {"part", "arm"}, set())
        if step["part"] not in goal:
            raise ScenarioError(f"{at}.part: {step['part']!r} has no goal pose")
        if step["arm"] not in ARMS:
            raise ScenarioError(f"{at}.arm: must be one of {ARMS}, got {step['arm']!r}")
        sequence.append(SubtaskSpec(part=step["part"], arm=step["arm"]))
    return Assembly(parts=parts, base=base, goal=goal, demonstrated_sequence=tuple(sequence))
