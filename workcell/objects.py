"""Objects on the table as the robot knows them: position, yaw and box dimensions.

This is the record that the perception module reports and that demos store for the
objects at their start. A box's yaw is only known up to its symmetry, so it is given
canonically: ``size`` is (length, width, height) with length >= width, and ``yaw`` is the
direction of the length axis in (-pi/2, pi/2] (for a square footprint, in (-pi/4, pi/4]).

A part of another shape (a catalogue mesh) states its symmetry instead
(``yaw_symmetry``: the order of its rotational symmetry about z, 0 for continuous): its
``size`` is its bounding box in its own frame, as the catalogue gives it, and its yaw
that of its frame, in (-pi/n, pi/n] for symmetry n (in (-pi, pi] for an L-bracket),
and 0 for continuous symmetry (a cylinder's yaw says nothing).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from workcell.poses import FloatVector

__all__ = ["SceneObject", "PlacedBox", "canonical_box", "mean_object", "scene_objects", "symmetric_yaw_difference",
           "upright_pose", "symmetry_period", "symmetric_turns", "nearest_symmetric_yaw", "symmetric_angle",
           "rest_height", "placement_against", "canonical_pose", "part_yaw_symmetry",
           "footprint_corners", "footprints_overlap"]


class PlacedBox(Protocol):
    """Anything with a place on the table and a size: a :class:`SceneObject`, a detection
    (``workcell.perception.DetectedObject``)."""

    @property
    def position(self) -> FloatVector: ...  # (3,), m, world frame

    @property
    def yaw(self) -> float: ...  # rad

    @property
    def size(self) -> FloatVector: ...  # (3,), m


@dataclass(frozen=True)
class SceneObject:
    """An object on the table.

    Attributes
    ----------
    name : str
        The part or obstacle name in simulation; a perception label otherwise.
    position : tuple of 3 floats
        Centre of the box in the world frame (m).
    yaw : float
        Rad, canonical (see the module docstring).
    size : tuple of 3 floats
        (length, width, height) in m, length >= width; of a part with ``yaw_symmetry``,
        its bounding box in its frame.
    yaw_symmetry : int or None
        None for a box (its symmetry follows from its size); else the order of the
        part's rotational symmetry about z (0 continuous, 1 none, 2, 4).
    seen_from : tuple of 3 floats or None
        Where the camera that measured it was (world, m); None when no camera did.
    """

    name: str
    position: tuple[float, ...]
    yaw: float
    size: tuple[float, ...]
    yaw_symmetry: int | None = None
    seen_from: tuple[float, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        out = {"name": self.name, "position": list(self.position), "yaw": self.yaw,
               "size": list(self.size)}
        if self.yaw_symmetry is not None:
            out["yaw_symmetry"] = self.yaw_symmetry
        if self.seen_from is not None:
            out["seen_from"] = list(self.seen_from)
        return out

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> "SceneObject":
        symmetry, seen_from = data.get("yaw_symmetry"), data.get("seen_from")
        return SceneObject(name=str(data["name"]), position=tuple(float(v) for v in data["position"]),
                           yaw=float(data["yaw"]), size=tuple(float(v) for v in data["size"]),
                           yaw_symmetry=None if symmetry is None else int(symmetry),
                           seen_from=None if seen_from is None else tuple(float(v) for v in seen_from))

    @property
    def pose(self) -> RigidTransform:
        return upright_pose(self)


def upright_pose(obj: PlacedBox) -> RigidTransform:
    """The pose of anything with ``position`` (3,) and ``yaw`` (a SceneObject, a detection)."""
    return RigidTransform(RollPitchYaw(0.0, 0.0, float(obj.yaw)), np.asarray(obj.position, dtype=float))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array


def _wrap(angle: float, period: float) -> float:
    """``angle`` wrapped into (-period/2, period/2]; 0 for a period of 0 (any angle)."""
    if period == 0.0:
        return 0.0
    wrapped = math.remainder(angle, period)
    return period / 2 if math.isclose(wrapped, -period / 2) else wrapped


def symmetry_period(size, yaw_symmetry: int | None = None) -> float:
    """The yaw period of a box of ``size`` (l, w, ...) about z: pi/2 when square, else pi;
    of a part with ``yaw_symmetry`` n, 2 pi / n, and 0 for continuous symmetry (n = 0)."""
    if yaw_symmetry is not None:
        return 0.0 if yaw_symmetry == 0 else 2 * math.pi / yaw_symmetry
    return math.pi / 2 if math.isclose(float(size[0]), float(size[1]), abs_tol=1e-9) else math.pi


def canonical_box(yaw: float, size: FloatVector,
                  yaw_symmetry: int | None = None) -> tuple[float, tuple[float, float, float]]:
    """The canonical (yaw, size) of a box turned by ``yaw`` about z with ``size`` (l, w, h);
    of a part with ``yaw_symmetry``, its size as it is and its yaw wrapped into its period."""
    length, width, height = (float(v) for v in size)
    if yaw_symmetry is None and width > length:
        length, width, yaw = width, length, yaw + math.pi / 2
    return _wrap(yaw, symmetry_period((length, width), yaw_symmetry)), (length, width, height)


def symmetric_yaw_difference(yaw_to: float, yaw_from: float, size, yaw_symmetry: int | None = None) -> float:
    """Smallest turn from ``yaw_from`` to ``yaw_to`` that the box's (the part's) symmetry
    allows (rad)."""
    return _wrap(yaw_to - yaw_from, symmetry_period(size, yaw_symmetry))


def symmetric_angle(rotation, size, yaw_reference: float = 0.0, yaw_symmetry: int | None = None) -> float:
    """The angle (rad) of ``rotation`` (a RotationMatrix of an upright box of ``size``)
    away from an upright pose at ``yaw_reference``, its yaw counted modulo the box's
    (the part's) symmetry."""
    rpy = RollPitchYaw(rotation)
    turn = symmetric_yaw_difference(rpy.yaw_angle(), yaw_reference, size, yaw_symmetry)
    return float(np.hypot(turn, np.hypot(rpy.roll_angle(), rpy.pitch_angle())))


def rest_height(relation: str, place_size, part_size) -> float:
    """Height of a placed part's centre above its place object's centre once it rests:
    on the object's top (``"on"``), or on the table beside it (``"beside"``)."""
    if relation == "on":
        return (place_size[2] + part_size[2]) / 2
    return (part_size[2] - place_size[2]) / 2


def canonical_pose(X_body: RigidTransform, size: FloatVector,
                   yaw_symmetry: int | None = None) -> tuple[RigidTransform, tuple[float, float, float]]:
    """A body's pose (in its model's frame, as the plant has it) and size in the frame a
    :class:`SceneObject` uses (:func:`canonical_box`: length along x >= width, yaw wrapped
    into the box's symmetry): the body frame turned about its z by a multiple of 90 deg
    (for a part with ``yaw_symmetry``, by a multiple of its period; to yaw 0 for a
    continuous one)."""
    body_yaw = RollPitchYaw(X_body.rotation()).yaw_angle()
    yaw, canonical_size = canonical_box(body_yaw, size, yaw_symmetry)
    return X_body @ RigidTransform(RotationMatrix.MakeZRotation(yaw - body_yaw)), canonical_size


def placement_against(X_place: RigidTransform, X_part: RigidTransform, *, placement: FloatVector,
                      part_size: FloatVector, place_size: FloatVector, part_symmetry: int | None = None,
                      place_symmetry: int | None = None) -> tuple[float, float]:
    """(mm, deg): a part's pose relative to its place object against ``placement``.

    ``X_place`` and ``X_part`` are body poses in the catalogue's frames (as the plant has
    them) and the sizes the catalogue's; ``placement`` (x, y, z, yaw of the part in the
    place object's frame) is in the frames scene objects use, as the demos recorded it.
    Both poses are taken to those frames first (:func:`canonical_pose`), so a part or
    place object longer along y is measured as one longer along x; the yaw counts modulo
    the part's symmetry, and the place object's frame is the one of its symmetric frames
    that fits best (a box turned 180 degrees is the same box: a place object at the wrap
    of its canonical yaw may be recorded either way). The symmetries are the catalogue's
    (``part_symmetry``, ``place_symmetry``: a mesh part's ``yaw_symmetry``, None for a box).
    """
    X_place, canonical_place_size = canonical_pose(X_place, place_size, place_symmetry)
    X_part, size = canonical_pose(X_part, part_size, part_symmetry)
    measures = []
    for turn in symmetric_turns(canonical_place_size, place_symmetry):  # the place frame, up to its symmetry
        X_rel = (X_place @ RigidTransform(RotationMatrix.MakeZRotation(turn))).inverse() @ X_part
        position = 1000 * float(np.linalg.norm(X_rel.translation() - np.asarray(placement[:3])))
        angle = symmetric_angle(X_rel.rotation(), size, placement[3], part_symmetry)
        measures.append((position, float(np.degrees(angle))))
    return min(measures)


def symmetric_turns(size, yaw_symmetry: int | None = None) -> list[float]:
    """The turns about z (rad) that map a part onto itself: [0, pi] for a box, four for a
    square one; a round part's frame is any, so [0]."""
    period = symmetry_period(size, yaw_symmetry)
    return [0.0] if period == 0.0 else [k * period for k in range(round(2 * math.pi / period))]


def nearest_symmetric_yaw(yaw: float, reference: float, size, yaw_symmetry: int | None = None) -> float:
    """The yaw among ``yaw``'s symmetric equivalents (rad) nearest ``reference``."""
    return reference + symmetric_yaw_difference(yaw, reference, size, yaw_symmetry)


def mean_object(objects: Sequence[SceneObject]) -> SceneObject:
    """One object's mean pose over several records of it (yaw within its symmetry)."""
    reference = objects[0]
    yaws = [reference.yaw + symmetric_yaw_difference(o.yaw, reference.yaw, o.size, o.yaw_symmetry)
            for o in objects]
    return SceneObject(name=reference.name, position=tuple(np.mean([o.position for o in objects], axis=0)),
                       yaw=float(np.mean(yaws)), size=tuple(np.mean([o.size for o in objects], axis=0)),
                       yaw_symmetry=reference.yaw_symmetry)


def part_yaw_symmetry(spec) -> int | None:
    """What a :class:`SceneObject` of a catalogue part (``PartSpec``) records as its
    ``yaw_symmetry``: None for a box (its symmetry follows from its size), the part's
    own for a mesh."""
    return None if spec.shape == "box" else int(spec.yaw_symmetry)


def scene_objects(station, context) -> list[SceneObject]:
    """Every part and obstacle of a simulated scene, read from the plant."""
    objects = []
    sizes = {name: spec.size for name, spec in station.assembly.parts.items()}
    sizes.update({o.name: o.size for o in station.scenario.obstacles})
    symmetry = {name: part_yaw_symmetry(spec) for name, spec in station.assembly.parts.items()}
    plant_context = station.plant.GetMyContextFromRoot(context)
    bodies = {**station.part_bodies, **station.obstacle_bodies}
    for name, body in bodies.items():
        X = station.plant.EvalBodyPoseInWorld(plant_context, body)
        yaw, size = canonical_box(RollPitchYaw(X.rotation()).yaw_angle(), sizes[name], symmetry.get(name))
        objects.append(SceneObject(name, tuple(X.translation()), yaw, size, yaw_symmetry=symmetry.get(name)))
    return objects


def footprint_corners(xy: FloatVector, yaw_deg: float, size: FloatVector) -> NDArray[np.float64]:
    """Corners of a box's footprint on the table, array shape (4, 2)."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * np.asarray(size[:2]) / 2
    return np.asarray(xy) + half @ np.array([[c, s], [-s, c]])


def footprints_overlap(a: NDArray[np.float64], b: NDArray[np.float64], tolerance: float = 1e-4) -> bool:
    """Whether two convex quadrilaterals (each shape (4, 2)) overlap by more than
    ``tolerance`` (m) along every separating axis; touching is not overlapping."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for nx, ny in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
            axis = np.array([nx, ny]) / math.hypot(nx, ny)
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + tolerance or pb.max() <= pa.min() + tolerance:
                return False
    return True
