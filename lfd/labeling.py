"""Object labeling (paper section 4.1.2): the pick and place object of every subtask.

The objects at the demo's start are followed through the demo: at each grasp the picked
object is the one whose top face the cup sits on; it travels rigidly with the TCP until
the release, where it stays. The place object is the object the part is released on
(its bottom on that object's top, centre over its footprint) or next to (the nearest
object, within ``place_distance``). IDs follow the paper: ``left_pick_1`` is the object
the left arm picked in its first subtask, ``left_place_1`` the one it was placed on or
next to; one object can carry several IDs (the base part is the place object of all).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from lfd.demo import Demo
from lfd.segmentation import Segmentation, Subtask
from workcell.errors import UserError
from workcell.objects import SceneObject
from workcell.poses import pose_from_row

__all__ = ["SubtaskLabels", "LabelingError", "label_objects", "object_ids"]

GRASP_HEIGHT_TOLERANCE = 0.01  # m: the cup face against the top face (pressed in a little)
GRASP_FOOTPRINT_MARGIN = 0.005  # m: the cup centre may sit this far beyond a top face's edge
PLACE_DISTANCE = 0.02  # m: "next to" means a gap of at most this
ON_TOLERANCE = 0.01  # m: "on" means the bottom this close to the other's top
CONTACT_BAND = 0.003  # m: surface within this of the nearest gap counts as touching


class LabelingError(UserError):
    """An object that cannot be labelled; the message names the demo time and the cause."""


@dataclass(frozen=True)
class SubtaskLabels:
    """What one subtask of one demo manipulated.

    Attributes
    ----------
    pick, place : str
        Names of the picked object and of the object it was placed on or next to.
    relation : str
        ``"on"`` or ``"beside"``.
    grasp_in_pick : array, shape (4, 4)
        The TCP at the grasp in the pick object's frame (centre, z up, yaw canonical).
    release_in_place : array, shape (4, 4)
        The TCP at the release in the place object's frame.
    placed : SceneObject
        Where the picked object was let go.
    pick_object, place_object : SceneObject
        The pick object at the grasp, the place object at the release.
    """

    subtask: Subtask
    pick: str
    place: str
    relation: str
    grasp_in_pick: np.ndarray
    release_in_place: np.ndarray
    placed: SceneObject
    pick_object: SceneObject
    place_object: SceneObject

    @property
    def pick_id(self) -> str:
        return f"{self.subtask.arm}_pick_{self.subtask.index}"

    @property
    def place_id(self) -> str:
        return f"{self.subtask.arm}_place_{self.subtask.index}"


def _in_object(obj: SceneObject, point: np.ndarray) -> np.ndarray:
    """``point`` (3,) in the object's frame."""
    return obj.pose.inverse() @ point


def _box_surface_points(obj: SceneObject, per_edge: int = 5) -> np.ndarray:
    """Points on the box's surface, shape (k, 3), world frame."""
    s = np.linspace(-0.5, 0.5, per_edge)
    grid = np.array(np.meshgrid(s, s, s)).reshape(3, -1).T
    surface = grid[np.any(np.isclose(np.abs(grid), 0.5), axis=1)]
    return (obj.pose @ (surface * np.asarray(obj.size)).T).T


def _distances_to_box(obj: SceneObject, points: np.ndarray) -> np.ndarray:
    """Distance of each of ``points`` (k, 3) to the box (0 inside), shape (k,)."""
    local = (obj.pose.inverse() @ points.T).T
    outside = np.maximum(np.abs(local) - np.asarray(obj.size) / 2, 0.0)
    return np.linalg.norm(outside, axis=1)


def _picked(objects: dict, X_WT: RigidTransform, where: str) -> str:
    """The object whose top face the cup is on."""
    cup = np.asarray(X_WT.translation(), float)
    scores = {}
    for name, obj in objects.items():
        p = _in_object(obj, cup)
        half = np.asarray(obj.size) / 2
        beyond = np.maximum(np.abs(p[:2]) - half[:2], 0.0)
        scores[name] = (abs(p[2] - half[2]), float(np.linalg.norm(beyond)))
    good = [n for n, (dz, out) in scores.items()
            if dz <= GRASP_HEIGHT_TOLERANCE and out <= GRASP_FOOTPRINT_MARGIN]
    if not good:
        nearest = min(scores, key=lambda n: scores[n][0] + scores[n][1])
        dz, out = scores[nearest]
        raise LabelingError(
            f"{where}: the cup is on no object's top face (nearest: {nearest}, "
            f"{1000 * dz:.0f} mm from its top, {1000 * out:.0f} mm beyond its edge); was the "
            f"scene recorded at the demo's start?")
    return min(good, key=lambda n: scores[n][0] + scores[n][1])


def _placed_on(objects: dict, held: SceneObject, where: str) -> tuple[str, str]:
    """(name, relation) of the object ``held`` was released on or next to.

    On: its bottom on the other's top, its centre over the other's footprint. Next to:
    the object it touches most (surface points of ``held`` within ``CONTACT_BAND`` of
    the nearest gap), among those within ``PLACE_DISTANCE``: a part that stands beside
    the base and just touches a part stacked higher is placed next to the base.
    """
    points = _box_surface_points(held, per_edge=9)
    bottom = held.position[2] - held.size[2] / 2
    distances = {name: _distances_to_box(obj, points) for name, obj in objects.items() if name != held.name}
    if not distances:
        raise LabelingError(f"{where}: the part is released with no other object on the table")
    gaps = {name: float(d.min()) for name, d in distances.items()}
    for name in sorted(gaps, key=gaps.__getitem__):
        obj = objects[name]
        centre = _in_object(obj, np.asarray(held.position))
        over = np.all(np.abs(centre[:2]) <= np.asarray(obj.size[:2]) / 2)
        top = obj.position[2] + obj.size[2] / 2
        if over and abs(bottom - top) <= ON_TOLERANCE:
            return name, "on"
    nearest = min(gaps, key=gaps.__getitem__)
    if gaps[nearest] > PLACE_DISTANCE:
        raise LabelingError(
            f"{where}: {held.name} is released {1000 * gaps[nearest]:.0f} mm from the nearest "
            f"object ({nearest}): neither on nor next to (within {1000 * PLACE_DISTANCE:.0f} mm) "
            f"another object, so no place object")
    band = gaps[nearest] + CONTACT_BAND
    near = [name for name in gaps if gaps[name] <= PLACE_DISTANCE]
    return max(near, key=lambda n: (int(np.count_nonzero(distances[n] <= band)), -gaps[n])), "beside"


def _carried(obj: SceneObject, X_grasp: RigidTransform, X_release: RigidTransform) -> SceneObject:
    """``obj`` moved rigidly with the TCP from ``X_grasp`` to ``X_release``."""
    X = X_release @ X_grasp.inverse() @ obj.pose
    yaw = RollPitchYaw(X.rotation()).yaw_angle()
    return SceneObject(name=obj.name, position=tuple(X.translation()), yaw=float(yaw), size=obj.size,
                       yaw_symmetry=obj.yaw_symmetry)


def label_objects(demo: Demo, segmentation: Segmentation, name: str = "demo") -> list[SubtaskLabels]:
    """Pick and place objects of every subtask of ``demo``, in the demo's order.

    Raises
    ------
    LabelingError
        A grasp on no object, or a release away from every object.
    """
    objects = {o.name: o for o in demo.objects}
    labels = []
    for subtask in segmentation.subtasks:
        tcp = demo.tcp(subtask.arm)
        where = f"{name}, {subtask.key} ({subtask.arm} arm)"
        X_grasp = pose_from_row(tcp[subtask.grasp])
        X_release = pose_from_row(tcp[subtask.release - 1])  # the last sample still On
        pick = _picked(objects, X_grasp, f"{where}, grasp at {demo.times[subtask.grasp]:.2f} s")
        placed = _carried(objects[pick], X_grasp, X_release)
        place, relation = _placed_on(objects, placed, f"{where}, release at {demo.times[subtask.release]:.2f} s")
        labels.append(SubtaskLabels(
            subtask=subtask, pick=pick, place=place, relation=relation,
            grasp_in_pick=(objects[pick].pose.inverse() @ X_grasp).GetAsMatrix4(),
            release_in_place=(objects[place].pose.inverse() @ X_release).GetAsMatrix4(),
            placed=placed, pick_object=objects[pick], place_object=objects[place]))
        objects[pick] = placed
    return labels


def object_ids(labels: list) -> dict:
    """Object name -> its IDs, e.g. ``{"base_part": ["left_place_1", "right_place_1", ...]}``."""
    ids: dict = {}
    for label in labels:
        ids.setdefault(label.pick, []).append(label.pick_id)
        ids.setdefault(label.place, []).append(label.place_id)
    return ids
