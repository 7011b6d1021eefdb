"""The camera's pose in the cell from a hand-eye calibration file (``--calibration
FILE``, docs/real_camera.md), and the frames of the cell it may be given in.

Two formats are read, both YAML (bounded, one key once: :func:`workcell.yaml_files.read_yaml`):

- easy_handeye2's ``.calib`` of an eye-on-base calibration: ``parameters``
  (``calibration_type: eye_on_base``, ``robot_base_frame``: the cell's frame,
  ``tracking_base_frame``: the camera's) and ``transform`` (``translation: {x, y, z}``,
  ``rotation: {x, y, z, w}``): the camera's frame in the robot's;
- a transform as tf2's ``static_transform_publisher`` takes it (what MoveIt's
  calibration and other tools print): ``parent``, ``child``, ``translation: {x, y, z}``,
  ``rotation: {x, y, z, w}``; or a list of them under ``transforms`` (the colour camera
  in the cell and the depth camera in the colour camera's frame, say).

Each transform's ``parent`` is a frame of the cell fixed to its world (:func:`cell_frames`:
``world``, ``torso::torso``, ``table::table``, ...) or another transform's ``child``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FrameIndex

from workcell._checks import check_keys, name, number
from workcell.cell import add_cell
from workcell.errors import UserError, clip
from workcell.scenario import ModelFiles
from workcell.yaml_files import read_yaml

__all__ = ["CalibrationError", "CalibratedTransform", "CameraCalibration", "read_calibration", "cell_frames",
           "check_calibration_frames",
           "QUATERNION_TOLERANCE", "MAX_TRANSFORMS"]

QUATERNION_TOLERANCE = 1e-3  # |q| - 1: a calibration tool writes unit quaternions to many digits
MAX_TRANSFORMS = 16  # a camera's frames: a calibration gives one or two
_MAX_TRANSLATION_M = 100.0  # a cell is a few metres across


class CalibrationError(UserError):
    """A calibration file lfd cannot use; the message names the field and the fix."""


@dataclass(frozen=True)
class CalibratedTransform:
    """Frame ``child`` at ``X_PC`` (shape (4, 4)) in frame ``parent``."""

    parent: str
    child: str
    X_PC: np.ndarray


@dataclass(frozen=True)
class CameraCalibration:
    """A calibration file's transforms, in the file's order.

    Attributes
    ----------
    source : str
        The file.
    transforms : tuple of CalibratedTransform
    """

    source: str
    transforms: tuple

    @property
    def children(self) -> dict:
        """child frame -> its CalibratedTransform."""
        return {t.child: t for t in self.transforms}

    def pose_in_cell(self, child: str, cell: dict) -> np.ndarray:
        """X_W of the frame ``child`` the file places, through its transforms up to a frame
        of ``cell`` (:func:`cell_frames`; the file checked by :func:`check_calibration_frames`)."""
        placed = self.children
        X = np.eye(4)
        at = child
        for _ in range(len(placed)):
            transform = placed[at]
            X = transform.X_PC @ X
            at = transform.parent
            if at in cell:
                return cell[at] @ X
        raise AssertionError(f"{child}: check_calibration_frames() first")


def _pose(where: str, data) -> np.ndarray:
    """The 4 x 4 pose of ``translation: {x, y, z}`` and ``rotation: {x, y, z, w}``."""
    translation = check_keys(f"{where}.translation", data.get("translation"), {"x", "y", "z"}, set())
    rotation = check_keys(f"{where}.rotation", data.get("rotation"), {"x", "y", "z", "w"}, set())
    p = np.array([number(f"{where}.translation.{k}", translation[k]) for k in "xyz"])
    q = np.array([number(f"{where}.rotation.{k}", rotation[k]) for k in "wxyz"])
    if np.any(np.abs(p) > _MAX_TRANSLATION_M):
        raise CalibrationError(f"{where}.translation: ({', '.join(f'{v:g}' for v in p)}) m is more than "
                               f"{_MAX_TRANSLATION_M:g} m from the frame: give it in metres")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise CalibrationError(f"{where}.rotation: the quaternion (x {q[1]:g}, y {q[2]:g}, z {q[3]:g}, w {q[0]:g}) "
                               f"has length {norm:.6g}, not 1 (within {QUATERNION_TOLERANCE:g}): give the "
                               f"calibration's unit quaternion, x y z w")
    pose = RigidTransform(RotationMatrix(Quaternion(q / norm)), p)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
    return np.asarray(pose.GetAsMatrix4())


def _transform(where: str, data) -> CalibratedTransform:
    check_keys(where, data, {"parent", "child", "translation", "rotation"}, set())
    return CalibratedTransform(parent=name(f"{where}.parent", data["parent"], limit=200),
                               child=name(f"{where}.child", data["child"], limit=200), X_PC=_pose(where, data))


def _easy_handeye2(where: str, data: dict) -> CalibratedTransform:
    check_keys(where, data, {"parameters", "transform"}, set())
    parameters = data["parameters"]
    if not isinstance(parameters, dict):
        raise CalibrationError(f"{where}.parameters: expected a mapping (easy_handeye2's), got "
                               f"{type(parameters).__name__}")
    kind = parameters.get("calibration_type", parameters.get("eye_on_hand"))
    if kind not in ("eye_on_base", False):
        raise CalibrationError(f"{where}.parameters.calibration_type: {clip(kind)}; lfd's camera is fixed in the "
                               f"cell: give an eye_on_base calibration (the camera in the robot's base frame)")
    for key in ("robot_base_frame", "tracking_base_frame"):
        if key not in parameters:
            raise CalibrationError(f"{where}.parameters: missing key {key!r} (easy_handeye2 writes it)")
    transform = data["transform"]
    check_keys(f"{where}.transform", transform, {"translation", "rotation"}, set())
    return CalibratedTransform(parent=name(f"{where}.parameters.robot_base_frame", parameters["robot_base_frame"],
                                           limit=200),
                               child=name(f"{where}.parameters.tracking_base_frame",
                                          parameters["tracking_base_frame"], limit=200),
                               X_PC=_pose(f"{where}.transform", transform))


def read_calibration(path: str | Path) -> CameraCalibration:
    """The calibration file ``path``, checked field by field (the formats: the module's
    docstring). Its frames are checked against the cell by :meth:`CameraCalibration`'s
    user, who knows the cell (:func:`cell_frames`).

    Raises
    ------
    CalibrationError, workcell._checks.ScenarioError
        Not YAML, or a field missing, unknown, not a finite number, a quaternion not of
        unit length, a child given twice.
    """
    where = clip(Path(path), 200)
    data = read_yaml(path, what="calibration file")
    if not isinstance(data, dict):
        raise CalibrationError(f"{where}: expected a mapping (easy_handeye2's parameters and transform, or parent, "
                               f"child, translation and rotation), got {type(data).__name__}")
    if "parameters" in data:
        transforms = [_easy_handeye2(where, data)]
    elif "transforms" in data:
        check_keys(where, data, {"transforms"}, set())
        listed = data["transforms"]
        if not isinstance(listed, list) or not 1 <= len(listed) <= MAX_TRANSFORMS:
            raise CalibrationError(f"{where}.transforms: expected a list of 1 to {MAX_TRANSFORMS} transforms, got "
                                   f"{clip(listed)}")
        transforms = [_transform(f"{where}.transforms[{k}]", t) for k, t in enumerate(listed)]
    else:
        transforms = [_transform(where, data)]
    seen: set = set()
    for t in transforms:
        if t.child in seen:
            raise CalibrationError(f"{where}: frame {clip(t.child)} is placed twice; give each frame once")
        if t.child == t.parent:
            raise CalibrationError(f"{where}: frame {clip(t.child)} is placed in itself; its parent is the cell's")
        seen.add(t.child)
    return CameraCalibration(source=str(path), transforms=tuple(transforms))


def check_calibration_frames(calibration: CameraCalibration, cell: dict) -> None:
    """Refuse a calibration a transform of which hangs from a frame that is neither the
    cell's (``cell``: :func:`cell_frames`) nor another transform's child, naming the
    cell's frames; or whose transforms go round in a loop."""
    placed = calibration.children
    for t in calibration.transforms:
        if t.parent not in cell and t.parent not in placed:
            shown = ", ".join(clip(n, 40) for n in cell)
            raise CalibrationError(f"{clip(calibration.source, 200)}: frame {clip(t.parent)}, the parent of "
                                   f"{clip(t.child)}, is not a frame of the cell fixed to its world (the cell's: "
                                   f"{shown}): calibrate against one of them, or name it as the cell does")
        at, steps = t.child, 0
        while at not in cell:
            at = placed[at].parent if at in placed else at
            steps += 1
            if steps > len(placed):
                raise CalibrationError(f"{clip(calibration.source, 200)}: the transforms from {clip(t.child)} go "
                                       f"round in a loop and never reach a frame of the cell")


def cell_frames(models: ModelFiles) -> dict:
    """name -> X_WF (shape (4, 4)) of every frame of the cell fixed to its world: ``world``
    and the scoped names of the frames welded to it (``torso::torso``, ``table::table``,
    ``left_arm::base_link``, ``torso::camera_optical``, ...); a joint's own frames left out."""
    plant = MultibodyPlant(0.0)
    add_cell(plant, models.directives, gripper_model=models.gripper_model)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    fixed = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
    frames = {}
    for i in range(plant.num_frames()):
        frame = plant.get_frame(FrameIndex(i))
        if int(frame.body().index()) not in fixed or frame.name().endswith("_joint_parent") \
                or frame.name().endswith("_joint_child"):
            continue
        scoped = "world" if frame.index() == plant.world_frame().index() else frame.scoped_name().get_full()
        frames[scoped] = np.asarray(frame.CalcPoseInWorld(context).GetAsMatrix4())
    return frames
