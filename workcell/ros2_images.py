"""The head camera's pictures as ROS 2 messages, both ways (docs/real_camera.md).

An RGB-D camera driver publishes, per camera, a ``sensor_msgs/msg/Image`` (or a
``sensor_msgs/msg/CompressedImage`` through image_transport's ``compressed`` plugin)
and a ``sensor_msgs/msg/CameraInfo``; ``/tf_static`` places each camera's optical frame
(x right, y down, z along the view: Drake's camera convention too). The names here
are the Azure Kinect ROS driver's (:class:`CameraTopics`).

Conventions between the two sides:

- Depth ``16UC1`` is millimetres, ``0`` for no return (too near, too far, dropped);
  ``32FC1`` is metres, NaN for no return and +inf too far (REP 118). lfd's depth
  images have 0 for no return and +inf for too far (as Drake renders them).
- ROS puts pixel (u, v)'s centre at (u, v), Drake at (u + 0.5, v + 0.5): a CameraInfo's
  principal point is lfd's ``cx - 0.5``, ``cy - 0.5``.
- A camera model is a pinhole (its K) and, when the CameraInfo's D is not zero, its lens
  distortion (:class:`workcell.lens.LensDistortion`: ``plumb_bob`` or
  ``rational_polynomial``; another model is refused by name), which the reader takes out
  of the image (:func:`workcell.lens.undistorted`).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np
from PIL import Image as PilImage
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from workcell.camera import CameraModel
from workcell.errors import UserError, clip
from workcell.lens import DISTORTION_MODELS, LensDistortion
from workcell.ros2_types import typestore

__all__ = ["IMAGE", "COMPRESSED_IMAGE", "CAMERA_INFO", "TF_MESSAGE", "DEPTH_ENCODINGS", "COLOR_FORMATS",
           "CameraTopics", "CameraFrames", "ImageMessageError", "MAX_IMAGE_SIDE", "header",
           "depth_message", "depth_from_message", "color_message", "color_from_message",
           "camera_info_message", "camera_model_from_info", "lens_distortion_from_info", "transform_message",
           "pose_from_transform", "stamp_ns"]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
DEPTH_ENCODINGS = ("16UC1", "32FC1")
COLOR_FORMATS = ("raw", "jpeg", "png")
MAX_IMAGE_SIDE = 8192  # px; the largest RGB-D sensors' colour images are 4096 wide
_JPEG_QUALITY = 95  # image_transport's compressed plugin's default
_PNG_LEVEL = 3  # and its default PNG compression level
_COLOR_ENCODINGS = {"rgb8": (3, (0, 1, 2)), "bgr8": (3, (2, 1, 0)), "rgba8": (4, (0, 1, 2)),
                    "bgra8": (4, (2, 1, 0))}  # encoding -> (channels, the order of R, G, B)
_DEPTH_READ = {"16UC1": np.uint16, "mono16": np.uint16, "32FC1": np.float32}  # mono16: 16UC1 by another name


@dataclass(frozen=True)
class CameraTopics:
    """Where a bag holds the head camera's pictures and the arms' joints (the Azure
    Kinect ROS driver's topic names and the UR driver's joint states by default).

    Attributes
    ----------
    depth, depth_info : str
        The depth image (``sensor_msgs/msg/Image``) and its CameraInfo.
    color, color_info : str
        The colour camera's image (an Image, or a CompressedImage on ``color`` +
        ``/compressed`` as image_transport publishes it) and its CameraInfo.
    joints : str
        The arms' ``sensor_msgs/msg/JointState`` (the self-filter's joints).
    tf_static : str
        The static transforms that place the images' frames in the cell.
    prefixes : dict of arm -> str
        Each arm's joint-name prefix (the UR driver's ``tf_prefix``).
    """

    depth: str = "/depth/image_raw"
    depth_info: str = "/depth/camera_info"
    color: str = "/rgb/image_raw"
    color_info: str = "/rgb/camera_info"
    joints: str = "/joint_states"
    tf_static: str = "/tf_static"
    prefixes: dict = field(default_factory=lambda: {"left": "left_", "right": "right_"})

    @property
    def compressed_color(self) -> str:
        """Where image_transport's compressed plugin publishes the colour image."""
        return self.color + "/compressed"


@dataclass(frozen=True)
class CameraFrames:
    """The frame names of the pictures and their poses: the driver's optical frames
    (Azure Kinect's) and the cell's fixed frame they are given in."""

    world: str = "world"
    depth: str = "depth_camera_link"
    color: str = "rgb_camera_link"


class ImageMessageError(UserError):
    """A picture's message lfd cannot read; the reader says which message of which bag."""


def stamp_ns(stamp) -> int:
    """A ``builtin_interfaces/msg/Time`` in nanoseconds since 1970."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def header(stamp: int, frame_id: str):
    """A ``std_msgs/msg/Header`` at ``stamp`` (ns since 1970) in ``frame_id``."""
    types = typestore().types
    sec, nanosec = divmod(int(stamp), 1_000_000_000)
    return types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                                        frame_id=frame_id)


def _image(stamp: int, frame_id: str, pixels: np.ndarray, encoding: str):
    rows = np.ascontiguousarray(pixels)
    height, width = rows.shape[:2]
    return typestore().types[IMAGE](header=header(stamp, frame_id), height=height, width=width, encoding=encoding,
                                    is_bigendian=0, step=rows.strides[0],
                                    data=np.frombuffer(rows.tobytes(), dtype=np.uint8))


def depth_message(depth: np.ndarray, encoding: str, *, stamp: int, frame_id: str):
    """A depth image, array shape (h, w) in metres (0: no return, +inf: too far), as the
    driver publishes it in ``encoding`` (``16UC1``: millimetres rounded, 0 for no return
    and for too far; ``32FC1``: metres, NaN for no return, +inf too far)."""
    depth = np.asarray(depth, dtype=np.float32)
    seen = np.isfinite(depth) & (depth > 0)
    if encoding == "16UC1":
        mm = np.where(seen, np.clip(np.rint(np.where(seen, depth, 0) * 1000.0), 1, 65535), 0)
        return _image(stamp, frame_id, mm.astype("<u2"), encoding)
    if encoding == "32FC1":
        return _image(stamp, frame_id, np.where(seen | np.isposinf(depth), depth, np.nan).astype("<f4"), encoding)
    raise ValueError(f"depth encoding {encoding!r}: one of {DEPTH_ENCODINGS}")


def _pixels(message, dtype, channels: int) -> np.ndarray:
    """The pixels of an Image message, array shape (h, w, channels), checked against its
    width, height and step."""
    width, height, step = int(message.width), int(message.height), int(message.step)
    if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
        raise ImageMessageError(f"an image of {width} x {height} pixels (lfd reads 1 to {MAX_IMAGE_SIDE} a side)")
    item = np.dtype(dtype).newbyteorder(">" if message.is_bigendian else "<")
    row = width * channels * item.itemsize
    data = np.asarray(message.data, dtype=np.uint8)
    if step < row or len(data) != step * height:
        raise ImageMessageError(f"a {width} x {height} {clip(message.encoding)} image whose data ({len(data)} bytes, "
                                f"{step} a row) does not hold its pixels ({row} bytes a row): the message is damaged")
    rows = data.reshape(height, step)[:, :row]
    return np.ascontiguousarray(rows).view(item).reshape(height, width, channels)


def depth_from_message(message) -> np.ndarray:
    """A depth Image's metres, array shape (h, w), float32: 0 for no return (0 in
    16UC1, NaN or -inf in 32FC1), +inf for too far."""
    encoding = str(message.encoding)
    if encoding not in _DEPTH_READ:
        raise ImageMessageError(f"a depth image in {clip(encoding)}, which lfd does not read (it reads 16UC1 in "
                                f"millimetres and 32FC1 in metres): set the driver's depth format to one of them")
    values = _pixels(message, _DEPTH_READ[encoding], 1)[:, :, 0]
    if values.dtype.kind == "u":
        return (values.astype(np.float32) * np.float32(0.001)).astype(np.float32)
    depth = values.astype(np.float32)
    return np.where(np.isnan(depth) | np.isneginf(depth), np.float32(0), depth).astype(np.float32)


def color_message(rgb: np.ndarray, color_format: str, *, stamp: int, frame_id: str):
    """A colour image, array shape (h, w, 3) uint8 RGB, as an ``rgb8`` Image (``raw``) or
    as image_transport's CompressedImage (``jpeg`` or ``png``)."""
    if color_format == "raw":
        return _image(stamp, frame_id, np.asarray(rgb, dtype=np.uint8), "rgb8")
    if color_format not in COLOR_FORMATS:
        raise ValueError(f"colour format {color_format!r}: one of {COLOR_FORMATS}")
    buffer = io.BytesIO()
    picture = PilImage.fromarray(np.asarray(rgb, dtype=np.uint8), "RGB")
    if color_format == "jpeg":
        picture.save(buffer, "JPEG", quality=_JPEG_QUALITY)
    else:
        picture.save(buffer, "PNG", compress_level=_PNG_LEVEL)
    return typestore().types[COMPRESSED_IMAGE](header=header(stamp, frame_id),
                                               format=f"rgb8; {color_format} compressed rgb8",
                                               data=np.frombuffer(buffer.getvalue(), dtype=np.uint8))


def color_from_message(message) -> np.ndarray:
    """A colour Image (rgb8, bgr8, rgba8, bgra8) or CompressedImage (JPEG, PNG) as RGB,
    array shape (h, w, 3), uint8."""
    if message.__msgtype__ == COMPRESSED_IMAGE:
        return _decompressed(message)
    encoding = str(message.encoding)
    if encoding not in _COLOR_ENCODINGS:
        raise ImageMessageError(f"a colour image in {clip(encoding)}, which lfd does not read (it reads rgb8, bgr8, "
                                f"rgba8 and bgra8, or JPEG and PNG through image_transport's compressed topic): set "
                                f"the driver's colour format to one of them")
    channels, order = _COLOR_ENCODINGS[encoding]
    return np.ascontiguousarray(_pixels(message, np.uint8, channels)[:, :, list(order)])


def _decompressed(message) -> np.ndarray:
    data = bytes(np.asarray(message.data, dtype=np.uint8))
    kind = "jpeg" if data[:3] == b"\xff\xd8\xff" else "png" if data[:8] == b"\x89PNG\r\n\x1a\n" else None
    if kind is None:
        raise ImageMessageError(f"a compressed colour image (format {clip(message.format)}) that is neither JPEG nor "
                                f"PNG, which lfd does not read: record the raw image or image_transport's jpeg or "
                                f"png compression")
    try:
        with PilImage.open(io.BytesIO(data), formats=[kind.upper()]) as picture:
            width, height = picture.size
            if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
                raise ImageMessageError(f"a compressed image of {width} x {height} pixels (lfd reads 1 to "
                                        f"{MAX_IMAGE_SIDE} a side)")
            return np.asarray(picture.convert("RGB"), dtype=np.uint8).copy()
    except ImageMessageError:
        raise
    except Exception as err:  # Pillow: a cut or damaged JPEG or PNG
        raise ImageMessageError(f"a {kind.upper()} colour image that cannot be decoded ({type(err).__name__}): the "
                                f"message is damaged") from err


def camera_info_message(camera: CameraModel, *, width: int, height: int, stamp: int, frame_id: str,
                        distortion: LensDistortion | None = None):
    """The CameraInfo of ``camera`` (its K) through ``distortion`` (None: a pinhole,
    ``plumb_bob`` with D zero)."""
    cx, cy = camera.cx - 0.5, camera.cy - 0.5  # ROS: pixel (u, v)'s centre at (u, v)
    k = np.array([camera.fx, 0.0, cx, 0.0, camera.fy, cy, 0.0, 0.0, 1.0])
    p = np.array([camera.fx, 0.0, cx, 0.0, 0.0, camera.fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    types = typestore().types
    roi = types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return types[CAMERA_INFO](header=header(stamp, frame_id), height=height, width=width,
                              distortion_model="plumb_bob" if distortion is None else distortion.model,
                              d=np.zeros(5) if distortion is None else np.asarray(distortion.coefficients, float),
                              k=k, r=np.eye(3).ravel(), p=p, binning_x=0, binning_y=0, roi=roi)


def camera_model_from_info(info, X_WC: np.ndarray) -> CameraModel:
    """The :class:`CameraModel` of a CameraInfo (its K) at the pose ``X_WC``, shape (4, 4).

    Raises
    ------
    ImageMessageError
        K not a pinhole's (focal lengths not positive and finite, skew), binning or a
        region of interest. Its distortion is :func:`lens_distortion_from_info`'s.
    """
    k = np.asarray(info.k, dtype=float)
    if k.shape != (9,) or not np.all(np.isfinite(k)) or not (k[0] > 0 and k[4] > 0) or k[1] != 0 \
            or tuple(k[6:]) != (0.0, 0.0, 1.0):
        raise ImageMessageError(f"a CameraInfo whose K ({', '.join(f'{v:g}' for v in k[:9])}) is no pinhole camera's "
                                f"(fx, fy > 0, no skew): calibrate the camera and record its driver's camera_info")
    if info.binning_x > 1 or info.binning_y > 1 or info.roi.width or info.roi.height:
        raise ImageMessageError("a CameraInfo with binning or a region of interest, which lfd does not read: record "
                                "the driver's full images")
    return CameraModel(float(k[0]), float(k[4]), float(k[2]) + 0.5, float(k[5]) + 0.5, X_WC)


def lens_distortion_from_info(info) -> LensDistortion | None:
    """The lens distortion a CameraInfo states: None when D is empty or zero (a pinhole,
    whatever the model's name).

    Raises
    ------
    ImageMessageError
        A distortion model other than ``plumb_bob`` and ``rational_polynomial`` (named),
        D of another length than the model's, or not finite.
    """
    d = np.asarray(info.d, dtype=float).ravel()
    model = str(info.distortion_model)
    if d.size and not np.all(np.isfinite(d)):
        raise ImageMessageError(f"a CameraInfo whose distortion D is not finite ({clip(model)}): calibrate the "
                                f"camera and record its driver's camera_info")
    if not np.any(d != 0):
        return None
    if model not in DISTORTION_MODELS:
        raise ImageMessageError(f"a CameraInfo with the {clip(model)!r} lens distortion model, which lfd does not "
                                f"undistort (it reads {' and '.join(DISTORTION_MODELS)}): record the driver's "
                                f"rectified images (image_rect topics, D zero) or calibrate with one of those")
    if d.size != DISTORTION_MODELS[model]:
        raise ImageMessageError(f"a CameraInfo with {model} distortion of {d.size} coefficients (it has "
                                f"{DISTORTION_MODELS[model]}): the camera_info is damaged; record the driver's own")
    return LensDistortion(model, tuple(float(v) for v in d))


def transform_message(X_PC: np.ndarray, *, parent: str, child: str, stamp: int):
    """A ``geometry_msgs/msg/TransformStamped``: frame ``child`` at ``X_PC`` (4 x 4) in ``parent``."""
    types = typestore().types
    pose = RigidTransform(np.asarray(X_PC, dtype=float))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
    q = pose.rotation().ToQuaternion()
    p = pose.translation()
    return types["geometry_msgs/msg/TransformStamped"](
        header=header(stamp, parent), child_frame_id=child,
        transform=types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
            rotation=types["geometry_msgs/msg/Quaternion"](x=q.x(), y=q.y(), z=q.z(), w=q.w())))


def pose_from_transform(transform) -> np.ndarray:
    """The 4 x 4 pose of a ``geometry_msgs/msg/Transform``.

    Raises
    ------
    ImageMessageError
        Values not finite, or a rotation quaternion far from unit length.
    """
    t, r = transform.translation, transform.rotation
    values = np.array([t.x, t.y, t.z, r.w, r.x, r.y, r.z], dtype=float)
    norm = float(np.linalg.norm(values[3:]))
    if not np.all(np.isfinite(values)) or abs(norm - 1.0) > 1e-3:
        raise ImageMessageError(f"a transform whose translation or rotation is no pose (quaternion of length "
                                f"{norm:.4g}, values {', '.join(f'{v:g}' for v in values)})")
    rotation = RotationMatrix(Quaternion(values[3:] / norm))
    return np.asarray(RigidTransform(rotation, values[:3]).GetAsMatrix4())  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
