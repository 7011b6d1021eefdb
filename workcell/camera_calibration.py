"""The camera's pose in the cell from a hand-eye calibration file (``--calibration
FILE``, docs/real_camera.md), and the frames of the cell it may be given in.

Three formats are read, the first two YAML (bounded, one key once:
:func:`workcell.yaml_files.read_yaml`):

- easy_handeye2's ``.calib`` of an eye-on-base calibration: ``parameters``
  (``calibration_type: eye_on_base``, ``robot_base_frame``: the cell's frame,
  ``tracking_base_frame``: the camera's) and ``transform`` (``translation: {x, y, z}``,
  ``rotation: {x, y, z, w}``): the camera's frame in the robot's;
- a transform as tf2's ``static_transform_publisher`` takes it (what MoveIt's
  calibration and other tools print): ``parent``, ``child``, ``translation: {x, y, z}``,
  ``rotation: {x, y, z, w}``; or a list of them under ``transforms`` (the colour camera
  in the cell and the depth camera in the colour camera's frame, say);
- the ROS 2 launch file MoveIt 2's hand-eye calibration saves (``*.launch.py``), read as
  text and never run: the string arguments of its ``static_transform_publisher`` nodes
  (``--frame-id``, ``--child-frame-id``, ``--x``, ``--y``, ``--z``, and ``--qx``, ``--qy``,
  ``--qz``, ``--qw`` or ``--roll``, ``--pitch``, ``--yaw``), comments left out.

Each transform's ``parent`` is a frame of the cell fixed to its world (:func:`cell_frames`:
``world``, ``torso::torso``, ``table::table``, ...) or another transform's ``child``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FrameIndex

from workcell._checks import check_keys, name, number
from workcell.cell import add_cell
from workcell.errors import UserError, clip
from workcell.scenario import ModelFiles
from workcell.reading import read_bounded
from workcell.yaml_files import MAX_YAML_BYTES, read_yaml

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


_ARGUMENTS = re.compile(r"arguments\s*=\s*\[(.*?)\]", re.DOTALL)
_STRING = re.compile(r"\"([^\"\n]*)\"|'([^'\n]*)'")
_LAUNCH_FLAGS = {"--frame-id", "--child-frame-id", "--x", "--y", "--z", "--qx", "--qy", "--qz", "--qw", "--roll",
                 "--pitch", "--yaw"}


def _launch_value(where: str, flags: dict, flag: str) -> float:
    try:
        value = float(flags[flag])
    except KeyError:
        raise CalibrationError(f"{where}: the static_transform_publisher gives no {flag}; give the launch file "
                               f"MoveIt's calibration saved") from None
    except ValueError:
        raise CalibrationError(f"{where}: {flag} {clip(flags[flag])} is not a number") from None
    return number(f"{where}: {flag}", value)


def _moveit_launch(where: str, text: str) -> list:
    """The transforms of a launch file's static_transform_publisher arguments."""
    transforms = []
    for k, match in enumerate(_ARGUMENTS.finditer(text)):
        body = "\n".join(line.split("#", 1)[0] for line in match.group(1).splitlines())
        tokens = [a if a else b for a, b in _STRING.findall(body)]
        at = f"{where}: static_transform_publisher {k + 1}"
        if len(tokens) % 2:
            raise CalibrationError(f"{at}: its arguments are not flag and value pairs ({len(tokens)} strings)")
        flags = dict(zip(tokens[::2], tokens[1::2]))
        unknown = sorted(set(flags) - _LAUNCH_FLAGS)
        if unknown:
            raise CalibrationError(f"{at}: argument {clip(unknown[0])}, which lfd does not read (it reads "
                                   f"{', '.join(sorted(_LAUNCH_FLAGS))})")
        if "--frame-id" not in flags or "--child-frame-id" not in flags:
            raise CalibrationError(f"{at}: no --frame-id or --child-frame-id")
        translation = {axis: _launch_value(at, flags, f"--{axis}") for axis in "xyz"}
        if {"--qx", "--qy", "--qz", "--qw"} & set(flags):
            rotation = {axis: _launch_value(at, flags, f"--q{axis}") for axis in "xyzw"}
        else:
            q = RollPitchYaw(*(_launch_value(at, flags, f"--{a}") for a in ("roll", "pitch", "yaw"))).ToQuaternion()
            rotation = {"x": q.x(), "y": q.y(), "z": q.z(), "w": q.w()}
        transforms.append(CalibratedTransform(parent=name(f"{at} --frame-id", flags["--frame-id"], limit=200),
                                              child=name(f"{at} --child-frame-id", flags["--child-frame-id"],
                                                         limit=200),
                                              X_PC=_pose(at, {"translation": translation, "rotation": rotation})))
    if not transforms or len(transforms) > MAX_TRANSFORMS:
        raise CalibrationError(f"{where}: a launch file with {len(transforms)} static_transform_publisher argument "
                               f"lists (lfd reads 1 to {MAX_TRANSFORMS}): give the file MoveIt's hand-eye "
                               f"calibration saved")
    return transforms


def _launch_text(path, where: str) -> str:
    raw = read_bounded(path, what="calibration launch file", limit=MAX_YAML_BYTES, error=CalibrationError,
                       too_large="a calibration's launch file is a few kB")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise CalibrationError(f"{where}: not UTF-8 text (byte {err.start}); give the launch file MoveIt's "
                               f"calibration saved") from err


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
    if Path(path).name.endswith(".py"):
        return _checked(CameraCalibration(source=str(path), transforms=tuple(
            _moveit_launch(where, _launch_text(path, where)))), where)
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
    return _checked(CameraCalibration(source=str(path), transforms=tuple(transforms)), where)


def _checked(calibration: CameraCalibration, where: str) -> CameraCalibration:
    """``calibration``, each frame placed once and never in itself."""
    seen: set = set()
    for t in calibration.transforms:
        if t.child in seen:
            raise CalibrationError(f"{where}: frame {clip(t.child)} is placed twice; give each frame once")
        if t.child == t.parent:
            raise CalibrationError(f"{where}: frame {clip(t.child)} is placed in itself; its parent is the cell's")
        seen.add(t.child)
    return calibration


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
