"""The gripper-assembly catalogue: the parts (boxes or meshes), the assembled goal and the
demonstrated order."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from workcell._checks import ScenarioError, bounded, check_keys, existing_file, identifier, sequence, vector
from workcell.errors import clip, cut
from workcell.objects import (
    SceneObject,
    canonical_box,
    footprint_corners,
    part_yaw_symmetry,
    symmetric_turns,
    upright_pose,
)
from workcell.polygons import footprints_intersect, part_footprints
from workcell.suction import CUP_RADIUS, SuctionParams
from workcell.yaml_files import FileCache, read_yaml

DEFAULT_ASSEMBLY = "package://lfd_models/assembly/assembly.yaml"
ARMS = ("left", "right")

# What this cell can hold (docs/cell.md): a part's box is 5 mm (less than the cup can
# pick) to 1 m (more than the 0.8 m deep table) on every side; its mass 1 g to what the
# cup's 88 N hold lifts against gravity at rest (about 9 kg; the shipped parts weigh at
# most 1.5 kg); a goal within 1 m of the base part, on the 0.8 x 1.4 m table, turned
# by at most one full turn.
MIN_PART_SIDE = 0.005  # m
MAX_PART_SIDE = 1.0  # m
MIN_PART_MASS = 0.001  # kg
MAX_PART_MASS = round(SuctionParams().max_force / 9.81, 1)  # kg
MAX_GOAL_DISTANCE = 1.0  # m, of a part's goal from the base part


@dataclass(frozen=True)
class PartSpec:
    """One part: a box, or a mesh (:mod:`workcell.meshes`).

    The part's frame is the centre of its (axis-aligned) bounding box, z up; the part
    rests on its bottom face, at z = -size[2] / 2. What is left out when a PartSpec is
    made is a box's: its outline the four corners, its grasp face the top, its symmetry
    2 (4 when square), its centre of mass the frame's origin.

    Attributes
    ----------
    name : str
    size : array, shape (3,)
        The bounding box: length (x), width (y), height (z) in metres.
    mass : float
        kg.
    color : tuple of 4 floats
        RGBA.
    shape : str
        ``"box"`` or ``"mesh"``.
    mesh_file : pathlib.Path or None
        A mesh part's checked OBJ or STL file (its vertices in the file's own origin;
        :func:`workcell.meshes.load_part_mesh` gives them in the part's frame).
    outline : array, shape (k, 2)
        The top-view outline in the part's frame, counter-clockwise (m).
    yaw_symmetry : int
        Order of rotational symmetry about z: 2 for a box (4 square), 1 for none, 0 for
        continuous (a cylinder).
    grasp_faces : tuple of (array shape (3,), float)
        The flat upward faces a suction cup can seal on: centre in the part frame, area
        (m^2); largest first. A box's is its top face.
    grasp_outlines : tuple of array shape (m, 2)
        Each grasp face's polygon in the part frame's xy, in the order of ``grasp_faces``.
    center_of_mass : array, shape (3,)
    inertia : array, shape (3, 3)
        About the centre of mass, kg m^2 (a mesh part's from trimesh, uniform density).
    hull : array, shape (n, 3) or None
        A mesh part's convex hull vertices in its frame.
    collision_hulls : tuple of array shape (n, 3), or None
        A mesh part's collision shape in its frame, as convex pieces (the vertices of
        each): its hull when its outline is convex, else its outline's convex pieces
        extruded over its height (an L-bracket's arms), so that its notch is free.
    """

    name: str
    size: np.ndarray
    mass: float
    color: tuple
    shape: Literal["box", "mesh"] = "box"
    mesh_file: Path | None = None
    outline: np.ndarray | None = None
    yaw_symmetry: int | None = None
    grasp_faces: tuple | None = None
    grasp_outlines: tuple | None = None
    center_of_mass: np.ndarray | None = None
    inertia: np.ndarray | None = None
    hull: np.ndarray | None = field(default=None, repr=False)
    collision_hulls: tuple | None = field(default=None, repr=False)

    def __post_init__(self):
        size = np.asarray(self.size, dtype=float)
        a, b, h = size
        corners = np.array([[-a, -b], [a, -b], [a, b], [-a, b]]) / 2
        box = {"outline": corners, "yaw_symmetry": 4 if math.isclose(a, b, abs_tol=1e-9) else 2,
               "grasp_faces": ((np.array([0.0, 0.0, h / 2]), float(a * b)),), "grasp_outlines": (corners,),
               "center_of_mass": np.zeros(3),
               "inertia": self.mass / 12.0 * np.diag([b**2 + h**2, a**2 + h**2, a**2 + b**2])}
        for key, value in box.items():
            if getattr(self, key) is None:
                object.__setattr__(self, key, value)

    @property
    def height(self) -> float:
        return float(self.size[2])

    @property
    def grasp_point(self) -> np.ndarray:
        """Where the cup's centre goes on the part, in its frame, array shape (3,): the
        centre of its largest grasp face (a box's top face's centre, [0, 0, height / 2])."""
        return np.array(self.grasp_faces[0][0], dtype=float)  # type: ignore[index]  # set in __post_init__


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

    def nested_in(self, part: str) -> str | None:
        """The part in whose notch ``part`` stands in the assembled product, or None: another
        part (not the base) whose bounding box ``part``'s outline overlaps at their goals
        (their outlines do not: the catalogue refuses goals that intersect)."""
        if part not in self.goal:
            return None
        X_BP, spec = self.goal[part], self.parts[part]
        pieces = part_footprints(spec, X_BP.translation()[:2], math.degrees(RollPitchYaw(X_BP.rotation()).yaw_angle()))
        low, high = X_BP.translation()[2] - spec.size[2] / 2, X_BP.translation()[2] + spec.size[2] / 2
        for other, X_BO in self.goal.items():
            size = self.parts[other].size
            box = footprint_corners(X_BO.translation()[:2], math.degrees(RollPitchYaw(X_BO.rotation()).yaw_angle()), size)
            z_overlap = min(high, X_BO.translation()[2] + size[2] / 2) - max(low, X_BO.translation()[2] - size[2] / 2)
            if other != part and z_overlap > _GOAL_CONTACT_TOLERANCE and \
                    footprints_intersect(pieces, [box], _GOAL_CONTACT_TOLERANCE):
                return other
        return None

    def fastened_object(self, part: str, base_now: SceneObject, near) -> SceneObject:
        """Where ``part`` lies once the human has fastened it: at its goal on the base part
        as it lies now (``base_now``, with ``position`` and canonical ``yaw``: its catalogue
        frame is known up to the base's symmetry, so the goal of the twin nearest ``near``,
        the position (3,) the part was put at). The screws pull a part set down a few millimetres off onto its
        goal, so a later part that goes on it is carried to there."""
        base = self.parts[self.base]
        spec = self.parts[part]
        base_symmetry, part_symmetry = part_yaw_symmetry(base), part_yaw_symmetry(spec)
        # A box base longer along y is perceived in a frame turned 90 degrees from the catalogue's.
        along_y = math.pi / 2 if base_symmetry is None and base.size[1] > base.size[0] else 0.0
        candidates = []
        for turn in symmetric_turns(base.size, base_symmetry):
            X_WBase = upright_pose(base_now) @ RigidTransform(RotationMatrix.MakeZRotation(turn - along_y))
            X_WP = self.goal_pose(part, X_WBase)
            candidates.append((float(np.linalg.norm(X_WP.translation() - np.asarray(near))), X_WP))
        X_WP = min(candidates, key=lambda c: c[0])[1]
        yaw, size = canonical_box(RollPitchYaw(X_WP.rotation()).yaw_angle(), spec.size, part_symmetry)
        return SceneObject(part, tuple(X_WP.translation()), yaw, size, yaw_symmetry=part_symmetry)


def pose_from_xyz_yaw(xyz, yaw_deg: float) -> RigidTransform:
    return RigidTransform(RotationMatrix.MakeZRotation(math.radians(yaw_deg)), np.asarray(xyz))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array


# A scene's catalogue is asked for many times (every station, checker and plan).
_CATALOGUES = FileCache()


def load_assembly(url: str = DEFAULT_ASSEMBLY) -> Assembly:
    """Read the catalogue (see ``models/assembly/assembly.yaml`` for its format); read
    again only when it or one of its mesh files has changed.

    Raises
    ------
    ScenarioError
        Naming the file and the field: a part name that is not printable ASCII
        (``[A-Za-z][A-Za-z0-9_-]{0,63}``), a size outside 5 mm - 1 m a side or a mass
        outside 1 g - 9 kg (:data:`MIN_PART_SIDE` ... :data:`MAX_PART_MASS`), a value
        that is not finite, a colour outside [0, 1], a base or goal that is not a part, a
        goal farther than 1 m from the base part or turned more than 360 degrees, a mesh
        named outside the catalogue's folder, a demonstrated step with a part that has no
        goal (or that comes twice) or an arm the cell does not have.
    """
    return _CATALOGUES.get(existing_file("models.assembly", url, what="assembly catalogue"), _read_assembly,
                           also=lambda assembly: [spec.mesh_file for spec in assembly.parts.values()
                                                  if spec.mesh_file is not None])


def _read_assembly(path: Path) -> Assembly:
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
    steps: list[SubtaskSpec] = []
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
    """The catalogue's parts by name, each a box of positive size or a checked mesh, with
    a positive mass and an RGBA colour."""
    parts = {}
    for part, spec in check_keys(f"{where}: parts", data, set(), set(data) if isinstance(data, dict) else set()).items():
        at = f"{where}: parts.{clip(part)}"
        identifier(at, part)
        check_keys(at, spec, {"mass", "color"}, {"size", "mesh"})
        if ("size" in spec) == ("mesh" in spec):
            raise ScenarioError(f"{at}: give either size (a box, [x, y, z] in metres) or mesh (an OBJ or STL "
                                f"file), {'not both' if 'size' in spec else 'one of them'}")
        color = vector(f"{at}.color", spec["color"], 4)
        if not all(0.0 <= c <= 1.0 for c in color):
            raise ScenarioError(f"{at}.color: RGBA values are in [0, 1], got {list(color)}")
        mass = bounded(f"{at}.mass", spec["mass"], low=MIN_PART_MASS, high=MAX_PART_MASS, unit="kg",
                       what=" for a part in this cell (the suction cup holds 88 N)")
        if "mesh" in spec:
            parts[part] = _mesh_part(f"{at}.mesh", part, url=spec["mesh"], folder=Path(where).parent, mass=mass,
                                     color=color)
        else:
            parts[part] = PartSpec(name=part, size=_size(f"{at}.size", spec["size"]), mass=mass, color=color)
    if len(parts) < 2:
        raise ScenarioError(f"{where}: parts: an assembly needs a base part and at least one other")
    return parts


def _size(at: str, value) -> np.ndarray:
    """A box part's [x, y, z] in metres, each side within what the cell can hold."""
    vector(at, value, 3)  # three finite numbers
    return np.array([bounded(f"{at}[{i}]", v, low=MIN_PART_SIDE, high=MAX_PART_SIDE, unit="m",
                             what=" for a part's side in this cell (sizes are in metres)")
                     for i, v in enumerate(value)])


def _mesh_part(at: str, part: str, *, url, folder: Path, mass: float, color: tuple) -> PartSpec:
    """A part given by a mesh file (a name inside the catalogue's folder, or a
    package://lfd_models/ URL), checked and measured."""
    from workcell.meshes import measure_mesh, named_mesh_file  # cycle: workcell.meshes -> workcell.assembly imports this module

    path = named_mesh_file(at, url, folder, what=_MESH_FILE, named_in="catalogue")
    measured = measure_mesh(path, at, mass, CUP_RADIUS)
    if not measured.grasp_faces:
        raise ScenarioError(f"{at}: {path}: no flat upward face of the part is large enough for the "
                            f"{2000 * CUP_RADIUS:.0f} mm suction cup; the robot could not pick it")
    return PartSpec(name=part, size=measured.size, mass=mass, color=color, shape="mesh", mesh_file=path,
                    outline=measured.outline, yaw_symmetry=measured.yaw_symmetry,
                    grasp_faces=measured.grasp_faces, grasp_outlines=measured.grasp_outlines,
                    center_of_mass=measured.center_of_mass, inertia=measured.inertia, hull=measured.hull,
                    collision_hulls=measured.collision_hulls)


_MESH_FILE = "part's mesh (an OBJ or STL file)"


def _goal(where: str, data, parts: dict, base: str) -> dict:
    """Each non-base part's pose relative to the base part."""
    goal = {}
    for part, pose in check_keys(f"{where}: goal", data, set(), set(data) if isinstance(data, dict) else set()).items():
        at = f"{where}: goal.{clip(part)}"
        if part not in parts or part == base:
            raise ScenarioError(f"{at}: not a part other than the base")
        check_keys(at, pose, {"xyz", "yaw_deg"}, set())
        xyz = vector(f"{at}.xyz", pose["xyz"], 3)
        distance = math.hypot(*xyz)
        if distance > MAX_GOAL_DISTANCE:
            raise ScenarioError(f"{at}.xyz: {distance:.4g} m from the base part, above the most, "
                                f"{MAX_GOAL_DISTANCE:g} m: an assembled product lies on the 0.8 x 1.4 m table "
                                f"(xyz is in metres, relative to the base part)")
        yaw = bounded(f"{at}.yaw_deg", pose["yaw_deg"], low=-360.0, high=360.0, unit="degrees",
                      what=" (yaw is in degrees)")
        goal[part] = pose_from_xyz_yaw(xyz, yaw)
    _refuse_intersecting_goals(where, goal, parts, base)
    return goal


_GOAL_CONTACT_TOLERANCE = 1e-3  # m: assembled parts may touch (and press) this much, no more


def _refuse_intersecting_goals(where: str, goal: dict, parts: dict, base: str) -> None:
    """Refuse an assembled product in which two parts intersect (a goal inside the base,
    two parts at one place): no placement could reach it. Seen from above a part is its
    outline (:func:`workcell.polygons.part_footprints`), so a part may stand in another's
    notch."""
    placed = [(base, RigidTransform())] + list(goal.items())
    footprints = []
    for part, X_BP in placed:
        size = parts[part].size
        yaw = math.degrees(math.atan2(X_BP.rotation().matrix()[1, 0], X_BP.rotation().matrix()[0, 0]))
        centre = X_BP.translation()
        footprints.append((part, part_footprints(parts[part], centre[:2], yaw),
                           (centre[2] - size[2] / 2, centre[2] + size[2] / 2)))
    for i, (part, pieces, (low, high)) in enumerate(footprints):
        for other, other_pieces, (other_low, other_high) in footprints[:i]:
            z_overlap = min(high, other_high) - max(low, other_low)
            if z_overlap > _GOAL_CONTACT_TOLERANCE and footprints_intersect(pieces, other_pieces,
                                                                            _GOAL_CONTACT_TOLERANCE):
                raise ScenarioError(f"{where}: goal.{part}: the assembled {part} intersects {other}; "
                                    f"give goal poses where the parts at most touch")
